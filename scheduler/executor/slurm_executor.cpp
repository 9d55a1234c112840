#include "executor/slurm_executor.h"

#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <set>

#include "base/sha256.h"
#include "pool/pool.h"

namespace gs::executor {

namespace fs = std::filesystem;

std::string DaemonTag(const std::string& db_path) {
  std::error_code ec;
  fs::path p = fs::weakly_canonical(fs::absolute(db_path, ec), ec);
  char host[256] = {};
  if (gethostname(host, sizeof host - 1) != 0) host[0] = '\0';
  return base::Sha256Hex(std::string(host) + "\n" + p.string()).substr(0, 8);
}

SlurmExecutor::SlurmExecutor(store::Store& store, SlurmExecutorOptions options,
                             std::unique_ptr<slurm::SlurmClient> client)
    : store_(store),
      options_(std::move(options)),
      client_(client ? std::move(client)
                     : std::make_unique<slurm::CommandSlurmClient>(options_.slurm)) {}

SlurmExecutor::~SlurmExecutor() {
  Stop();
}

void SlurmExecutor::Log(const std::string& line) const {
  pool::WriteLogLine(options_.log, "slurm: ", line);
}

base::Status SlurmExecutor::Start() {
  GS_RETURN_IF_ERROR(slurm::ValidateOptions(options_.slurm));
  if (options_.daemon_tag.empty() || options_.worker_argv.empty()) {
    return base::Status::InvalidArgument("the Slurm executor needs a daemon tag and a worker");
  }
  std::error_code ec;
  if (!options_.slurm.log_dir.empty()) fs::create_directories(options_.slurm.log_dir, ec);
  if (ec) {
    return base::Status::IOError("--slurm-log-dir " + options_.slurm.log_dir + ": " + ec.message());
  }
  const std::string probe = slurm::PilotName(options_.daemon_tag, 0) + "-test-only";
  base::Status test = client_->TestSubmit(probe, options_.worker_argv);
  if (test.code() == base::StatusCode::kInvalidArgument) {
    const std::string flag = slurm::FlagOfRefusal(test.message());
    return base::Status::InvalidArgument(
        (flag.empty() ? std::string("the pilots' sbatch options") : flag) +
        ": Slurm refuses them (sbatch --test-only): " + test.message());
  }
  if (test.code() == base::StatusCode::kNotFound) {
    return base::Status::NotFound("--executor slurm: " + test.message() +
                                  " (is Slurm's sbatch on PATH?)");
  }
  if (!test.ok()) Log("sbatch --test-only: " + test.message() + "; going on");
  watching_since_s_ = Now();
  Cycle();
  base::MutexLock lock(mu_);
  if (thread_.joinable()) return base::Status::FailedPrecondition("started already");
  stop_ = false;
  thread_ = std::thread([this] { Main(); });
  return base::Status::Ok();
}

void SlurmExecutor::Notify() {
  base::MutexLock lock(mu_);
  poke_ = true;
  cv_.NotifyAll();
}

void SlurmExecutor::Stop() {
  {
    base::MutexLock lock(mu_);
    stop_ = true;
    cv_.NotifyAll();
  }
  if (thread_.joinable()) thread_.join();
}

double SlurmExecutor::Now() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - epoch_).count();
}

void SlurmExecutor::CalledIn(const std::string& worker) {
  auto place = pool::PlaceOfWorker(worker);
  if (!place || place->slurm_job.empty()) return;
  const double now = Now();
  base::MutexLock lock(mu_);
  last_call_in_[place->slurm_job] = now;
}

void SlurmExecutor::CallFailed(const std::string& command) {
  base::MutexLock lock(mu_);
  ++snapshot_.failed_calls[command];
}

base::Status SlurmExecutor::CancelPilots() {
  auto queue = client_->Queue();
  if (!queue.ok()) return queue.status();
  std::vector<std::string> mine;
  for (const slurm::QueueEntry& e : *queue) {
    if (slurm::CampaignOfPilot(options_.daemon_tag, e.name) &&
        slurm::PhaseOf(e.state) != slurm::Phase::kEnded) {
      mine.push_back(e.job_id);
    }
  }
  if (mine.empty()) return base::Status::Ok();
  GS_RETURN_IF_ERROR(client_->Cancel(mine));
  Log("scancel of " + std::to_string(mine.size()) + " pilot(s): this daemon stops");
  return base::Status::Ok();
}

