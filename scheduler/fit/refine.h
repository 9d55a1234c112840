// Where to add amplitudes, or packings, so that a group's collapse is better determined (the sweep
// spec's "refine": {"target_error", "max_jobs"}). A pure function of a group's points and its fit:
// the scheduler runs the jobs it proposes, refits, and asks again until it answers done.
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
// * Packings. A point's error is that of the fit (fit.h "Seeds"): the larger of its packings'
//   standard error and their cycles' errors over sqrt(n), at least min_relative_error. Where a
//   gap's collapse residual exceeds packing_residual (its ends disagree with the other pressures
//   by more than twice what their errors explain) the disagreement is not the cycles' but the
//   packings' (the README's study), and an amplitude more between them would inherit it: the gap
//   asks for a packing instead, one shear job with a new seed (the smallest not yet at that point)
//   at the end that disagrees most, unless that point has max_packings already; then it is split
//   as before. Its score is the gap's width, so it ranks with the amplitudes. With a second
//   packing the point's error carries their spread, and its residual falls where the spread
//   explains the disagreement. A straight line between widely spaced amplitudes is an error of its
//   own: for this decision each interpolant's variance also holds the larger difference between
//   it and the parabolas through it and either neighbour, so that a coarse grid's bends do not
//   pass for packings (on the noise-limited tables above the rule then asks for none). Measured
//   (refine_test, 6 realisations): sweeps of 5 pressures with a 3% packing term and 0.3% cycle
//   errors, 10 amplitudes and one packing a pressure, refined to twice the jobs: with packings
//   the rms deviation of beta', beta'' from the truth is 0.0095, 0.0062 (mean errors 0.010,
//   0.010, covering the truth in 7 of 12); amplitudes only 0.0101, 0.0103 (0.014, 0.014; 9 of
//   12); a uniform grid of the same cost, every point with 2 packings, 0.0124, 0.0058 (0.015,
//   0.015; 10 of 12). `budget` counts jobs: an amplitude costs jobs_per_amplitude (one
//   per seed of the spec), a packing one; a proposal that does not fit what is left is passed over
//   ("budget spent" when none fits).
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <span>
#include <string>
#include <vector>

#include "fit/fit.h"

namespace gs::fit {

struct RefineOptions {
  double target_beta_prime = 0.02;  // the errors beta' and beta'' must reach
  double target_beta_double_prime = 0.02;
  int batch = 0;                     // proposals per round; 0: the number of pressures
  double min_gap_ln = 0.1;           // narrowest gap in ln gamma0 that is split
  int jobs_per_amplitude = 1;        // the jobs an added amplitude costs: the spec's seeds
  double packing_residual = 4.0;     // a gap's residual above which it asks for a packing
  int max_packings = 8;              // packings a point may reach by refinement
  double min_relative_error = 0.01;  // the fit's floor (FitOptions::min_relative_error)
};

// An amplitude (a new gamma0_eff, one job per seed of the spec) or a packing (an existing
// gamma0_eff, one job with `seed`).
struct ProposedAmplitude {
  double pressure_hat = 0;
  double gamma0_eff = 0;
  bool packing = false;
  std::uint64_t seed = 0;  // a packing's new seed
  std::string exponent;    // "beta_prime" or "beta_double_prime"
  double score = 0;        // the gap's width in ln gamma0
  double residual = 0;     // the mean collapse residual of the gap's two ends
  std::string reason;      // one line for the job's record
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
