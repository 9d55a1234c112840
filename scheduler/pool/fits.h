// The fit stored when a group's last shear job finishes, with the ids of the jobs it used: part
// of recording a job's outcome, so the worker threads (pool.h) and remote workers (remote.h)
// do it. Views of the fits, refits and the provisional-fit cache are service/fits.h.
//
// The fit itself is a Fitter (production: gs::fit::FitGroups over the points, wired by the
// CLI), so the pool and its tests do not depend on the fitting code.
#pragma once

#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "base/status.h"
#include "store/store.h"

namespace gs::pool {

// What a refine round asks of the fitter besides the fit (pool/refine.h).
struct RefineAsk {
  double target_beta_prime = 0, target_beta_double_prime = 0;
  int batch = 0;               // proposals a round; 0: one per pressure
  int budget = 0;              // shear jobs that may still be added
  int jobs_per_amplitude = 1;  // an added amplitude's jobs: one per seed of the spec
};

struct FitRequest {
  double beta_min = 0.5, beta_max = 2.0;  // the spec's fit.beta_range
  bool provisional = false;               // the group is not complete
  bool quick = false;                     // a provisional view: cheaper error estimates
  // Set for a complete group of a campaign with "refine": the fitter adds to the group's entry
  // "refine_plan": {"done", "why_done", "add": [{"pressure_hat", "gamma0_eff", "reason"} and,
  // for a packing at an existing amplitude, "seed"]} (gs::fit::ProposeAmplitudes).
  std::optional<RefineAsk> refine;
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

// The fit entry of group `g` from `rows` (its done results): rows that fail ResultIsConsistent
// are left out and named in "withheld_job_ids"; a fitter that throws or returns no group gives
// a "cannot_fit" stub; a provisional request never yields "final".
nlohmann::json FitGroupEntry(const Fitter& fitter, const std::vector<store::ResultRow>& rows,
                             const store::FitGroup& g, const FitRequest& request);
// {"mu", "omega_hat_over_2pi", "N", "status", "reason"}: a group without a fit.
nlohmann::json GroupStub(const store::FitGroup& g, const char* status, const std::string& reason);
// The job ids of `rows`, in order: what a stored fit was computed from.
std::vector<std::int64_t> JobIdsOf(const std::vector<store::ResultRow>& rows);

}  // namespace gs::pool
