// Linking jobs to campaigns: SubmitCampaign creates a campaign and links its jobs,
// ExtendCampaign links more to one, StoreFitAndRound those of a refine round with its fit. A job
// whose key is stored already is linked, not added again (and put back to pending when it had
// failed or was cancelled). Each is one transaction; the jobs themselves come from graph/graph.h
// (a spec's job graph).
#include <functional>
#include <map>
#include <set>
#include <unordered_map>

#include "store/store.h"
#include "store/store_internal.h"

namespace gs::store {

namespace {

// The job counts and first start of a campaign whose links were all just written (schema 0004).
base::Status CountCampaignJobs(Store::Connection& c, std::int64_t campaign_id) {
  {
    Stmt clear(c, "DELETE FROM campaign_job_counts WHERE campaign_id = ?");
    GS_RETURN_IF_ERROR(clear.Bind(campaign_id).Run());
  }
  {
    Stmt count(
        c,
        "INSERT INTO campaign_job_counts (campaign_id, kind, state, n) "
        "SELECT ?1, j.kind, j.state, COUNT(*) FROM campaign_jobs cj "
        "JOIN jobs j ON j.id = cj.job_id WHERE cj.campaign_id = ?1 GROUP BY j.kind, j.state");
    GS_RETURN_IF_ERROR(count.Bind(campaign_id).Run());
  }
  Stmt started(c,
               "UPDATE campaigns SET first_started_at = (SELECT MIN(j.started_at) "
               "FROM campaign_jobs cj JOIN jobs j ON j.id = cj.job_id WHERE cj.campaign_id = ?1) "
               "WHERE id = ?1");
  return started.Bind(campaign_id).Run();
}

// Told of each job newly linked to the campaign and the state it had before ("new" for a row
// just added).
using LinkedJob =
    std::function<void(const NewJob& job, std::int64_t id, const std::string& state_before)>;

// Adds the jobs of a submission that are not stored yet and links every one to the campaign (a
// failed or cancelled stored job is put back to pending). One Linker per transaction.
class Linker {
 public:
  Linker(Store::Connection& c, double now, std::int64_t campaign_id, int max_attempts,
         const char* requeue_reason, SubmitResult& out, LinkedJob linked = {})
      : c_(c),
        now_(now),
        campaign_id_(campaign_id),
        max_attempts_(max_attempts),
        requeue_reason_(requeue_reason),
        out_(out),
        linked_(std::move(linked)) {
    ids_.reserve(1024);
  }

  // Links every batch of `next_batch`, preparations of a batch first, so that every shear job
  // finds its preparation's id.
  base::Status LinkAll(const Store::JobBatchSource& next_batch) {
    std::vector<NewJob> jobs;
    for (;;) {
      GS_RETURN_IF_ERROR(next_batch(jobs));
      if (jobs.empty()) return base::Status::Ok();
      for (JobKind pass : {JobKind::kPrep, JobKind::kShear}) {
        for (const NewJob& job : jobs) {
          if (job.kind != pass || ids_.count(job.key)) continue;
          GS_RETURN_IF_ERROR(Link(job));
        }
      }
    }
  }
  // Distinct jobs seen (linked now or before).
  std::int64_t jobs_seen() const { return static_cast<std::int64_t>(ids_.size()); }

 private:
  struct Stored {
    std::int64_t id = 0;
    std::string state_before;
  };

  base::Status Link(const NewJob& job) {
    auto stored = AddOrFind(job);
    if (!stored.ok()) return stored.status();
    ids_.emplace(job.key, stored->id);
    Stmt link(c_, "INSERT OR IGNORE INTO campaign_jobs (campaign_id, job_id) VALUES (?, ?)");
    GS_RETURN_IF_ERROR(link.Bind(campaign_id_).Bind(stored->id).Run());
    if (linked_ && sqlite3_changes(c_.db()) == 1) linked_(job, stored->id, stored->state_before);
    return base::Status::Ok();
  }

