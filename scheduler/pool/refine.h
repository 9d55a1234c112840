// Adaptive amplitudes (the sweep spec's "refine"): the round that follows the fit of a complete
// group, part of storing that fit (pool/fits.h), so the worker thread or remote worker that
// completes a group runs it.
//
// A round reads the group's fit (with RefineAsk the fitter also proposes amplitudes and packings,
// gs::fit::ProposeAmplitudes) and either adds the proposed (pressure_hat, gamma0_eff) points,
// one shear job per seed of the spec with the spec's protocol and the pressure's preparation,
// and the proposed packings, one shear job with the proposal's new seed at an existing amplitude
// (and its preparation, unless that seed is prepared at that pressure already), or ends
// refinement: "target reached", "budget spent", "no gap left to split". The fit, the
// round and its jobs are one store transaction (Store::StoreFitAndRound), numbered per group and
// written only once per fit, so that a kill -9 anywhere neither loses nor repeats a round: a group
// killed before it has no current fit, and is fitted again (FitCompleteGroups) on restart.
//
// Determinism: a round depends only on its group's finished results, so the same spec adds the
// same jobs whatever the number of workers. For that, max_jobs is shared out among the
// campaign's fit groups (N x mu x omega of the spec) in equal parts, the first groups in the
// spec's order one more when it does not divide: what a group adds never depends on when the
// others finish. Only complete groups without failed or cancelled jobs are refined.
//
// The stored fit says where refinement stands, "refine": {"target_error", "max_jobs" (the
// group's share), "round", "rounds" (rounds that added jobs), "jobs" (shear jobs of this fit),
// "jobs_added" (by refinement so far), "done", "why_done", "adding" (this round's points and
// reasons, a packing's with its "seed")}; max_jobs counts shear jobs of either kind; each job a
// round added records "refine round R: <reason>" in its link to the campaign
// (Store::CampaignRefineLinks).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "base/status.h"
#include "pool/fits.h"
#include "spec/spec.h"
#include "store/store.h"

namespace gs::pool {

// The round a fit of a complete group of a refine campaign leads to.
struct RefineStep {
  SweepSpec spec;
  store::RefineRound round;  // campaign, group, number and fit_jobs set
  int share = 0;             // of max_jobs, this group's
  std::int64_t added_before = 0;
  int rounds_before = 0;  // rounds that added jobs
  // The last round when it read a fit of these jobs already (a refit): nothing more to decide.
  std::optional<store::RefineRound> decided;
  std::optional<RefineAsk> ask;  // what to ask the fitter, unless decided
};

// nullopt unless the campaign's spec has "refine"; `fit_jobs`: the shear jobs of the fit.
base::Result<std::optional<RefineStep>> PlanRefineStep(store::Store& store,
                                                       const store::Campaign& campaign,
                                                       const store::FitGroup& group,
                                                       std::int64_t fit_jobs);

// Stores `row` (its fit_json from `entry`, with entry's "refine_plan" replaced by the "refine"
// summary) and the round of `step` with its jobs.
base::Status StoreFitWithRound(store::Store& store, const RefineStep& step, nlohmann::json entry,
                               store::FitRow row);

}  // namespace gs::pool
