// The pool's view of the job runner: one preparation or one shear job, from its spec to its
// files, as a pair of functions. Production uses gs::RunPreparation / gs::RunJob
// (EngineRunner); tests use fakes (tests/common/fake_runner.h), never the shipped binary.
//
// A runner must honour RunControl: return kAborted soon after *cancel turns true (having written
// a checkpoint), report progress through control.progress, tell what the user should know
// through control.notice, and continue from the checkpoint in paths.job_dir when control.resume
// is set. It returns the job's output: the result (shear jobs) and the files it left, whose
// digests the store records.
#pragma once

#include <functional>
#include <nlohmann/json.hpp>

#include "base/status.h"
#include "dem/protocol_params.h"
#include "runner/runner.h"

namespace gs::pool {

struct JobRunner {
  using Run = std::function<base::Result<JobOutput>(const dem::JobParams&, const JobPaths&,
                                                    const CheckpointPolicy&, const RunControl&)>;
  Run prepare;
  Run shear;
};

// gs::RunPreparation / gs::RunJob.
JobRunner EngineRunner();

}  // namespace gs::pool
