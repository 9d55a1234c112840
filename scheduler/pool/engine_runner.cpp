#include "pool/job_runner.h"

namespace gs::pool {

#ifdef GS_HAVE_RUNNER

bool EngineRunnerAvailable() {
  return true;
}

JobRunner EngineRunner() {
  JobRunner r;
  r.prepare = [](const dem::JobParams& job, const JobPaths& paths, const CheckpointPolicy& policy,
                 const RunControl& control) { return RunPreparation(job, paths, policy, control); };
  r.shear = [](const dem::JobParams& job, const JobPaths& paths, const CheckpointPolicy& policy,
               const RunControl& control) { return RunJob(job, paths, policy, control); };
  return r;
}

#else

bool EngineRunnerAvailable() {
  return false;
}

JobRunner EngineRunner() {
  const char* message = "this grainsweep was built without the job runner (gs_runner)";
  JobRunner r;
  r.prepare = [message](const dem::JobParams&, const JobPaths&, const CheckpointPolicy&,
                        const RunControl&) { return base::Status::FailedPrecondition(message); };
  r.shear = [message](const dem::JobParams&, const JobPaths&, const CheckpointPolicy&,
                      const RunControl&) -> base::Result<nlohmann::json> {
    return base::Status::FailedPrecondition(message);
  };
  return r;
}

#endif

}  // namespace gs::pool