  // The job's row: added now, or the stored one of its key (requeued if need be).
  base::Result<Stored> AddOrFind(const NewJob& job) {
    auto prep_id = PrepIdOf(job);
    if (!prep_id.ok()) return prep_id.status();
    auto protocol_id = ProtocolIdOf(job.protocol_json);
    if (!protocol_id.ok()) return protocol_id.status();
    Stmt ins(c_,
             "INSERT INTO jobs (kind, key, params_json, protocol_id, prep_job_id, n, seed, "
             "mu, pressure_hat, gamma0_eff, omega_hat_over_2pi, max_attempts, created_at) "
             "VALUES (?, ?, '', ?, ?, ?, ?, ?, ?, ?, ?, ?, ?) ON CONFLICT (key) DO NOTHING");
    ins.Bind(KindName(job.kind)).Bind(job.key).Bind(*protocol_id).Bind(*prep_id);
    ins.Bind(job.point.N).Bind(job.point.seed).Bind(job.point.mu).Bind(job.point.pressure_hat);
    ins.Bind(job.point.gamma0_eff).Bind(job.point.omega_hat_over_2pi).Bind(max_attempts_);
    GS_RETURN_IF_ERROR(ins.Bind(now_).Run());
    if (sqlite3_changes(c_.db()) == 1) {
      ++out_.jobs_new;
      return Stored{sqlite3_last_insert_rowid(c_.db()), "new"};
    }
    return FindStored(job);
  }

  // A shear job's preparation: in this submission, or stored. nullopt for a preparation.
  base::Result<std::optional<std::int64_t>> PrepIdOf(const NewJob& job) {
    if (job.kind != JobKind::kShear) return std::optional<std::int64_t>();
    auto it = ids_.find(job.prep_key);
    if (it != ids_.end()) return std::optional<std::int64_t>(it->second);
    Stmt find(c_, "SELECT id FROM jobs WHERE key = ? AND kind = 'prep'");
    auto id = find.Bind(job.prep_key).IntOr(0);
    if (!id.ok()) return id.status();
    if (*id == 0) {
      return base::Status::InvalidArgument("shear job " + job.key +
                                           " names an unknown preparation " + job.prep_key);
    }
    return std::optional<std::int64_t>(*id);
  }

  // The id of a protocol's row, added when new.
  base::Result<std::int64_t> ProtocolIdOf(const std::string& json) {
    auto [it, added] = protocol_ids_.try_emplace(json, 0);
    if (!added) return it->second;
    Stmt up(c_,
            "INSERT INTO protocols (json) VALUES (?) ON CONFLICT (json) DO UPDATE SET "
            "json = excluded.json RETURNING id");
    up.Bind(json);
    if (up.Step()) it->second = up.Int(0);
    GS_RETURN_IF_ERROR(up.Run());
    return it->second;
  }

  // The stored job of `job`'s key, put back to pending if it had failed or was cancelled.
  base::Result<Stored> FindStored(const NewJob& job) {
    Stored out;
    {
      Stmt find(c_, "SELECT id, state, kind FROM jobs WHERE key = ?");
      find.Bind(job.key);
      if (!find.Step()) {
        GS_RETURN_IF_ERROR(find.status());
        return base::Status::Internal("job " + job.key + " vanished during submission");
      }
      out = {find.Int(0), find.Text(1)};
      if (find.Text(2) != KindName(job.kind)) {
        return base::Status::FailedPrecondition("key " + job.key +
                                                " is stored as a job of another kind");
      }
    }
    if (out.state_before == "failed" || out.state_before == "cancelled") {
      GS_RETURN_IF_ERROR(Requeue(out));
    }
    return out;
  }