nlohmann::json SnapshotJson(const ExecutorSnapshot& s) {
  nlohmann::json campaigns = nlohmann::json::array();
  PilotCounts all;
  for (const auto& [campaign, c] : s.pilots) {
    campaigns.push_back(
        {{"campaign_id", campaign}, {"pending", c.pending}, {"running", c.running}});
    all.pending += c.pending;
    all.running += c.running;
  }
  return {
      {"kind", "slurm"},
      {"queue_known", s.queue_known},
      {"pilots", {{"pending", all.pending}, {"running", all.running}}},
      {"pilot_states", s.states},
      {"campaigns", campaigns},
      {"submitted", s.submitted},
      {"cancelled", s.cancelled},
      {"given_back", s.given_back},
      {"launch_failures", s.launch_failures},
      {"failed_calls", s.failed_calls},
      {"last_error", s.last_error.empty() ? nlohmann::json() : nlohmann::json(s.last_error)},
      {"pilot_script", s.pilot_script.empty() ? nlohmann::json() : nlohmann::json(s.pilot_script)}};
}

ExecutorSnapshot SlurmExecutor::Snapshot() const {
  base::MutexLock lock(mu_);
  return snapshot_;
}

void SlurmExecutor::Main() {
  auto wait = options_.min_poll;
  for (;;) {
    {
      base::MutexLock lock(mu_);
      const auto until = std::chrono::steady_clock::now() + wait;
      while (!stop_ && !poke_) {
        if (cv_.WaitUntil(mu_, until) == std::cv_status::timeout) break;
      }
      if (stop_) return;
      if (poke_) wait = options_.min_poll;
      poke_ = false;
    }
    const bool acted = Cycle();
    wait = acted ? options_.min_poll : std::min(options_.max_poll, wait * 2);
  }
}

std::string SlurmExecutor::VanishedReason(const std::string& slurm_job, bool pending_again) {
  const std::string head = "its Slurm job " + slurm_job;
  if (pending_again) return head + " is pending again (requeued or preempted); given back";
  if (!accounting_off_) {
    auto acct = client_->Accounting({slurm_job});
    if (!acct.ok() && acct.status().code() == base::StatusCode::kFailedPrecondition) {
      accounting_off_ = true;  // no slurmdbd: sacct will not know, do not ask again
    } else if (!acct.ok()) {
      CallFailed("sacct");
    } else if (acct.ok()) {
      for (const slurm::AccountingEntry& e : *acct) {
        if (e.job_id != slurm_job) continue;
        const std::string why = slurm::EndReason(e.state, e.exit_code);
        if (!why.empty()) return head + " ended: " + why + "; given back";
        return head + " ended without reporting the job; given back";
      }
    }
  }
  return head + " is no longer in Slurm's queue; given back";
}

base::Result<Observed> SlurmExecutor::Observe(const std::vector<slurm::QueueEntry>& queue) {
  Observed o;
  for (const slurm::QueueEntry& e : queue) {
    auto campaign = slurm::CampaignOfPilot(options_.daemon_tag, e.name);
    if (!campaign) continue;
    o.pilots.push_back({e.job_id, *campaign, e.state, e.reason, e.elapsed_s});
  }
  auto running = store_.RunningOwners();
  if (!running.ok()) return running.status();
  for (const auto& [job_id, owner] : *running) {
    auto place = pool::PlaceOfWorker(owner);
    if (place && !place->slurm_job.empty()) o.held.push_back({job_id, owner, place->slurm_job});
  }
  auto active = store_.QueueByCampaign();
  if (!active.ok()) return active.status();
  for (const store::CampaignQueue& q : *active) {
    o.campaigns.push_back({q.campaign_id, q.runnable, q.running, q.cancelled});
  }
  // Forget what Slurm has forgotten: its ids do not come back soon.
  std::set<std::string> listed;
  for (const ObservedPilot& p : o.pilots) listed.insert(p.job_id);
  for (auto it = cancelled_pilots_.begin(); it != cancelled_pilots_.end();) {
    it = listed.count(*it) != 0 ? std::next(it) : cancelled_pilots_.erase(it);
  }
  o.already_cancelled = cancelled_pilots_;
  o.now_s = Now();
  o.watching_since_s = watching_since_s_;
  o.config.max_pilots = options_.slurm.max_jobs;
  o.config.loops_per_pilot = options_.loops_per_pilot;
  o.config.call_in_bound_s = options_.call_in_bound_s;
  base::MutexLock lock(mu_);
  for (auto it = last_call_in_.begin(); it != last_call_in_.end();) {
    it = listed.count(it->first) != 0 ? std::next(it) : last_call_in_.erase(it);
  }
  o.last_call_in = last_call_in_;
  return o;
}

