// What became of one run of a job, recorded the same way whoever ran it: the pool's threads, or
// a worker process on a cluster node reporting over HTTP (pool/remote.h).
//
// ok -> done, storing the result (shear jobs: checked for finite moduli first) and the files
// it left, then the fits of the groups it completed; kAborted after a cancellation ->
// cancelled; kAborted because the owner stops (shutdown, a Slurm time limit, a requeue) ->
// pending again without counting the attempt, to continue from its checkpoint (cancelled
// instead when its cancellation was requested meanwhile); any other status -> a failed
// attempt, retried until max_attempts. A run whose lease was lost is dropped: another owner
// has the job now.
#pragma once

#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "base/status.h"
#include "pool/fits.h"
#include "store/store.h"

namespace gs::pool {

enum class StopCause { kNone, kCancelRequested, kOwnerStops, kLeaseLost };

struct RunOutcome {
  base::Status status;                     // the runner's
  StopCause stop = StopCause::kNone;       // why the run was asked to stop, if it was
  const nlohmann::json* result = nullptr;  // shear jobs, when status is ok
  std::vector<store::Artifact> files;      // when status is ok
  std::string stop_reason = "stopped at shutdown; resumes from its checkpoint";
};

enum class Recorded { kDone, kReleased, kCancelled, kRetried, kFailed, kDropped, kNotRecorded };

struct RecordReport {
  Recorded what = Recorded::kNotRecorded;
  base::Status status;  // why it could not be recorded (kNotRecorded), e.g. not the owner
};

// Records `outcome` of the run of `job` by `owner`, logging one line for what the user should
// know through `log`.
RecordReport RecordOutcome(store::Store& store, const Fitter& fitter, const store::Job& job,
                           const std::string& owner, const RunOutcome& outcome,
                           const std::function<void(const std::string&)>& log);

}  // namespace gs::pool
