// Fits of a campaign's groups: computed when a group's last shear job finishes, stored with
// the ids of the jobs they used, and shown as provisional while a group is incomplete.
//
// The fit itself is a Fitter (production: gs::fit::FitGroups over the points, wired by the
// CLI), so the pool and its tests do not depend on the fitting code.
#pragma once

#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <vector>

#include "dem/status.h"
#include "store/store.h"

namespace gs::pool {

struct FitRequest {
  double beta_min = 0.5, beta_max = 2.0;  // the spec's fit.beta_range
  bool provisional = false;               // the group is not complete
};

// Returns the JSON list of fit groups (DESIGN.md §2) for `points`, all of one group.
using Fitter =
    std::function<nlohmann::json(const std::vector<store::ResultRow>& points, const FitRequest&)>;

// fit.beta_range of the campaign's spec (defaults 0.5, 2.0).
FitRequest FitRequestOf(const store::Campaign& campaign);

// After `job` is done: for each campaign holding it whose group of `job` has no pending or
// running job left, computes the group's fit and stores it (provisional when some of the
// group's jobs failed or were cancelled). Does nothing without a fitter.
dem::Status UpdateFitsAfterJob(store::Store& store, const store::Job& job, const Fitter& fitter);

// Every group of the campaign: the stored fit when it is current (same done jobs), otherwise a
// provisional fit of the done results (status "provisional"), or a stub naming the group with
// "reason": "no results yet". Each entry has "jobs_done" and "jobs_total" of its group.
dem::Result<nlohmann::json> CampaignFitsJson(store::Store& store, std::int64_t campaign_id,
                                             const Fitter& fitter);

}  // namespace gs::pool