std::int64_t SlurmExecutor::GiveBack(const Action& a) {
  const std::string reason = VanishedReason(a.slurm_job, a.pending_again);
  const std::string& held = a.owner;
  auto n = store_.ReclaimOwners([&held](const std::string& o) { return o == held; }, reason);
  if (!n.ok()) {
    Log("giving back job " + std::to_string(a.job_id) + ": " + n.status().message());
    return 0;
  }
  if (*n > 0) Log("job " + std::to_string(a.job_id) + ": " + reason);
  return *n;
}

int SlurmExecutor::CancelAll(const std::vector<Action>& cancels, std::string& cycle_error) {
  if (cancels.empty()) return 0;
  std::vector<std::string> ids;
  for (const Action& a : cancels) ids.push_back(a.slurm_job);
  base::Status s = client_->Cancel(ids);
  if (!s.ok()) {
    Log("scancel: " + s.message());
    CallFailed("scancel");
    cycle_error = s.message();
    return 0;
  }
  for (const Action& a : cancels) {
    cancelled_pilots_.insert(a.slurm_job);
    Log("scancel " + a.slurm_job + " (campaign " + std::to_string(a.campaign) +
        "): " + CancelWhyName(a.why));
  }
  return static_cast<int>(cancels.size());
}

int SlurmExecutor::SubmitPilots(const Action& a, std::string& cycle_error, std::string& script) {
  std::vector<std::string> argv = options_.worker_argv;
  argv.push_back("--campaign");
  argv.push_back(std::to_string(a.campaign));
  const std::string name = slurm::PilotName(options_.daemon_tag, a.campaign);
  auto id = client_->Submit(name, argv, a.count);
  if (!id.ok()) {
    Log("sbatch for campaign " + std::to_string(a.campaign) + ": " + id.status().message());
    CallFailed("sbatch");
    cycle_error = id.status().message();
    return -1;
  }
  script = slurm::PilotScriptPath(options_.slurm, name);
  Log("campaign " + std::to_string(a.campaign) + ": submitted " + std::to_string(a.count) +
      " pilot(s) as Slurm job " + *id + " running " + script);
  return a.count;
}

bool SlurmExecutor::Cycle() {
  auto queue = client_->Queue();
  if (!queue.ok()) {
    CallFailed("squeue");
    base::MutexLock lock(mu_);
    if (snapshot_.queue_known || snapshot_.last_error != queue.status().message()) {
      Log("squeue: " + queue.status().message() + "; the pilots' state is unknown, retrying");
    }
    snapshot_.queue_known = false;
    snapshot_.last_error = queue.status().message();
    return false;
  }
  auto observed = Observe(*queue);
  if (!observed.ok()) {
    Log("reading the store: " + observed.status().message());
    return false;
  }
  const Decision decision = Decide(*observed);

  bool acted = false;
  std::int64_t given_back = 0, launch_failures = 0, submitted = 0;
  std::vector<Action> cancels;
  for (const Action& a : decision.actions) {
    if (a.kind == Action::Kind::kGiveBack) {
      const std::int64_t n = GiveBack(a);
      given_back += n;
      acted = acted || n > 0;
    } else if (a.kind == Action::Kind::kCancel) {
      cancels.push_back(a);
    }
  }
  std::string cycle_error;  // what failed in this cycle after squeue answered
  const int cancelled = CancelAll(cancels, cycle_error);
  if (cancelled > 0) {
    acted = true;
    for (const Action& a : cancels) launch_failures += a.why == CancelWhy::kLaunchFailure;
  }
  std::string script;  // of this cycle's last submission
  for (const Action& a : decision.actions) {
    if (a.kind != Action::Kind::kSubmit) continue;
    const int n = SubmitPilots(a, cycle_error, script);
    if (n < 0) break;
    submitted += n;
    acted = true;
  }

  base::MutexLock lock(mu_);
  snapshot_.queue_known = true;
  snapshot_.pilots.clear();
  snapshot_.states.clear();
  for (const PilotView& p : decision.pilots) {
    const bool cancelled_now =
        cancelled > 0 && std::any_of(cancels.begin(), cancels.end(),
                                     [&](const Action& a) { return a.slurm_job == p.job_id; });
    if (cancelled_now) continue;
    ++snapshot_.states[std::string(SlurmSideName(p.slurm)) + "/" + DaemonSideName(p.daemon)];
    PilotCounts& c = snapshot_.pilots[p.campaign];
    (p.slurm == SlurmSide::kRunning || p.slurm == SlurmSide::kCompleting ? c.running : c.pending)++;
  }
  snapshot_.submitted += submitted;
  snapshot_.cancelled += cancelled;
  snapshot_.launch_failures += launch_failures;
  snapshot_.given_back += given_back;
  snapshot_.last_error = cycle_error;
  if (!script.empty()) snapshot_.pilot_script = script;
  return acted;
}

}  // namespace gs::executor
