// Fits of a campaign's groups: computed when a group's last shear job finishes, stored with
// the ids of the jobs they used, and shown as provisional while a group is incomplete.
//
// The fit itself is a Fitter (production: gs::fit::FitGroups over the points, wired by the
// CLI), so the pool and its tests do not depend on the fitting code.
#pragma once

#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <vector>

#include "base/status.h"
#include "store/store.h"

namespace gs::pool {

struct FitRequest {
  double beta_min = 0.5, beta_max = 2.0;  // the spec's fit.beta_range
  bool provisional = false;               // the group is not complete
  bool quick = false;                     // a provisional view: cheaper error estimates
};

// Returns the JSON list of fit groups (DESIGN.md §2) for `points`, all of one group.
using Fitter =
    std::function<nlohmann::json(const std::vector<store::ResultRow>& points, const FitRequest&)>;

// fit.beta_range of the campaign's spec (defaults 0.5, 2.0).
FitRequest FitRequestOf(const store::Campaign& campaign);

// After `job` is done: for each campaign holding it whose group of `job` has no pending or
// running job left, computes the group's fit and stores it (provisional when some of the
// group's jobs failed or were cancelled). Does nothing without a fitter.
base::Status UpdateFitsAfterJob(store::Store& store, const store::Job& job, const Fitter& fitter);

// Computes and stores the full fit of every complete group (of `campaign`, or of all) that has
// none or an older one than its newest result (store::GroupsNeedingFit): e.g. a campaign whose
// jobs were all done by earlier campaigns. Returns how many were stored.
base::Result<int> FitCompleteGroups(store::Store& store, const Fitter& fitter,
                                    std::optional<std::int64_t> campaign = {});

// Refits every stored fit whose "fit_version" is not `current_version` (fits stored by a binary
// with other fitting rules), so an upgrade never keeps serving stale exponents. Returns how many
// groups were refitted.
base::Result<int> RefitStale(store::Store& store, const std::string& current_version,
                             const Fitter& fitter);

// Provisional fits recently computed, so that many pollers of GET .../fits do not refit a
// group on every request: an entry is reused while its group's done jobs are unchanged, or for
// max_age_seconds after it was computed. Thread-safe.
class FitCache {
 public:
  explicit FitCache(double max_age_seconds = 10) : max_age_s_(max_age_seconds) {}
  // The cached fit of (campaign, group) computed from `job_ids`, or within max age; null if none.
  nlohmann::json Find(std::int64_t campaign, const std::string& group,
                      const std::vector<std::int64_t>& job_ids, double now) const;
  void Put(std::int64_t campaign, const std::string& group, std::vector<std::int64_t> job_ids,
           nlohmann::json fit, double now);

 private:
  struct Entry {
    std::vector<std::int64_t> job_ids;
    nlohmann::json fit;
    double at = 0;
  };
  double max_age_s_;
  mutable std::mutex mu_;
  std::map<std::pair<std::int64_t, std::string>, Entry> entries_;
};

// Every group of the campaign: the stored fit when it is current (same done jobs), otherwise a
// provisional fit of the done results (status "provisional" — a quick fit is never "final" —
// computed with `quick`, through `cache` when given), or a stub naming the group with "reason": "no
// results yet". Each entry has "jobs_done" and "jobs_total" of its group.
base::Result<nlohmann::json> CampaignFitsJson(store::Store& store, std::int64_t campaign_id,
                                              const Fitter& fitter, FitCache* cache = nullptr);

}  // namespace gs::pool
