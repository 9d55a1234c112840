#include "executor/slurm_cycle.h"

#include <algorithm>

#include "slurm/slurm.h"

namespace gs::executor {
namespace {

bool IsHeldReason(const std::string& reason) {
  // BeginTime: Slurm's delay before a requeued job may start again (we never ask for one);
  // JobHeldUser, JobHeldAdmin, launch_failed_requeued_held: a hold someone must release.
  return reason == "BeginTime" || reason.find("Held") != std::string::npos ||
         reason.find("held") != std::string::npos;
}

bool StateIn(const std::string& state, std::initializer_list<const char*> names) {
  const std::string word = state.substr(0, state.find(' '));
  return std::any_of(names.begin(), names.end(), [&](const char* n) { return word == n; });
}

// A pilot is counted when it serves or will serve its campaign.
bool Counts(SlurmSide side) {
  return side == SlurmSide::kPending || side == SlurmSide::kRunning || side == SlurmSide::kUnknown;
}

struct Pilot {
  const ObservedPilot* seen;
  PilotView view;
};

DaemonSide DaemonSideOf(const Observed& o, const std::string& job_id,
                        const std::set<std::string>& working) {
  if (working.count(job_id) != 0) return DaemonSide::kWorking;
  auto it = o.last_call_in.find(job_id);
  if (it == o.last_call_in.end()) return DaemonSide::kNeverCalledIn;
  return o.now_s - it->second > o.config.call_in_bound_s ? DaemonSide::kGone : DaemonSide::kIdle;
}

bool IsLaunchFailure(const Observed& o, const Pilot& p) {
  if (p.view.slurm != SlurmSide::kRunning || p.view.daemon != DaemonSide::kNeverCalledIn) {
    return false;
  }
  const double watched = o.now_s - o.watching_since_s;
  const double running_for = std::min(static_cast<double>(p.seen->elapsed_s), watched);
  return running_for > o.config.call_in_bound_s;
}

void GiveBack(const Observed& o, const std::map<std::string, SlurmSide>& side_of,
              std::vector<Action>& actions) {
  std::set<std::string> owners;
  for (const HeldJob& h : o.held) {
    if (h.slurm_job.empty() || owners.count(h.owner) != 0) continue;
    auto it = side_of.find(h.slurm_job);
    const SlurmSide side = it == side_of.end() ? SlurmSide::kEnded : it->second;
    if (side == SlurmSide::kRunning || side == SlurmSide::kCompleting ||
        side == SlurmSide::kUnknown) {
      continue;
    }
    owners.insert(h.owner);
    Action a;
    a.kind = Action::Kind::kGiveBack;
    a.slurm_job = h.slurm_job;
    a.owner = h.owner;
    a.job_id = h.job_id;
    a.pending_again = side == SlurmSide::kPending || side == SlurmSide::kHeld;
    actions.push_back(std::move(a));
  }
}

Action Cancel(const Pilot& p, CancelWhy why) {
  Action a;
  a.kind = Action::Kind::kCancel;
  a.slurm_job = p.view.job_id;
  a.campaign = p.view.campaign;
  a.why = why;
  return a;
}

std::int64_t PilotsNeeded(const CampaignWork& w, int loops) {
  if (w.cancelled) return 0;
  const std::int64_t jobs = w.runnable + w.running;
  return (jobs + loops - 1) / loops;
}

}  // namespace

const char* SlurmSideName(SlurmSide side) {
  switch (side) {
    case SlurmSide::kPending:
      return "pending";
    case SlurmSide::kHeld:
      return "held";
    case SlurmSide::kRunning:
      return "running";
    case SlurmSide::kCompleting:
      return "completing";
    case SlurmSide::kEnded:
      return "ended";
    case SlurmSide::kUnknown:
      break;
  }
  return "unknown";
}

const char* DaemonSideName(DaemonSide side) {
  switch (side) {
    case DaemonSide::kNeverCalledIn:
      return "never_called_in";
    case DaemonSide::kWorking:
      return "working";
    case DaemonSide::kIdle:
      return "idle";
    case DaemonSide::kGone:
      break;
  }
  return "gone";
}

const char* CancelWhyName(CancelWhy why) {
  switch (why) {
    case CancelWhy::kNothingLeft:
      return "its campaign has nothing left for it";
    case CancelWhy::kCampaignCancelled:
      return "its campaign was cancelled";
    case CancelWhy::kSurplus:
      return "its campaign needs fewer pilots";
    case CancelWhy::kHeld:
      return "Slurm holds it (requeued or preempted); a fresh pilot replaces it";
    case CancelWhy::kLaunchFailure:
      break;
  }
  return "launch failure: Slurm ran it but it never called in; a fresh pilot replaces it";
}

SlurmSide SlurmSideOf(const std::string& state, const std::string& reason) {
  if (StateIn(state, {"COMPLETING", "STAGE_OUT", "SIGNALING"})) return SlurmSide::kCompleting;
  if (StateIn(state, {"REQUEUED", "REQUEUE_HOLD", "REQUEUE_FED", "PREEMPTED", "RESV_DEL_HOLD"})) {
    return SlurmSide::kHeld;
  }
  switch (slurm::PhaseOf(state)) {
    case slurm::Phase::kPending:
      return IsHeldReason(reason) ? SlurmSide::kHeld : SlurmSide::kPending;
    case slurm::Phase::kRunning:
      return SlurmSide::kRunning;
    case slurm::Phase::kEnded:
      return SlurmSide::kEnded;
    case slurm::Phase::kUnknown:
      break;
  }
  return SlurmSide::kUnknown;
}

Decision Decide(const Observed& o) {
  Decision d;
  const int loops = std::max(1, o.config.loops_per_pilot);
  std::set<std::string> working;
  for (const HeldJob& h : o.held) working.insert(h.slurm_job);

  std::map<std::string, SlurmSide> side_of;
  std::vector<Pilot> pilots;
  for (const ObservedPilot& seen : o.pilots) {
    Pilot p{&seen, {}};
    p.view.job_id = seen.job_id;
    p.view.campaign = seen.campaign;
    p.view.slurm = SlurmSideOf(seen.state, seen.reason);
    p.view.daemon = DaemonSideOf(o, seen.job_id, working);
    side_of[seen.job_id] = p.view.slurm;
    if (p.view.slurm == SlurmSide::kEnded) continue;
    p.view.counted = Counts(p.view.slurm) && o.already_cancelled.count(seen.job_id) == 0;
    pilots.push_back(std::move(p));
  }

  GiveBack(o, side_of, d.actions);

  std::map<std::int64_t, const CampaignWork*> work;
  for (const CampaignWork& w : o.campaigns) work[w.campaign_id] = &w;

  // Held pilots and launch failures.
  for (Pilot& p : pilots) {
    if (o.already_cancelled.count(p.view.job_id) != 0) continue;
    if (p.view.slurm == SlurmSide::kHeld) {
      d.actions.push_back(Cancel(p, CancelWhy::kHeld));
    } else if (IsLaunchFailure(o, p)) {
      d.actions.push_back(Cancel(p, CancelWhy::kLaunchFailure));
      p.view.counted = false;
    }
  }

  // Pending pilots beyond the need, the newest first.
  std::map<std::int64_t, std::vector<Pilot*>> by_campaign;
  for (Pilot& p : pilots) {
    if (p.view.counted) by_campaign[p.view.campaign].push_back(&p);
  }
  for (auto& [campaign, mine] : by_campaign) {
    auto w = work.find(campaign);
    const std::int64_t need = w == work.end() ? 0 : PilotsNeeded(*w->second, loops);
    const CancelWhy why = w == work.end()        ? CancelWhy::kNothingLeft
                          : w->second->cancelled ? CancelWhy::kCampaignCancelled
                          : need == 0            ? CancelWhy::kNothingLeft
                                                 : CancelWhy::kSurplus;
    std::int64_t have = static_cast<std::int64_t>(mine.size());
    for (auto it = mine.rbegin(); it != mine.rend() && have > need; ++it) {
      Pilot& p = **it;
      if (p.view.slurm != SlurmSide::kPending) continue;
      d.actions.push_back(Cancel(p, why));
      p.view.counted = false;
      --have;
    }
  }

  // Submissions where a campaign lacks pilots.
  int alive = 0;
  std::map<std::int64_t, std::int64_t> have;
  for (const Pilot& p : pilots) {
    if (!p.view.counted) continue;
    ++alive;
    ++have[p.view.campaign];
  }
  for (const CampaignWork& w : o.campaigns) {
    const int room = o.config.max_pilots - alive;
    if (room <= 0) break;
    if (w.cancelled || w.runnable == 0) continue;
    const std::int64_t lack = PilotsNeeded(w, loops) - have[w.campaign_id];
    if (lack <= 0) continue;
    Action a;
    a.kind = Action::Kind::kSubmit;
    a.campaign = w.campaign_id;
    a.count = static_cast<int>(std::min<std::int64_t>(lack, room));
    alive += a.count;
    d.actions.push_back(std::move(a));
  }

  for (Pilot& p : pilots) d.pilots.push_back(std::move(p.view));
  return d;
}

}  // namespace gs::executor
