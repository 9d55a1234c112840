// The pool's view of the job runner: one preparation or one shear job, from its spec to its
// files, as a pair of functions. Production uses gs::RunPreparation / gs::RunJob
// (EngineRunner); tests and the test-only GRAINSWEEP_FAKE_RUNNER mode use a fake.
//
// A runner must honour RunControl: return kAborted soon after *cancel turns true (having written
// a checkpoint), report progress through control.progress, and continue from the checkpoint in
// paths.job_dir when control.resume is set.
#pragma once

#include <chrono>
#include <functional>
#include <nlohmann/json.hpp>

#include "base/status.h"
#include "dem/protocol_params.h"
#include "runner/runner.h"

namespace gs::pool {

struct JobRunner {
  std::function<base::Status(const dem::JobParams&, const JobPaths&, const CheckpointPolicy&,
                             const RunControl&)>
      prepare;
  std::function<base::Result<nlohmann::json>(const dem::JobParams&, const JobPaths&,
                                             const CheckpointPolicy&, const RunControl&)>
      shear;
};

// gs::RunPreparation / gs::RunJob when the binary is built with the runner (gs_runner);
// otherwise a runner whose every job fails with a message saying so.
JobRunner EngineRunner();
bool EngineRunnerAvailable();

// A fast deterministic stand-in: each job takes `duration` split into `steps` steps, writes
// job_dir/checkpoint (the step reached) after each step and resumes from it, honours cancel,
// and returns a result computed from the job's parameters only (so an interrupted and an
// uninterrupted run give identical results). Preparations write job_dir/prepared.done.
struct FakeRunnerOptions {
  std::chrono::milliseconds duration{200};
  int steps = 4;
};
JobRunner FakeRunner(FakeRunnerOptions options = {});

// The deterministic result the fake runner gives for `job` (a smooth G'(P, gamma0), G''(...)).
nlohmann::json FakeResult(const dem::JobParams& job);

}  // namespace gs::pool