  base::Status Requeue(const Stored& job) {
    const std::string reason = std::string(requeue_reason_) + std::to_string(campaign_id_);
    GS_RETURN_IF_ERROR(
        AddEvent(c_, now_, job.id, campaign_id_, job.state_before.c_str(), "pending", reason));
    Stmt up(c_,
            "UPDATE jobs SET state = 'pending', attempts = 0, interruptions = 0, "
            "error = NULL, cancel_requested = 0, finished_at = NULL WHERE id = ?");
    GS_RETURN_IF_ERROR(up.Bind(job.id).Run());
    ++out_.jobs_requeued;
    return base::Status::Ok();
  }

  Store::Connection& c_;
  const double now_;
  const std::int64_t campaign_id_;
  const int max_attempts_;
  const char* const requeue_reason_;
  SubmitResult& out_;
  const LinkedJob linked_;
  std::unordered_map<std::string, std::int64_t> ids_;  // keys seen, to their ids
  std::unordered_map<std::string, std::int64_t> protocol_ids_;
};

base::Result<std::optional<std::int64_t>> FindCampaignIn(Store::Connection& c,
                                                         const std::string& name,
                                                         const std::string& spec_canonical) {
  Stmt find(c, "SELECT id FROM campaigns WHERE name = ? AND spec_canonical = ?");
  auto id = find.Bind(name).Bind(spec_canonical).IntOr(0);
  if (!id.ok()) return id.status();
  if (*id == 0) return std::optional<std::int64_t>();
  return std::optional<std::int64_t>(*id);
}

base::Result<std::int64_t> InsertCampaign(Store::Connection& c, double now, const std::string& name,
                                          const std::string& spec_canonical,
                                          const std::string& spec_json) {
  Stmt ins(c,
           "INSERT INTO campaigns (name, spec_canonical, spec_json, created_at, updated_at) "
           "VALUES (?, ?, ?, ?, ?)");
  GS_RETURN_IF_ERROR(ins.Bind(name).Bind(spec_canonical).Bind(spec_json).Bind(now).Bind(now).Run());
  return static_cast<std::int64_t>(sqlite3_last_insert_rowid(c.db()));
}

// kFailedPrecondition when a campaign other than `id` of the same name is `spec_canonical`.
base::Status CheckSpecIsFree(Store::Connection& c, std::int64_t id, const std::string& name,
                             const std::string& spec_canonical) {
  Stmt find(c, "SELECT id FROM campaigns WHERE name = ? AND spec_canonical = ? AND id <> ?");
  auto other = find.Bind(name).Bind(spec_canonical).Bind(id).IntOr(0);
  if (!other.ok()) return other.status();
  if (*other == 0) return base::Status::Ok();
  return base::Status::FailedPrecondition(
      "campaign " + std::to_string(*other) +
      " is this spec already (it was submitted as a campaign of its own)");
}

std::string ExtendedText(const ExtendResult& out) {
  return "extended: " + std::to_string(out.jobs_added) + " jobs added (" +
         std::to_string(out.jobs_new) + " new, " + std::to_string(out.shear_jobs_done_already) +
         " shear jobs done already), " + std::to_string(out.jobs_total) + " in all; " +
         std::to_string(out.groups_changed) + " fit group(s) to fit again";
}

// The refine rounds already stored for the round's group: whether `round` is the next one.
base::Result<bool> IsNextRound(Store::Connection& c, const RefineRound& round) {
  Stmt last(c,
            "SELECT round, fit_jobs FROM refine_rounds WHERE campaign_id = ? AND group_key = ? "
            "ORDER BY round DESC LIMIT 1");
  last.Bind(round.campaign_id).Bind(round.group_key);
  const bool any = last.Step();
  GS_RETURN_IF_ERROR(last.status());
  if (!any) return round.round == 1;
  return round.round == last.Int32(0) + 1 && round.fit_jobs != last.Int(1);
}

std::string RoundText(const RefineRound& r) {
  std::string text = r.group_key + " round " + std::to_string(r.round) + " (fit of " +
                     std::to_string(r.fit_jobs) + " jobs" +
                     (r.exponents.empty() ? std::string() : ", " + r.exponents) + "): ";
  if (r.why_done.empty()) return text + std::to_string(r.jobs_added) + " jobs added";
  return text + "done, " + r.why_done;
}

}  // namespace

base::Result<SubmitResult> Store::SubmitCampaign(const std::string& name,
                                                 const std::string& spec_canonical,
                                                 const std::string& spec_json,
                                                 const std::vector<NewJob>& jobs,
                                                 int max_attempts) {
  bool given = false;
  return SubmitCampaignBatches(
      name, spec_canonical, spec_json,
      [&](std::vector<NewJob>& batch) -> base::Status {
        batch.clear();
        if (!given) batch = jobs;
        given = true;
        return base::Status::Ok();
      },
      max_attempts);
}

base::Result<SubmitResult> Store::SubmitCampaignBatches(const std::string& name,
                                                        const std::string& spec_canonical,
                                                        const std::string& spec_json,
                                                        const JobBatchSource& next_batch,
                                                        int max_attempts) {
  if (max_attempts < 1) return base::Status::InvalidArgument("max_attempts must be at least 1");
  return impl_->Write([&, now = Now()](Connection& c) -> base::Result<SubmitResult> {
    SubmitResult out;
    auto found = FindCampaignIn(c, name, spec_canonical);
    if (!found.ok()) return found.status();
    if (*found) {
      // The same campaign again: nothing changes.
      out.campaign_id = **found;
      auto total = CountLinks(c, out.campaign_id);
      if (!total.ok()) return total.status();
      out.jobs_total = *total;
      return out;
    }
    out.created = true;
    auto id = InsertCampaign(c, now, name, spec_canonical, spec_json);
    if (!id.ok()) return id.status();
    out.campaign_id = *id;
    Linker linker(c, now, out.campaign_id, max_attempts, "requeued by new campaign ", out);
    GS_RETURN_IF_ERROR(linker.LinkAll(next_batch));
    out.jobs_total = linker.jobs_seen();
    GS_RETURN_IF_ERROR(CountCampaignJobs(c, out.campaign_id));
    GS_RETURN_IF_ERROR(AddEvent(c, now, std::nullopt, out.campaign_id, nullptr, "created",
                                "submitted: " + std::to_string(out.jobs_total) + " jobs, " +
                                    std::to_string(out.jobs_new) + " new"));
    return out;
  });
}

base::Result<ExtendResult> Store::ExtendCampaign(std::int64_t id, const std::string& spec_canonical,
                                                 const std::string& spec_json,
                                                 const JobBatchSource& next_batch,
                                                 int max_attempts) {
  if (max_attempts < 1) return base::Status::InvalidArgument("max_attempts must be at least 1");
  return impl_->Write([&, now = Now()](Connection& c) -> base::Result<ExtendResult> {
    auto campaign = LoadCampaign(c, id);
    if (!campaign.ok()) return campaign.status();
    GS_RETURN_IF_ERROR(CheckSpecIsFree(c, id, campaign->name, spec_canonical));
    ExtendResult out;
    out.campaign_id = id;
    SubmitResult linked;
    linked.campaign_id = id;
    std::set<std::string> groups;  // fit groups that gained jobs: their stored fits are stale
    Linker linker(
        c, now, id, max_attempts, "requeued by extending campaign ", linked,
        [&](const NewJob& job, std::int64_t, const std::string& state_before) {
          ++out.jobs_added;
          if (job.kind != JobKind::kShear) return;
          ++out.shear_jobs_added;
          if (state_before == "done") ++out.shear_jobs_done_already;
          groups.insert(GroupKey(job.point.mu, job.point.omega_hat_over_2pi, job.point.N));
        });
    GS_RETURN_IF_ERROR(linker.LinkAll(next_batch));
    out.jobs_new = linked.jobs_new;
    out.jobs_requeued = linked.jobs_requeued;
    out.groups_changed = static_cast<std::int64_t>(groups.size());
    for (const std::string& g : groups) GS_RETURN_IF_ERROR(DropFit(c, id, g));
    {
      Stmt up(c,
              "UPDATE campaigns SET spec_canonical = ?, spec_json = ?, cancelled = 0, "
              "updated_at = ? WHERE id = ?");
      GS_RETURN_IF_ERROR(up.Bind(spec_canonical).Bind(spec_json).Bind(now).Bind(id).Run());
    }
    auto total = CountLinks(c, id);
    if (!total.ok()) return total.status();
    out.jobs_total = *total;
    GS_RETURN_IF_ERROR(CountCampaignJobs(c, id));
    GS_RETURN_IF_ERROR(AddEvent(c, now, std::nullopt, id, nullptr, "extended", ExtendedText(out)));
    return out;
  });
}

base::Result<bool> Store::StoreFitAndRound(const FitRow& fit, RefineRound round,
                                           const std::vector<NewJob>& jobs,
                                           const std::map<std::string, std::string>& reasons) {
  return impl_->Write([&, now = Now()](Connection& c) -> base::Result<bool> {
    GS_RETURN_IF_ERROR(WriteFit(c, now, fit));
    auto next = IsNextRound(c, round);
    if (!next.ok()) return next.status();
    if (!*next) return false;
    Stmt attempts(c,
                  "SELECT MAX(j.max_attempts) FROM campaign_jobs cj JOIN jobs j ON j.id = "
                  "cj.job_id WHERE cj.campaign_id = ?");
    auto max_attempts = attempts.Bind(round.campaign_id).IntOr(3);
    if (!max_attempts.ok()) return max_attempts.status();
    SubmitResult linked;
    linked.campaign_id = round.campaign_id;
    std::vector<std::pair<std::int64_t, std::string>> added;  // shear jobs and their reasons
    Linker linker(c, now, round.campaign_id,
                  static_cast<int>(std::max<std::int64_t>(1, *max_attempts)),
                  "requeued by a refine round of campaign ", linked,
                  [&](const NewJob& job, std::int64_t id, const std::string&) {
                    if (job.kind != JobKind::kShear) return;
                    const auto it = reasons.find(job.key);
                    added.emplace_back(id, it == reasons.end() ? std::string() : it->second);
                  });
    bool given = false;
    GS_RETURN_IF_ERROR(linker.LinkAll([&](std::vector<NewJob>& batch) {
      batch.clear();
      if (!given) batch = jobs;
      given = true;
      return base::Status::Ok();
    }));
    for (const auto& [id, reason] : added) {
      Stmt up(c,
              "UPDATE campaign_jobs SET refine_round = ?, reason = ? WHERE campaign_id = ? AND "
              "job_id = ?");
      GS_RETURN_IF_ERROR(
          up.Bind(round.round).BindOrNull(reason.c_str()).Bind(round.campaign_id).Bind(id).Run());
    }
    round.jobs_added = static_cast<std::int64_t>(added.size());
    {
      Stmt ins(c,
               "INSERT INTO refine_rounds (campaign_id, group_key, round, fit_jobs, jobs_added, "
               "why_done, created_at) VALUES (?, ?, ?, ?, ?, ?, ?)");
      ins.Bind(round.campaign_id).Bind(round.group_key).Bind(round.round).Bind(round.fit_jobs);
      ins.Bind(round.jobs_added).BindOrNull(round.why_done.c_str()).Bind(now);
      GS_RETURN_IF_ERROR(ins.Run());
    }
    if (!added.empty()) {
      Stmt up(c, "UPDATE campaigns SET updated_at = ? WHERE id = ?");
      GS_RETURN_IF_ERROR(up.Bind(now).Bind(round.campaign_id).Run());
      GS_RETURN_IF_ERROR(CountCampaignJobs(c, round.campaign_id));
    }
    GS_RETURN_IF_ERROR(
        AddEvent(c, now, std::nullopt, round.campaign_id, nullptr, "refine", RoundText(round)));
    return true;
  });
}

}  // namespace gs::store
