#include "service/fits.h"

#include <map>
#include <string>

namespace gs::service {
namespace {

// A pressure is finished when none of its jobs is pending or running (failed ones count: they
// will not add a point without a resume).
void AddCounts(nlohmann::json& entry, const store::FitGroup& g) {
  entry["jobs_done"] = g.counts.done;
  entry["jobs_total"] = g.counts.total();
  nlohmann::json per_pressure = nlohmann::json::array();
  int finished = 0;
  for (const store::PressureCounts& p : g.pressures) {
    const bool done = p.counts.pending + p.counts.running == 0;
    finished += done;
    per_pressure.push_back({{"pressure_hat", p.pressure_hat},
                            {"jobs_done", p.counts.done},
                            {"jobs_total", p.counts.total()},
                            {"finished", done}});
  }
  entry["pressures_total"] = g.pressures.size();
  entry["pressures_finished"] = finished;
  entry["pressure_jobs"] = per_pressure;
}

}  // namespace

base::Result<int> RefitStale(store::Store& store, const std::string& current_version,
                             const Fitter& fitter) {
  if (!fitter) return 0;
  auto campaigns = store.ListCampaigns();
  if (!campaigns.ok()) return campaigns.status();
  int refitted = 0;
  for (const store::Campaign& c : *campaigns) {
    auto stored = store.CampaignFits(c.id);
    if (!stored.ok()) return stored.status();
    for (const store::FitRow& f : *stored) {
      const nlohmann::json fit = nlohmann::json::parse(f.fit_json, nullptr, false);
      const bool current = fit.is_object() && fit.value("fit_version", "") == current_version;
      if (current || f.job_ids.empty()) continue;
      auto job = store.GetJob(f.job_ids.front());
      if (!job.ok()) return job.status();
      GS_RETURN_IF_ERROR(pool::UpdateFitsAfterJob(store, *job, fitter));
      ++refitted;
    }
  }
  return refitted;
}

nlohmann::json FitCache::Find(std::int64_t campaign, const std::string& group,
                              const std::vector<std::int64_t>& job_ids, double now) const {
  base::MutexLock lock(mu_);
  auto it = entries_.find({campaign, group});
  if (it == entries_.end()) return nullptr;
  if (it->second.job_ids == job_ids || now - it->second.at < max_age_s_) return it->second.fit;
  return nullptr;
}

void FitCache::Put(std::int64_t campaign, const std::string& group,
                   std::vector<std::int64_t> job_ids, nlohmann::json fit, double now) {
  base::MutexLock lock(mu_);
  entries_[{campaign, group}] = Entry{std::move(job_ids), std::move(fit), now};
}

base::Result<nlohmann::json> CampaignFitsJson(store::Store& store, std::int64_t campaign_id,
                                              const Fitter& fitter, FitCache* cache) {
  auto campaign = store.GetCampaign(campaign_id);
  if (!campaign.ok()) return campaign.status();
  auto groups = store.CampaignGroups(campaign_id);
  if (!groups.ok()) return groups.status();
  auto stored = store.CampaignFits(campaign_id);
  if (!stored.ok()) return stored.status();
  std::map<std::string, const store::FitRow*> by_key;
  for (const auto& f : *stored) by_key[f.group_key] = &f;

  nlohmann::json out = nlohmann::json::array();
  for (const store::FitGroup& g : *groups) {
    auto rows = store.GroupResults(campaign_id, g.mu, g.omega_hat_over_2pi, g.N);
    if (!rows.ok()) return rows.status();
    const bool complete = g.counts.pending + g.counts.running == 0;
    auto it = by_key.find(store::GroupKey(g.mu, g.omega_hat_over_2pi, g.N));
    nlohmann::json entry;
    if (complete && it != by_key.end() && it->second->job_ids == pool::JobIdsOf(*rows)) {
      entry = nlohmann::json::parse(it->second->fit_json, nullptr, false);
    }
    if (!entry.is_object()) {
      if (rows->empty()) {
        entry = pool::GroupStub(g, "provisional", "no results yet");
      } else if (!fitter) {
        entry = pool::GroupStub(g, "provisional", "no fitter configured");
      } else {
        const std::string key = store::GroupKey(g.mu, g.omega_hat_over_2pi, g.N);
        const std::vector<std::int64_t> ids = pool::JobIdsOf(*rows);
        const double now = store.Now();
        if (cache) entry = cache->Find(campaign_id, key, ids, now);
        if (!entry.is_object()) {
          FitRequest request = pool::FitRequestOf(*campaign);
          // A quick fit is never final: the final fit is the full one, stored once.
          request.provisional = true;
          request.quick = true;
          entry = pool::FitGroupEntry(fitter, *rows, g, request);
          if (complete && g.counts.done == g.counts.total() &&
              entry.value("status", "") == "provisional") {
            entry["reason"] = "a quick fit: the group is complete, its full fit is not stored yet";
          }
          if (cache) cache->Put(campaign_id, key, ids, entry, now);
        }
      }
    }
    AddCounts(entry, g);
    out.push_back(std::move(entry));
  }
  return out;
}

}  // namespace gs::service
