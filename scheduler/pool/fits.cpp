#include "pool/fits.h"

#include <map>
#include <string>

#include "pool/pool.h"
#include "pool/refine.h"

namespace gs::pool {
namespace {

// The entry of `fit` (a list of groups, or one group) for group `g`.
nlohmann::json PickGroup(const nlohmann::json& fit, const store::FitGroup& g) {
  if (fit.is_object()) return fit;
  if (!fit.is_array() || fit.empty()) return nullptr;
  for (const auto& entry : fit) {
    if (entry.is_object() && entry.value("N", -1) == g.N && entry.value("mu", -1.0) == g.mu &&
        entry.value("omega_hat_over_2pi", -1.0) == g.omega_hat_over_2pi) {
      return entry;
    }
  }
  return fit.front();
}

}  // namespace

nlohmann::json GroupStub(const store::FitGroup& g, const char* status, const std::string& reason) {
  return {{"mu", g.mu},
          {"omega_hat_over_2pi", g.omega_hat_over_2pi},
          {"N", g.N},
          {"status", status},
          {"reason", reason}};
}

std::vector<std::int64_t> JobIdsOf(const std::vector<store::ResultRow>& rows) {
  std::vector<std::int64_t> ids;
  ids.reserve(rows.size());
  for (const auto& r : rows) ids.push_back(r.job_id);
  return ids;
}

nlohmann::json FitGroupEntry(const Fitter& fitter, const std::vector<store::ResultRow>& all,
                             const store::FitGroup& g, const FitRequest& request) {
  // A row whose indexed moduli disagree with its stored result (a damaged database) is left
  // out and named, never fitted.
  std::vector<store::ResultRow> rows;
  nlohmann::json withheld = nlohmann::json::array();
  rows.reserve(all.size());
  for (const store::ResultRow& r : all) {
    if (ResultIsConsistent(r)) {
      rows.push_back(r);
    } else {
      withheld.push_back(r.job_id);
    }
  }
  nlohmann::json entry;
  if (rows.empty()) {
    entry = GroupStub(g, "cannot_fit", "no result of the group passed its consistency check");
  } else {
    try {
      entry = PickGroup(fitter(rows, request), g);
    } catch (const std::exception& e) {
      entry = GroupStub(g, "cannot_fit", std::string("fit failed: ") + e.what());
    }
  }
  if (!entry.is_object()) entry = GroupStub(g, "cannot_fit", "the fit returned no group");
  if (!withheld.empty()) entry["withheld_job_ids"] = withheld;
  if (request.provisional && entry.value("status", "") == "final") entry["status"] = "provisional";
  return entry;
}

FitRequest FitRequestOf(const store::Campaign& campaign) {
  FitRequest r;
  auto spec = nlohmann::json::parse(campaign.spec_json, nullptr, false);
  if (spec.is_object() && spec.contains("fit") && spec["fit"].is_object()) {
    const auto& range = spec["fit"].value("beta_range", nlohmann::json());
    if (range.is_array() && range.size() == 2 && range[0].is_number() && range[1].is_number()) {
      r.beta_min = range[0].get<double>();
      r.beta_max = range[1].get<double>();
    }
  }
  return r;
}

// The full fit of the group (mu, omega, n) of campaign c, stored when the group is complete.
// Sets *stored when it stored one.
base::Status FitGroupIfComplete(store::Store& store, std::int64_t c, double mu, double omega, int n,
                                const Fitter& fitter, bool* stored) {
  auto counts = store.GroupCounts(c, mu, omega, n);
  if (!counts.ok()) return counts.status();
  const store::FitGroup g{mu, omega, n, *counts, {}};
  if (g.counts.pending + g.counts.running > 0 || g.counts.done == 0) return base::Status::Ok();
  auto campaign = store.GetCampaign(c);
  if (!campaign.ok()) return campaign.status();
  auto rows = store.GroupResults(c, g.mu, g.omega_hat_over_2pi, g.N);
  if (!rows.ok()) return rows.status();
  FitRequest request = FitRequestOf(*campaign);
  request.provisional = g.counts.done < g.counts.total();
  std::optional<RefineStep> refine;
  if (!request.provisional) {
    auto planned = PlanRefineStep(store, *campaign, g, static_cast<std::int64_t>(rows->size()));
    if (!planned.ok()) return planned.status();
    refine = std::move(*planned);
    if (refine) request.refine = refine->ask;
  }
  nlohmann::json entry = FitGroupEntry(fitter, *rows, g, request);
  store::FitRow row;
  row.campaign_id = c;
  row.group_key = store::GroupKey(g.mu, g.omega_hat_over_2pi, g.N);
  row.mu = g.mu;
  row.omega_hat_over_2pi = g.omega_hat_over_2pi;
  row.N = g.N;
  std::string status = entry.value("status", "cannot_fit");
  if (status != "final" && status != "provisional") status = "cannot_fit";
  row.status = status;
  row.fit_json = entry.dump();
  row.job_ids = JobIdsOf(*rows);
  if (refine) {
    GS_RETURN_IF_ERROR(StoreFitWithRound(store, *refine, std::move(entry), std::move(row)));
  } else {
    GS_RETURN_IF_ERROR(store.StoreFit(row));
  }
  if (stored) *stored = true;
  return base::Status::Ok();
}

base::Status UpdateFitsAfterJob(store::Store& store, const store::Job& job, const Fitter& fitter) {
  if (!fitter || job.kind != store::JobKind::kShear) return base::Status::Ok();
  auto campaigns = store.CampaignsOfJob(job.id);
  if (!campaigns.ok()) return campaigns.status();
  for (std::int64_t c : *campaigns) {
    GS_RETURN_IF_ERROR(FitGroupIfComplete(store, c, job.point.mu, job.point.omega_hat_over_2pi,
                                          job.point.N, fitter, nullptr));
  }
  return base::Status::Ok();
}

base::Result<int> FitCompleteGroups(store::Store& store, const Fitter& fitter,
                                    std::optional<std::int64_t> campaign) {
  if (!fitter) return 0;
  auto stale = store.GroupsNeedingFit(campaign);
  if (!stale.ok()) return stale.status();
  int n = 0;
  for (const store::StaleGroup& g : *stale) {
    bool stored = false;
    GS_RETURN_IF_ERROR(
        FitGroupIfComplete(store, g.campaign_id, g.mu, g.omega_hat_over_2pi, g.N, fitter, &stored));
    n += stored ? 1 : 0;
  }
  return n;
}

}  // namespace gs::pool
