// The decisions of the Slurm executor as a pure function: from what one cycle observed (Slurm's
// queue, the daemon's call-ins from its pilots, the store's running jobs and runnable work) to
// the actions to take (give a job back, scancel a pilot, submit pilots). No command runs and no
// clock is read here: slurm_executor.cpp gathers the observation and carries the actions out.
//
// A pilot has a state from both sides:
// * Slurm's: pending, held (pending again after a requeue or a preemption, or held: it would
//   wait for Slurm's BeginTime or a release), running, completing, ended.
// * The daemon's: never called in, working (holds a job), idle (called in, holds nothing),
//   gone (called in once, silent for longer than the call-in bound).
// The rules:
// 1. A job held by a pilot that Slurm does not run any more (ended, gone from the queue,
//    pending or held again) is given back, once per owner.
// 2. A held pilot is scancelled and no longer counts: a fresh one is submitted rather than
//    waiting for the hold.
// 3. A pilot that Slurm has run for longer than the call-in bound (counted from when this daemon
//    started watching, if later) without calling in is a launch failure: scancelled, replaced.
// 4. Pending pilots beyond what the campaign needs (none for a cancelled campaign or one with
//    nothing left) are scancelled. Running pilots are not: they exit 0 when nothing is left to
//    claim, and end COMPLETED.
// 5. A campaign needs ceil((runnable + running jobs) / loops per pilot) pilots; those it lacks
//    are submitted, within max_pilots over all campaigns (pending, running and idle pilots
//    count; held, completing, ended and cancelled ones do not).
// A pilot scancelled once (already_cancelled) is never scancelled again, and COMPLETING never is.
#pragma once

#include <cstdint>
#include <map>
#include <set>
#include <string>
#include <vector>

namespace gs::executor {

enum class SlurmSide { kPending, kHeld, kRunning, kCompleting, kEnded, kUnknown };
enum class DaemonSide { kNeverCalledIn, kWorking, kIdle, kGone };

const char* SlurmSideName(SlurmSide side);    // "pending", "held", "running", ...
const char* DaemonSideName(DaemonSide side);  // "never_called_in", "working", "idle", "gone"

// Slurm's side of a pilot from squeue's state and reason.
SlurmSide SlurmSideOf(const std::string& state, const std::string& reason);

struct ObservedPilot {
  std::string job_id;  // "123" or "123_4"
  std::int64_t campaign = 0;
  std::string state, reason;  // as squeue prints them
  std::int64_t elapsed_s = 0;
};

// A running job leased to a worker inside a Slurm job.
struct HeldJob {
  std::int64_t job_id = 0;
  std::string owner;      // the lease owner
  std::string slurm_job;  // the pilot it runs in
};

struct CampaignWork {
  std::int64_t campaign_id = 0;
  std::int64_t runnable = 0, running = 0;
  bool cancelled = false;
};

struct CycleConfig {
  int max_pilots = 16;
  int loops_per_pilot = 1;
  double call_in_bound_s = 60;
};

struct Observed {
  std::vector<ObservedPilot> pilots;  // this daemon's, as one squeue listed them
  // Seconds (on the executor's steady clock) of each pilot's last call-in, by Slurm job id.
  std::map<std::string, double> last_call_in;
  std::vector<HeldJob> held;
  std::vector<CampaignWork> campaigns;
  std::set<std::string> already_cancelled;  // pilots this daemon has scancelled
  double now_s = 0;
  double watching_since_s = 0;  // when this daemon's executor started
  CycleConfig config;
};

enum class CancelWhy { kNothingLeft, kCampaignCancelled, kSurplus, kHeld, kLaunchFailure };
const char* CancelWhyName(CancelWhy why);

struct Action {
  enum class Kind { kGiveBack, kCancel, kSubmit } kind = Kind::kSubmit;
  std::string slurm_job;       // give back: the pilot; cancel: the one to scancel
  std::string owner;           // give back
  bool pending_again = false;  // give back: the pilot is pending or held, not ended
  std::int64_t job_id = 0;     // give back: the job (for the log)
  std::int64_t campaign = 0;   // cancel, submit
  int count = 0;               // submit
  CancelWhy why = CancelWhy::kNothingLeft;
  bool operator==(const Action&) const = default;
};

struct PilotView {
  std::string job_id;
  std::int64_t campaign = 0;
  SlurmSide slurm = SlurmSide::kUnknown;
  DaemonSide daemon = DaemonSide::kNeverCalledIn;
  bool counted = false;  // toward max_pilots and the campaign's need, after this cycle's cancels
};

struct Decision {
  std::vector<Action> actions;    // give backs, then cancels, then submits
  std::vector<PilotView> pilots;  // every observed pilot but the ended ones
};

Decision Decide(const Observed& observed);

}  // namespace gs::executor
