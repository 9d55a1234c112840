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

SlurmExecutor::SlurmExecutor(store::Store& store, SlurmExecutorOptions options)
    : store_(store), options_(std::move(options)), client_(options_.slurm) {}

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

base::Status SlurmExecutor::CancelPilots() {
  auto queue = client_.Queue();
  if (!queue.ok()) return queue.status();
  std::vector<std::string> mine;
  for (const slurm::QueueEntry& e : *queue) {
    if (slurm::CampaignOfPilot(options_.daemon_tag, e.name) &&
        slurm::PhaseOf(e.state) != slurm::Phase::kEnded) {
      mine.push_back(e.job_id);
    }
  }
  if (mine.empty()) return base::Status::Ok();
  GS_RETURN_IF_ERROR(client_.Cancel(mine));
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
      {"campaigns", campaigns},
      {"submitted", s.submitted},
      {"cancelled", s.cancelled},
      {"given_back", s.given_back},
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
    auto acct = client_.Accounting({slurm_job});
    if (!acct.ok() && acct.status().code() == base::StatusCode::kFailedPrecondition) {
      accounting_off_ = true;  // no slurmdbd: sacct will not know, do not ask again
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

bool SlurmExecutor::Cycle() {
  bool acted = false;
  auto queue = client_.Queue();
  if (!queue.ok()) {
    base::MutexLock lock(mu_);
    if (snapshot_.queue_known || snapshot_.last_error != queue.status().message()) {
      Log("squeue: " + queue.status().message() + "; the pilots' state is unknown, retrying");
    }
    snapshot_.queue_known = false;
    snapshot_.last_error = queue.status().message();
    return false;
  }
  // This daemon's pilots, by Slurm job id, and their campaigns.
  std::map<std::string, slurm::Phase> phase_of;
  std::map<std::int64_t, std::vector<const slurm::QueueEntry*>> by_campaign;
  int alive = 0;
  for (const slurm::QueueEntry& e : *queue) {
    auto campaign = slurm::CampaignOfPilot(options_.daemon_tag, e.name);
    if (!campaign) continue;
    const slurm::Phase phase = slurm::PhaseOf(e.state);
    phase_of[e.job_id] = phase;
    if (phase == slurm::Phase::kEnded) continue;
    by_campaign[*campaign].push_back(&e);
    ++alive;
  }

  // 2. Jobs held by pilots that are not running.
  std::int64_t given_back = 0;
  if (auto running = store_.RunningOwners(); running.ok()) {
    std::set<std::string> seen;
    for (const auto& [job_id, owner] : *running) {
      auto place = pool::PlaceOfWorker(owner);
      if (!place || place->slurm_job.empty() || seen.count(owner) != 0) continue;
      auto it = phase_of.find(place->slurm_job);
      if (it != phase_of.end() &&
          (it->second == slurm::Phase::kRunning || it->second == slurm::Phase::kUnknown)) {
        continue;
      }
      seen.insert(owner);
      const bool pending_again = it != phase_of.end() && it->second == slurm::Phase::kPending;
      const std::string reason = VanishedReason(place->slurm_job, pending_again);
      // A named reference: clang 14 captures no structured binding in a lambda.
      const std::string& held = owner;
      auto n = store_.ReclaimOwners([&held](const std::string& o) { return o == held; }, reason);
      if (n.ok() && *n > 0) {
        Log("job " + std::to_string(job_id) + ": " + reason);
        given_back += *n;
        acted = true;
      } else if (!n.ok()) {
        Log("giving back job " + std::to_string(job_id) + ": " + n.status().message());
      }
    }
  } else {
    Log("reading the running jobs: " + running.status().message());
  }

  auto active = store_.QueueByCampaign();
  if (!active.ok()) {
    Log("reading the queue: " + active.status().message());
    return acted;
  }
  std::map<std::int64_t, store::CampaignQueue> work;
  for (const store::CampaignQueue& q : *active) work[q.campaign_id] = q;

  // 3. Pilots that serve nothing.
  std::vector<std::string> to_cancel;
  for (auto& [campaign, pilots] : by_campaign) {
    auto w = work.find(campaign);
    const bool idle = w == work.end() || (w->second.runnable == 0 && w->second.running == 0);
    const bool cancelled = w != work.end() && w->second.cancelled;
    for (const slurm::QueueEntry* e : pilots) {
      if (idle || (cancelled && slurm::PhaseOf(e->state) == slurm::Phase::kPending)) {
        to_cancel.push_back(e->job_id);
      }
    }
  }
  std::string cycle_error;  // what failed in this cycle after squeue answered
  if (!to_cancel.empty()) {
    base::Status s = client_.Cancel(to_cancel);
    if (s.ok()) {
      std::string ids;
      for (const auto& id : to_cancel) ids += (ids.empty() ? "" : " ") + id;
      Log("scancel " + ids + ": their campaigns have nothing left for them");
      alive -= static_cast<int>(to_cancel.size());
      acted = true;
    } else {
      Log("scancel: " + s.message());
      cycle_error = s.message();
    }
  }
  std::set<std::string> cancelled_now(to_cancel.begin(), to_cancel.end());

  // 4. Pilots where the work outgrows them.
  std::int64_t submitted = 0;
  std::string script;  // of this cycle's last submission
  for (const auto& [campaign, q] : work) {
    if (q.cancelled) continue;
    const int room = options_.slurm.max_jobs - alive;
    if (room <= 0) break;
    int have = 0;
    for (const slurm::QueueEntry* e : by_campaign[campaign]) {
      if (cancelled_now.count(e->job_id) == 0) ++have;
    }
    const std::int64_t need = q.runnable + q.running - have;
    if (need <= 0 || q.runnable == 0) continue;
    const int count = static_cast<int>(std::min<std::int64_t>(need, room));
    std::vector<std::string> argv = options_.worker_argv;
    argv.push_back("--campaign");
    argv.push_back(std::to_string(campaign));
    const std::string name = slurm::PilotName(options_.daemon_tag, campaign);
    auto id = client_.Submit(name, argv, count);
    if (!id.ok()) {
      Log("sbatch for campaign " + std::to_string(campaign) + ": " + id.status().message());
      cycle_error = id.status().message();
      break;
    }
    script = slurm::PilotScriptPath(options_.slurm, name);
    Log("campaign " + std::to_string(campaign) + ": submitted " + std::to_string(count) +
        " pilot(s) as Slurm job " + *id + " running " + script);
    alive += count;
    submitted += count;
    acted = true;
  }

  base::MutexLock lock(mu_);
  snapshot_.queue_known = true;
  snapshot_.pilots.clear();
  for (auto& [campaign, pilots] : by_campaign) {
    for (const slurm::QueueEntry* e : pilots) {
      if (cancelled_now.count(e->job_id) != 0) continue;
      PilotCounts& c = snapshot_.pilots[campaign];
      (slurm::PhaseOf(e->state) == slurm::Phase::kRunning ? c.running : c.pending)++;
    }
  }
  snapshot_.submitted += submitted;
  snapshot_.cancelled += static_cast<std::int64_t>(to_cancel.size());
  snapshot_.given_back += given_back;
  snapshot_.last_error = cycle_error;
  if (!script.empty()) snapshot_.pilot_script = script;
  return acted;
}

}  // namespace gs::executor
