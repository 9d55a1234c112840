// Where to add amplitudes so that a group's collapse is better determined (the sweep spec's
// "refine": {"target_error", "max_jobs"}). A pure function of a group's points and its fit: the
// scheduler runs the jobs it proposes, refits, and asks again until it answers done.
//
// The rule, each part a choice made here:
// * An exponent needs more points while it cannot be fitted or its error exceeds its target.
//   Both at or below the target: done ("target reached").
// * Candidates are the gaps between neighbouring amplitudes of one pressure, inside the exponent's
//   window: for beta' the gaps whose larger amplitude has G'/G'_res <= 0.95 (the bending region
//   and the tail), for beta'' those with G'' >= 3 times the pressure's G'' at its smallest
//   amplitude at either end (regime (ii), the peak, the tail); see fit.h "Fitting windows".
// * The widest gap in ln gamma0 is split first; among equally wide gaps, the one whose two ends
//   disagree most with the other pressures: a point's residual is (ln y - Y)^2 / (2 (d ln y)^2)
//   against the other pressures' curves interpolated at its x = gamma0 / P^beta (Y their mean),
//   y = modulus / G'_res(P). Measured on the synthetic master curves of the fit tests (3% noise,
//   5 pressures; the dense 80-point grid gives errors 0.008 and 0.006): refining a 25-point grid
//   to 48 points, 5 a round, gives 0.017 and 0.015 by this rule, 0.029 and 0.064 ranking by
//   width x (1 + residual), 0.033 and 0.022 by width x slope^2 (3 a round); a uniform 50-point
//   grid gives 0.018 and 0.014. With noise-limited points, where the pressures disagree is mostly
//   where the noise is, and every point of a slope carries the same information on beta.
// * The new amplitude is the gap's geometric middle. Gaps narrower than min_gap_ln are never
//   split (the noise of a job exceeds what such a point can resolve): none left is done ("no
//   gap left to split"). At most `batch` proposals a round (0: one per pressure), at most one per
//   gap, highest score first, ties broken by (pressure, gamma0) so the answer is deterministic.
#pragma once

#include <nlohmann/json.hpp>
#include <span>
#include <string>
#include <vector>

#include "fit/fit.h"

namespace gs::fit {

struct RefineOptions {
  double target_beta_prime = 0.02;  // the errors beta' and beta'' must reach
  double target_beta_double_prime = 0.02;
  int batch = 0;            // proposals per round; 0: the number of pressures
  double min_gap_ln = 0.1;  // narrowest gap in ln gamma0 that is split
};

struct ProposedAmplitude {
  double pressure_hat = 0;
  double gamma0_eff = 0;
  std::string exponent;  // "beta_prime" or "beta_double_prime"
  double score = 0;      // the gap's width in ln gamma0
  double residual = 0;   // the mean collapse residual of the gap's two ends
  std::string reason;    // one line for the job's record
};

struct RefinePlan {
  bool done = false;
  std::string why_done;  // "target reached", "budget spent", "no gap left to split"
  std::vector<ProposedAmplitude> add;
};

// `group`: the group's object from FitGroups (beta values and errors, g_res plateaus), `points`:
// the group's points (any seeds), `budget`: jobs that may still be added.
RefinePlan ProposeAmplitudes(std::span<const ModulusPoint> points, const nlohmann::json& group,
                             const RefineOptions& options, int budget);

}  // namespace gs::fit
