#include "pool/outcome.h"

#include "pool/pool.h"

namespace gs::pool {

RecordReport RecordOutcome(store::Store& store, const Fitter& fitter, const store::Job& job,
                           const std::string& owner, const RunOutcome& outcome,
                           const std::function<void(const std::string&)>& log) {
  const std::string name =
      std::string(store::KindName(job.kind)) + " job " + std::to_string(job.id);
  if (outcome.stop == StopCause::kLeaseLost) {
    log(name + ": lease lost to another owner; outcome dropped");
    return {Recorded::kDropped, base::Status::Ok()};
  }
  auto not_recorded = [&](const char* what, const base::Status& s) {
    log(name + ": recording " + what + ": " + s.ToString());
    return RecordReport{Recorded::kNotRecorded, s};
  };
  base::Status status = outcome.status;
  store::ResultColumns columns;
  if (status.ok() && job.kind == store::JobKind::kShear) {
    if (outcome.result == nullptr || outcome.result->is_null()) {
      status = base::Status::Internal("the runner returned no result");
    } else {
      auto checked = CheckResult(*outcome.result);
      if (checked.ok()) {
        columns = *checked;
      } else {
        status = checked.status();
      }
    }
  }
  if (status.ok()) {
    const std::string text =
        outcome.result != nullptr && !outcome.result->is_null() ? outcome.result->dump() : "";
    base::Status s = store.CompleteJob(job.id, owner, text, columns, outcome.files);
    if (!s.ok()) return not_recorded("completion", s);
    if (job.kind == store::JobKind::kShear) {
      base::Status f = UpdateFitsAfterJob(store, job, fitter);
      if (!f.ok()) log(name + ": fit: " + f.ToString());
    }
    return {Recorded::kDone, base::Status::Ok()};
  }
  const bool aborted = status.code() == base::StatusCode::kAborted;
  if (aborted && outcome.stop == StopCause::kOwnerStops) {
    auto held = store.GetJob(job.id);
    if (held.ok() && held->cancel_requested) {
      base::Status s = store.FinishCancelled(job.id, owner, "cancelled at a checkpoint");
      if (!s.ok()) return not_recorded("cancellation", s);
      return {Recorded::kCancelled, base::Status::Ok()};
    }
    base::Status s = store.ReleaseJob(job.id, owner, outcome.stop_reason);
    if (!s.ok()) return not_recorded("the release", s);
    return {Recorded::kReleased, base::Status::Ok()};
  }
  if (aborted && outcome.stop == StopCause::kCancelRequested) {
    base::Status s = store.FinishCancelled(job.id, owner, "cancelled at a checkpoint");
    if (!s.ok()) return not_recorded("cancellation", s);
    return {Recorded::kCancelled, base::Status::Ok()};
  }
  auto failed = store.FailAttempt(job.id, owner, status.ToString());
  if (!failed.ok()) return not_recorded("failure", failed.status());
  const bool for_good = failed->state == store::JobState::kFailed;
  log(name + " attempt " + std::to_string(job.attempts) + " failed: " + status.ToString() +
      (for_good ? " (failed for good)" : " (will retry)"));
  if (failed->dependants_failed > 0) {
    log(name + ": " + std::to_string(failed->dependants_failed) + " shear jobs failed with it");
  }
  return {for_good ? Recorded::kFailed : Recorded::kRetried, base::Status::Ok()};
}

}  // namespace gs::pool
