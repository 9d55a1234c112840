// Campaigns: finding, reading and summarising them, and cancelling and resuming one (a change
// to all its jobs in one transaction with one event). Submitting and extending, which link
// jobs to a campaign, are in campaign_jobs.cpp.
#include <algorithm>

#include "store/store.h"
#include "store/store_internal.h"

namespace gs::store {

namespace {

#define GS_CAMPAIGN_COLUMNS \
  "c.id, c.name, c.spec_json, c.cancelled, c.created_at, c.updated_at, c.archived"

// The columns in the order of GS_CAMPAIGN_COLUMNS, which is Campaign's.
Campaign ReadCampaign(const Stmt& s) {
  return Campaign{s.Int(0),  s.Text(1), s.Text(2),    s.Int(3) != 0,
                  s.Real(4), s.Real(5), s.Int(6) != 0};
}

// The job counts of a summary, from the counts kept by triggers (schema 0002): a few rows
// however large the campaign. Returns the progress of its done jobs (one each).
base::Result<double> LoadCounts(Store::Connection& c, std::int64_t id, CampaignSummary& out) {
  Stmt s(c, "SELECT kind, state, n FROM campaign_job_counts WHERE campaign_id = ?");
  s.Bind(id);
  double done = 0;
  while (s.Step()) {
    std::string kind = s.Text(0), state = s.Text(1);
    std::int64_t n = s.Int(2);
    AddToCounts(out.counts, state, n);
    if (kind == "shear") AddToCounts(out.shear_counts, state, n);
    if (state == "done") done += static_cast<double>(n);
  }
  GS_RETURN_IF_ERROR(s.status());
  return done;
}

base::Result<std::optional<double>> LoadFirstStart(Store::Connection& c, std::int64_t id) {
  Stmt s(c, "SELECT first_started_at FROM campaigns WHERE id = ?");
  s.Bind(id);
  std::optional<double> out;
  if (s.Step()) out = s.OptReal(0);
  GS_RETURN_IF_ERROR(s.status());
  return out;
}

// The progress of the campaign's running jobs, each in [0, 1].
base::Result<double> RunningProgress(Store::Connection& c, std::int64_t id) {
  Stmt s(c,
         "SELECT TOTAL(MIN(MAX(j.progress, 0), 1)) FROM jobs j WHERE j.state = 'running' AND "
         "EXISTS (SELECT 1 FROM campaign_jobs cj WHERE cj.campaign_id = ? AND cj.job_id = j.id)");
  s.Bind(id);
  const double out = s.Step() ? s.Real(0) : 0;
  GS_RETURN_IF_ERROR(s.status());
  return out;
}

// What a summary says the campaign is, from its counts and cancelled flag.
std::string SummaryState(const JobCounts& k, bool cancelled) {
  if (k.running > 0) return cancelled ? "cancelling" : "running";
  if (k.pending > 0) return cancelled ? "cancelled" : "pending";
  if (k.done == k.total()) return "done";
  if (cancelled || k.cancelled > 0) return "cancelled";
  return "failed";
}

base::Result<CampaignSummary> LoadSummary(Store::Connection& c, std::int64_t id, double now) {
  auto campaign = LoadCampaign(c, id);
  if (!campaign.ok()) return campaign.status();
  CampaignSummary out;
  out.campaign = std::move(campaign).value();
  auto done = LoadCounts(c, id, out);
  if (!done.ok()) return done.status();
  auto first_started_at = LoadFirstStart(c, id);
  if (!first_started_at.ok()) return first_started_at.status();
  out.first_started_at = *first_started_at;
  auto running = RunningProgress(c, id);
  if (!running.ok()) return running.status();
  const JobCounts& k = out.counts;
  const std::int64_t total = k.total();
  out.progress = total > 0 ? (*done + *running) / static_cast<double>(total) : 1.0;
  const bool active = k.pending + k.running > 0;
  if (active && out.first_started_at && out.progress > 0) {
    double elapsed = std::max(0.0, now - *out.first_started_at);
    out.eta_s = elapsed * (1 - out.progress) / out.progress;
  }
  out.state = SummaryState(k, out.campaign.cancelled);
  return out;
}

}  // namespace

base::Result<Campaign> LoadCampaign(Store::Connection& c, std::int64_t id) {
  Stmt s(c, "SELECT " GS_CAMPAIGN_COLUMNS " FROM campaigns c WHERE c.id = ?");
  s.Bind(id);
  if (s.Step()) return ReadCampaign(s);
  if (!s.status().ok()) return s.status();
  return base::Status::NotFound("campaign " + std::to_string(id) + " does not exist");
}

base::Result<std::int64_t> CountLinks(Store::Connection& c, std::int64_t campaign_id) {
  Stmt count(c, "SELECT COUNT(*) FROM campaign_jobs WHERE campaign_id = ?");
  return count.Bind(campaign_id).IntOr(0);
}

base::Result<std::optional<std::int64_t>> Store::FindCampaign(const std::string& name,
                                                              const std::string& spec_canonical) {
  return impl_->Read([&](Connection& c) -> base::Result<std::optional<std::int64_t>> {
    Stmt find(c, "SELECT id FROM campaigns WHERE name = ? AND spec_canonical = ?");
    auto ids = find.Bind(name).Bind(spec_canonical).Rows([](const Stmt& r) { return r.Int(0); });
    if (!ids.ok()) return ids.status();
    if (ids->empty()) return std::optional<std::int64_t>();
    return std::optional<std::int64_t>(ids->front());
  });
}

base::Result<Campaign> Store::GetCampaign(std::int64_t id) {
  return impl_->Read([&](Connection& c) { return LoadCampaign(c, id); });
}

base::Result<std::vector<Campaign>> Store::ListCampaigns() {
  return impl_->Read([&](Connection& c) {
    Stmt q(c, "SELECT " GS_CAMPAIGN_COLUMNS " FROM campaigns c ORDER BY c.id");
    return q.Rows(ReadCampaign);
  });
}

base::Result<CampaignSummary> Store::Summarize(std::int64_t id) {
  const double now = Now();
  return impl_->Read([&](Connection& c) { return LoadSummary(c, id, now); });
}

base::Result<std::vector<CampaignSummary>> Store::SummarizeAll() {
  const double now = Now();
  return impl_->Read([&](Connection& c) -> base::Result<std::vector<CampaignSummary>> {
    auto ids = [&] {
      Stmt q(c, "SELECT id FROM campaigns ORDER BY id");
      return q.Rows([](const Stmt& r) { return r.Int(0); });
    }();
    if (!ids.ok()) return ids.status();
    std::vector<CampaignSummary> out;
    for (std::int64_t id : *ids) {
      auto r = LoadSummary(c, id, now);
      if (!r.ok()) return r.status();
      out.push_back(std::move(r).value());
    }
    return out;
  });
}

// Jobs of campaign ?1 that no other, not cancelled, campaign also holds.
#define GS_UNSHARED_JOBS_OF_CAMPAIGN                                                  \
  "SELECT cj.job_id FROM campaign_jobs cj WHERE cj.campaign_id = ?1 AND NOT EXISTS (" \
  "SELECT 1 FROM campaign_jobs o JOIN campaigns oc ON oc.id = o.campaign_id "         \
  "WHERE o.job_id = cj.job_id AND o.campaign_id <> ?1 AND oc.cancelled = 0)"

base::Status Store::CancelCampaign(std::int64_t id, const std::string& reason) {
  const double now = Now();
  return impl_->Write([&](Connection& c) -> base::Status {
    auto summary = LoadSummary(c, id, now);
    if (!summary.ok()) return summary.status();
    if (summary->counts.pending + summary->counts.running == 0) {
      return base::Status::FailedPrecondition("campaign " + std::to_string(id) + " is " +
                                              summary->state + ": nothing to cancel");
    }
    // One event for the action, not one per job: a campaign of 10^5 jobs cancelled and
    // resumed a few times would otherwise fill the log. The jobs keep the reason as their error.
    {
      Stmt up(c,
              "UPDATE jobs SET state = 'cancelled', error = ?3, finished_at = ?2 "
              "WHERE state = 'pending' AND id IN (" GS_UNSHARED_JOBS_OF_CAMPAIGN ")");
      GS_RETURN_IF_ERROR(up.Bind(id).Bind(now).Bind(reason).Run());
    }
    {
      Stmt up(c,
              "UPDATE jobs SET cancel_requested = 1 "
              "WHERE state = 'running' AND id IN (" GS_UNSHARED_JOBS_OF_CAMPAIGN ")");
      GS_RETURN_IF_ERROR(up.Bind(id).Run());
    }
    {
      Stmt up(c, "UPDATE campaigns SET cancelled = 1, updated_at = ? WHERE id = ?");
      GS_RETURN_IF_ERROR(up.Bind(now).Bind(id).Run());
    }
    return AddEvent(c, now, std::nullopt, id, summary->state.c_str(), "cancelled", reason);
  });
}

base::Status Store::SetCampaignArchived(std::int64_t id, bool archived, const std::string& reason) {
  const double now = Now();
  return impl_->Write([&](Connection& c) -> base::Status {
    auto campaign = LoadCampaign(c, id);
    if (!campaign.ok()) return campaign.status();
    if (campaign->archived == archived) {
      return base::Status::FailedPrecondition(
          "campaign " + std::to_string(id) +
          (archived ? " is archived already" : " is not archived"));
    }
    Stmt up(c, "UPDATE campaigns SET archived = ?, updated_at = ? WHERE id = ?");
    GS_RETURN_IF_ERROR(up.Bind(archived ? 1 : 0).Bind(now).Bind(id).Run());
    return AddEvent(c, now, std::nullopt, id, archived ? "listed" : "archived",
                    archived ? "archived" : "listed", reason);
  });
}

base::Status Store::ResumeCampaign(std::int64_t id, const std::string& reason) {
  const double now = Now();
  return impl_->Write([&](Connection& c) -> base::Status {
    auto summary = LoadSummary(c, id, now);
    if (!summary.ok()) return summary.status();
    const JobCounts& k = summary->counts;
    if (k.failed + k.cancelled == 0 && !summary->campaign.cancelled) {
      return base::Status::FailedPrecondition("campaign " + std::to_string(id) + " is " +
                                              summary->state + ": nothing to resume");
    }
    if (k.failed + k.cancelled == 0 && k.pending + k.running == 0) {
      return base::Status::FailedPrecondition("campaign " + std::to_string(id) +
                                              " is done: nothing to resume");
    }
    {
      Stmt up(c,
              "UPDATE jobs SET state = 'pending', attempts = 0, interruptions = 0, error = NULL, "
              "cancel_requested = 0, finished_at = NULL WHERE state IN ('failed', 'cancelled') "
              "AND id IN (SELECT job_id FROM campaign_jobs WHERE campaign_id = ?)");
      GS_RETURN_IF_ERROR(up.Bind(id).Run());
    }
    {
      Stmt up(c,
              "UPDATE jobs SET cancel_requested = 0 WHERE state = 'running' "
              "AND id IN (SELECT job_id FROM campaign_jobs WHERE campaign_id = ?)");
      GS_RETURN_IF_ERROR(up.Bind(id).Run());
    }
    {
      Stmt up(c, "UPDATE campaigns SET cancelled = 0, updated_at = ? WHERE id = ?");
      GS_RETURN_IF_ERROR(up.Bind(now).Bind(id).Run());
    }
    return AddEvent(c, now, std::nullopt, id, summary->state.c_str(), "resumed", reason);
  });
}

}  // namespace gs::store
