// Job state and leases: reading jobs, and every transition of the state machine (claim,
// heartbeat, complete, fail, release, cancel, reclaim, withdraw), each one transaction with its
// event. Ownership is enforced in SQL: a transition of a running job names its lease owner.
#include <algorithm>

#include "store/store.h"
#include "store/store_internal.h"

namespace gs::store {

namespace {

// Fails the not yet finished dependants of a preparation that failed for good.
base::Result<std::int64_t> FailDependants(Store::Connection& c, double now, std::int64_t prep_id,
                                          const std::string& reason) {
  {
    Stmt ev(c,
            "INSERT INTO events (at, job_id, from_state, to_state, reason) "
            "SELECT ?, id, state, 'failed', ? FROM jobs "
            "WHERE prep_job_id = ? AND state IN ('pending', 'cancelled')");
    GS_RETURN_IF_ERROR(ev.Bind(now).Bind(reason).Bind(prep_id).Run());
  }
  Stmt up(c,
          "UPDATE jobs SET state = 'failed', error = ?, finished_at = ? "
          "WHERE prep_job_id = ? AND state IN ('pending', 'cancelled')");
  GS_RETURN_IF_ERROR(up.Bind(reason).Bind(now).Bind(prep_id).Run());
  return static_cast<std::int64_t>(sqlite3_changes(c.db()));
}

// The running job `id` held by `owner`: its attempts, max_attempts, kind, key, attempt start.
struct Owned {
  int attempts = 0, max_attempts = 0, interruptions = 0;
  JobKind kind = JobKind::kShear;
  std::string key;
  double attempt_started_at = 0;
};

base::Result<Owned> LoadOwned(Store::Connection& c, std::int64_t id, const std::string& owner) {
  Stmt s(c,
         "SELECT attempts, max_attempts, interruptions, kind, key, attempt_started_at, state, "
         "lease_owner FROM jobs WHERE id = ?");
  s.Bind(id);
  if (!s.Step()) {
    if (!s.status().ok()) return s.status();
    return base::Status::NotFound("job " + std::to_string(id) + " does not exist");
  }
  if (s.Text(6) != "running" || s.Text(7) != owner) {
    return base::Status::FailedPrecondition("job " + std::to_string(id) + " is " + s.Text(6) +
                                            (s.Text(6) == "running" ? " under " + s.Text(7) : "") +
                                            ", not running under " + owner);
  }
  Owned o;
  o.attempts = s.Int32(0);
  o.max_attempts = s.Int32(1);
  o.interruptions = s.Int32(2);
  o.kind = ParseKind(s.Text(3)).value_or(JobKind::kShear);
  o.key = s.Text(4);
  o.attempt_started_at = s.IsNull(5) ? 0 : s.Real(5);
  return o;
}

// Job `id` (kNotFound when there is none).
base::Result<Job> LoadJob(Store::Connection& c, std::int64_t id) {
  static const JobSql sql("SELECT ", " FROM jobs j WHERE j.id = ?");
  Stmt q(c, sql.c_str());
  auto rows = q.Bind(id).Rows(ReadJob);
  if (!rows.ok()) return rows.status();
  if (rows->empty()) return base::Status::NotFound("job " + std::to_string(id) + " does not exist");
  return std::move(rows->front());
}

// The next runnable job (of `campaign` when given): preparations first (a small partial index),
// then shear jobs whose preparation is done, by ascending id. 0 when there is none.
base::Result<std::int64_t> NextRunnable(Store::Connection& c,
                                        std::optional<std::int64_t> campaign) {
  {
    Stmt q(c,
           "SELECT j.id FROM jobs j INDEXED BY jobs_pending_preps WHERE j.state = 'pending' "
           "AND j.kind = 'prep' AND (?1 IS NULL OR EXISTS (SELECT 1 FROM campaign_jobs cj "
           "WHERE cj.campaign_id = ?1 AND cj.job_id = j.id)) ORDER BY j.id LIMIT 1");
    auto prep = q.Bind(campaign).IntOr(0);
    if (!prep.ok() || *prep != 0) return prep;
  }
  Stmt q(c,
         "SELECT j.id FROM jobs j INDEXED BY jobs_by_state_id WHERE j.state = 'pending' AND "
         "j.kind = 'shear' AND EXISTS (SELECT 1 FROM jobs p WHERE p.id = j.prep_job_id AND "
         "p.state = 'done') AND (?1 IS NULL OR EXISTS (SELECT 1 FROM campaign_jobs cj "
         "WHERE cj.campaign_id = ?1 AND cj.job_id = j.id)) ORDER BY j.id LIMIT 1");
  return q.Bind(campaign).IntOr(0);
}

// Renews one heartbeat's lease: found (held by `owner`) and whether cancellation was asked.
base::Status RenewOne(Store::Connection& c, double expires_at, const std::string& owner,
                      const Heartbeat& b, LeaseRenewal& out) {
  Stmt up(c,
          "UPDATE jobs SET lease_expires_at = ?, progress = ?, stage = ?, steps_per_s = ?, "
          "eta_s = ?, checkpoint = COALESCE(NULLIF(?, ''), checkpoint) "
          "WHERE id = ? AND state = 'running' AND lease_owner = ? "
          "RETURNING cancel_requested");
  up.Bind(expires_at).Bind(std::clamp(b.progress, 0.0, 1.0)).Bind(b.stage);
  up.Bind(b.steps_per_s).Bind(b.eta_s).Bind(b.checkpoint).Bind(b.job_id);
  up.Bind(owner);
  bool found = false, cancel = false;
  while (up.Step()) {
    found = true;
    cancel = up.Int(0) != 0;
  }
  GS_RETURN_IF_ERROR(up.status());
  if (!found) out.lost.push_back(b.job_id);
  if (found && cancel) out.cancel_requested.push_back(b.job_id);
  return base::Status::Ok();
}

// The attempt of running job `id` held by `owner` ends without a result: back to pending, the
// attempt not counted (`to` kPending), or cancelled with `reason` as its error (kCancelled).
base::Status StopAttempt(Store::Connection& c, double now, std::int64_t id,
                         const std::string& owner, JobState to, const std::string& reason) {
  GS_RETURN_IF_ERROR(LoadOwned(c, id, owner).status());
  if (to == JobState::kPending) {
    Stmt up(c,
            "UPDATE jobs SET state = 'pending', lease_owner = NULL, lease_expires_at = NULL, "
            "cancel_requested = 0, attempts = MAX(0, attempts - 1), "
            "run_seconds = run_seconds + MAX(0, ?1 - COALESCE(attempt_started_at, ?1)) "
            "WHERE id = ?2 AND state = 'running' AND lease_owner = ?3");
    GS_RETURN_IF_ERROR(up.Bind(now).Bind(id).Bind(owner).Run());
  } else {
    Stmt up(c,
            "UPDATE jobs SET state = 'cancelled', lease_owner = NULL, lease_expires_at = NULL, "
            "cancel_requested = 0, error = ?4, finished_at = ?1, "
            "run_seconds = run_seconds + MAX(0, ?1 - COALESCE(attempt_started_at, ?1)) "
            "WHERE id = ?2 AND state = 'running' AND lease_owner = ?3");
    GS_RETURN_IF_ERROR(up.Bind(now).Bind(id).Bind(owner).Bind(reason).Run());
  }
  return AddEvent(c, now, id, std::nullopt, "running", StateName(to), reason, owner);
}

// Running job `id` goes back to pending as interrupted, or fails after too many
// interruptions (failing its dependants if it is a preparation). False when it is not running.
base::Result<bool> InterruptOne(Store::Connection& c, double now, std::int64_t id,
                                const std::string& reason) {
  int interruptions = 0;
  std::string kind, owner;
  {
    Stmt q(c,
           "SELECT interruptions, kind, lease_owner FROM jobs WHERE id = ? AND state = 'running'");
    q.Bind(id);
    if (!q.Step()) {
      GS_RETURN_IF_ERROR(q.status());
      return false;
    }
    interruptions = q.Int32(0) + 1;
    kind = q.Text(1);
    owner = q.Text(2);
  }
  const bool fail = interruptions >= Store::kMaxInterruptions;
  const std::string text =
      fail ? "interrupted " + std::to_string(interruptions) + " times; last: " + reason : reason;
  {
    Stmt up(c,
            "UPDATE jobs SET state = ?1, lease_owner = NULL, lease_expires_at = NULL, "
            "cancel_requested = 0, attempts = MAX(0, attempts - 1), interruptions = ?2, "
            "error = CASE WHEN ?1 = 'failed' THEN ?3 ELSE error END, "
            "finished_at = CASE WHEN ?1 = 'failed' THEN ?4 ELSE NULL END WHERE id = ?5");
    GS_RETURN_IF_ERROR(up.Bind(fail ? "failed" : "pending")
                           .Bind(interruptions)
                           .Bind(text)
                           .Bind(now)
                           .Bind(id)
                           .Run());
  }
  GS_RETURN_IF_ERROR(
      AddEvent(c, now, id, std::nullopt, "running", fail ? "failed" : "pending", text, owner));
  if (fail && kind == "prep") {
    auto d =
        FailDependants(c, now, id, "preparation job " + std::to_string(id) + " failed: " + text);
    if (!d.ok()) return d.status();
  }
  return true;
}

// Running jobs in `ids` are interrupted (InterruptOne); how many were running.
base::Result<std::int64_t> Interrupt(Store::Connection& c, double now,
                                     const std::vector<std::int64_t>& ids,
                                     const std::string& reason) {
  std::int64_t n = 0;
  for (std::int64_t id : ids) {
    auto interrupted = InterruptOne(c, now, id, reason);
    if (!interrupted.ok()) return interrupted.status();
    if (*interrupted) ++n;
  }
  return n;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Reading jobs

base::Result<Job> Store::GetJob(std::int64_t id) {
  return impl_->Read([&](Connection& c) { return LoadJob(c, id); });
}

base::Result<std::vector<Job>> Store::JobsNotDone() {
  return impl_->Read([&](Connection& c) -> base::Result<std::vector<Job>> {
    static const JobSql sql("SELECT ", " FROM jobs j WHERE j.state != 'done' ORDER BY j.id");
    Stmt q(c, sql.c_str());
    return q.Rows(ReadJob);
  });
}

base::Status Store::NoteJob(std::int64_t id, const std::string& text, const std::string& by) {
  const double now = Now();
  return impl_->Write([&](Connection& c) -> base::Status {
    auto job = LoadJob(c, id);
    if (!job.ok()) return job.status();
    return AddEvent(c, now, id, std::nullopt, StateName(job->state), "notice", text, by);
  });
}

base::Result<std::optional<Job>> Store::FindJobByKey(const std::string& key) {
  return impl_->Read([&](Connection& c) -> base::Result<std::optional<Job>> {
    static const JobSql sql("SELECT ", " FROM jobs j WHERE j.key = ?");
    Stmt q(c, sql.c_str());
    auto rows = q.Bind(key).Rows(ReadJob);
    if (!rows.ok()) return rows.status();
    if (rows->empty()) return std::optional<Job>();
    return std::optional<Job>(std::move(rows->front()));
  });
}

base::Result<JobPage> Store::ListCampaignJobs(std::int64_t campaign_id,
                                              std::optional<JobState> state, std::int64_t offset,
                                              std::int64_t limit) {
  return impl_->Read([&](Connection& c) -> base::Result<JobPage> {
    GS_RETURN_IF_ERROR(LoadCampaign(c, campaign_id).status());
    const std::string state_name = state ? StateName(*state) : "";
    JobPage out;
    {
      Stmt q(c,
             "SELECT TOTAL(n) FROM campaign_job_counts WHERE campaign_id = ?1 "
             "AND (?2 = '' OR state = ?2)");
      q.Bind(campaign_id).Bind(state_name);
      if (q.Step()) out.total = static_cast<std::int64_t>(q.Real(0));
      GS_RETURN_IF_ERROR(q.status());
    }
    base::Result<std::vector<Job>> jobs = std::vector<Job>();
    if (!state) {
      static const JobSql sql("SELECT ",
                              " FROM campaign_jobs cj JOIN jobs j ON j.id = cj.job_id "
                              "WHERE cj.campaign_id = ?1 ORDER BY cj.job_id LIMIT ?2 OFFSET ?3");
      Stmt q(c, sql.c_str());
      jobs = q.Bind(campaign_id).Bind(limit).Bind(offset).Rows(ReadJob);
    } else {
      // One state: walk that state's jobs in id order (index jobs_by_state_id), keep the
      // campaign's.
      static const JobSql sql("SELECT ",
                              " FROM jobs j INDEXED BY jobs_by_state_id WHERE j.state = ?2 AND "
                              "EXISTS (SELECT 1 FROM campaign_jobs cj WHERE cj.campaign_id = ?1 "
                              "AND cj.job_id = j.id) ORDER BY j.id LIMIT ?3 OFFSET ?4");
      Stmt q(c, sql.c_str());
      jobs = q.Bind(campaign_id).Bind(state_name).Bind(limit).Bind(offset).Rows(ReadJob);
    }
    if (!jobs.ok()) return jobs.status();
    out.jobs = std::move(jobs).value();
    return out;
  });
}

base::Result<std::vector<std::int64_t>> Store::CampaignsOfJob(std::int64_t job_id) {
  return impl_->Read([&](Connection& c) {
    Stmt q(c, "SELECT campaign_id FROM campaign_jobs WHERE job_id = ? ORDER BY campaign_id");
    return q.Bind(job_id).Rows([](const Stmt& r) { return r.Int(0); });
  });
}

// ---------------------------------------------------------------------------------------------
// Claims and leases

base::Result<std::optional<Job>> Store::ClaimNext(const std::string& owner, double lease_seconds,
                                                  std::optional<std::int64_t> campaign) {
  const double now = Now();
  return impl_->Write([&](Connection& c) -> base::Result<std::optional<Job>> {
    auto id = NextRunnable(c, campaign);
    if (!id.ok()) return id.status();
    if (*id == 0) return std::optional<Job>();
    {
      Stmt up(c,
              "UPDATE jobs SET state = 'running', lease_owner = ?, lease_expires_at = ?, "
              "attempts = attempts + 1, cancel_requested = 0, "
              "started_at = COALESCE(started_at, ?), attempt_started_at = ? "
              "WHERE id = ? AND state = 'pending'");
      GS_RETURN_IF_ERROR(
          up.Bind(owner).Bind(now + lease_seconds).Bind(now).Bind(now).Bind(*id).Run());
    }
    auto job = LoadJob(c, *id);
    if (!job.ok()) return job.status();
    GS_RETURN_IF_ERROR(AddEvent(c, now, *id, std::nullopt, "pending", "running",
                                "claimed, attempt " + std::to_string(job->attempts), owner));
    return std::optional<Job>(std::move(job).value());
  });
}

base::Result<LeaseRenewal> Store::RenewLeases(const std::string& owner, double lease_seconds,
                                              const std::vector<Heartbeat>& beats) {
  if (beats.empty()) return LeaseRenewal{};
  auto many = RenewLeasesOfMany({{owner, beats}}, lease_seconds);
  if (!many.ok()) return many.status();
  return std::move(many->front());
}

base::Result<std::vector<LeaseRenewal>> Store::RenewLeasesOfMany(
    const std::vector<OwnerBeats>& owners, double lease_seconds) {
  const double now = Now();
  return impl_->Write([&](Connection& c) -> base::Result<std::vector<LeaseRenewal>> {
    std::vector<LeaseRenewal> out(owners.size());
    for (std::size_t i = 0; i < owners.size(); ++i) {
      for (const Heartbeat& b : owners[i].beats) {
        GS_RETURN_IF_ERROR(RenewOne(c, now + lease_seconds, owners[i].owner, b, out[i]));
      }
    }
    return out;
  });
}

// ---------------------------------------------------------------------------------------------
// Transitions of a running job

base::Status Store::CompleteJob(std::int64_t id, const std::string& owner,
                                const std::string& result_json, const ResultColumns& r,
                                const std::vector<Artifact>& files) {
  const double now = Now();
  return impl_->Write([&](Connection& c) -> base::Status {
    auto owned = LoadOwned(c, id, owner);
    if (!owned.ok()) return owned.status();
    {
      Stmt up(c,
              "UPDATE jobs SET state = 'done', progress = 1, lease_owner = NULL, "
              "lease_expires_at = NULL, cancel_requested = 0, error = NULL, finished_at = ?1, "
              "eta_s = 0, run_seconds = run_seconds + MAX(0, ?1 - COALESCE(attempt_started_at, "
              "?1)) WHERE id = ?2 AND state = 'running' AND lease_owner = ?3");
      GS_RETURN_IF_ERROR(up.Bind(now).Bind(id).Bind(owner).Run());
    }
    if (owned->kind == JobKind::kShear) {
      GS_RETURN_IF_ERROR(WriteResult(c, now, id, result_json, r));
    }
    GS_RETURN_IF_ERROR(ReplaceArtifacts(c, now, id, files));
    return AddEvent(c, now, id, std::nullopt, "running", "done",
                    "finished, attempt " + std::to_string(owned->attempts), owner);
  });
}

base::Result<FailOutcome> Store::FailAttempt(std::int64_t id, const std::string& owner,
                                             const std::string& reason) {
  const double now = Now();
  return impl_->Write([&](Connection& c) -> base::Result<FailOutcome> {
    auto owned = LoadOwned(c, id, owner);
    if (!owned.ok()) return owned.status();
    FailOutcome out;
    const bool final = owned->attempts >= owned->max_attempts;
    out.state = final ? JobState::kFailed : JobState::kPending;
    const std::string text = "attempt " + std::to_string(owned->attempts) + "/" +
                             std::to_string(owned->max_attempts) + " failed: " + reason;
    {
      Stmt up(c,
              "UPDATE jobs SET state = ?1, lease_owner = NULL, lease_expires_at = NULL, "
              "cancel_requested = 0, error = ?2, "
              "finished_at = CASE WHEN ?1 = 'failed' THEN ?3 ELSE NULL END, "
              "run_seconds = run_seconds + MAX(0, ?3 - COALESCE(attempt_started_at, ?3)) "
              "WHERE id = ?4 AND state = 'running' AND lease_owner = ?5");
      GS_RETURN_IF_ERROR(
          up.Bind(StateName(out.state)).Bind(text).Bind(now).Bind(id).Bind(owner).Run());
    }
    GS_RETURN_IF_ERROR(AddEvent(c, now, id, std::nullopt, "running", StateName(out.state),
                                text + (final ? "" : "; will retry"), owner));
    if (final && owned->kind == JobKind::kPrep) {
      auto n = FailDependants(c, now, id,
                              "preparation job " + std::to_string(id) + " failed: " + reason);
      if (!n.ok()) return n.status();
      out.dependants_failed = *n;
    }
    return out;
  });
}

base::Status Store::AddNotice(std::int64_t id, const std::string& owner, const std::string& text,
                              int max_notices) {
  const double now = Now();
  return impl_->Write([&](Connection& c) -> base::Status {
    GS_RETURN_IF_ERROR(LoadOwned(c, id, owner).status());
    if (max_notices > 0) {
      Stmt q(c, "SELECT COUNT(*) FROM events WHERE job_id = ? AND to_state = 'notice'");
      auto count = q.Bind(id).IntOr(0);
      if (!count.ok()) return count.status();
      if (*count >= max_notices) {
        return base::Status::ResourceExhausted("job " + std::to_string(id) + " has " +
                                               std::to_string(max_notices) + " notices already");
      }
    }
    return AddEvent(c, now, id, std::nullopt, "running", "notice", text, owner);
  });
}

base::Status Store::ReleaseJob(std::int64_t id, const std::string& owner,
                               const std::string& reason) {
  return impl_->Write([&, now = Now()](Connection& c) {
    return StopAttempt(c, now, id, owner, JobState::kPending, reason);
  });
}

base::Status Store::FinishCancelled(std::int64_t id, const std::string& owner,
                                    const std::string& reason) {
  return impl_->Write([&, now = Now()](Connection& c) {
    return StopAttempt(c, now, id, owner, JobState::kCancelled, reason);
  });
}

// ---------------------------------------------------------------------------------------------
// Transitions of a done job, and of jobs whose owner is gone

base::Status Store::WithdrawResult(std::int64_t id, const std::string& reason) {
  const double now = Now();
  return impl_->Write([&](Connection& c) -> base::Status {
    {
      Stmt q(c, "SELECT state FROM jobs WHERE id = ?");
      q.Bind(id);
      if (!q.Step()) {
        GS_RETURN_IF_ERROR(q.status());
        return base::Status::NotFound("job " + std::to_string(id) + " does not exist");
      }
      if (q.Text(0) != "done") {
        return base::Status::FailedPrecondition("job " + std::to_string(id) + " is " + q.Text(0) +
                                                ", not done");
      }
    }
    GS_RETURN_IF_ERROR(DropResult(c, id));
    {
      Stmt up(c,
              "UPDATE jobs SET state = 'pending', attempts = 0, interruptions = 0, "
              "progress = 0, stage = '', error = NULL, finished_at = NULL, "
              "checkpoint = NULL WHERE id = ?");
      GS_RETURN_IF_ERROR(up.Bind(id).Run());
    }
    return AddEvent(c, now, id, std::nullopt, "done", "pending", reason);
  });
}

base::Result<std::int64_t> Store::ReclaimExpired() {
  const double now = Now();
  // Most of the time there is nothing to reclaim: look without taking the write lock.
  auto any = impl_->Read([&](Connection& c) {
    Stmt q(c, "SELECT 1 FROM jobs WHERE state = 'running' AND lease_expires_at < ? LIMIT 1");
    return q.Bind(now).IntOr(0);
  });
  if (!any.ok() || *any == 0) return any;
  return impl_->Write([&](Connection& c) -> base::Result<std::int64_t> {
    auto ids = [&] {
      Stmt q(c, "SELECT id FROM jobs WHERE state = 'running' AND lease_expires_at < ? ORDER BY id");
      return q.Bind(now).Rows([](const Stmt& r) { return r.Int(0); });
    }();
    if (!ids.ok()) return ids.status();
    return Interrupt(c, now, *ids, "lease expired; reclaimed");
  });
}

base::Result<std::int64_t> Store::ReclaimOwners(
    const std::function<bool(const std::string&)>& is_dead, const std::string& reason) {
  const double now = Now();
  return impl_->Write([&](Connection& c) -> base::Result<std::int64_t> {
    std::vector<std::int64_t> ids;
    {
      Stmt q(c, "SELECT id, lease_owner FROM jobs WHERE state = 'running' ORDER BY id");
      while (q.Step()) {
        if (is_dead(q.Text(1))) ids.push_back(q.Int(0));
      }
      GS_RETURN_IF_ERROR(q.status());
    }
    return Interrupt(c, now, ids, reason);
  });
}

}  // namespace gs::store
