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
#include <optional>
#include <string>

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

// Where a job's files go under a data directory: DATA/jobs/<key> and DATA/prepared.
JobPaths PathsOf(const std::string& data_dir, const std::string& job_key);

// One claimed job through `runner`, as the pool's threads and `grainsweep worker` run it: its
// stored parameters parsed, its folders made, the preparation or shear run, an exception
// turned into a kInternal status. The output when the status is ok.
struct RunResult {
  base::Status status;
  std::optional<JobOutput> output;
};
RunResult RunStoredJob(const JobRunner& runner, bool is_prep, const std::string& params_json,
                       const JobPaths& paths, const CheckpointPolicy& policy,
                       const RunControl& control);

}  // namespace gs::pool
