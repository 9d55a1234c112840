// Collapse fits of the storage and loss moduli of a campaign (seed paper Sec. III: eqs. sgs1-sgs4,
// greseq, sgl1-sgl3, gls, gll; Appendix "Angular frequency dependence").
//
// A fit group is the shear jobs with the same (mu, Omega, N). The rules, each a choice made here:
//
// * Seeds. Points with the same (P, gamma0) are averaged over seeds. The averaged point's error is
//   the standard error of the mean over seeds (the seed-to-seed spread / sqrt(n)); when the points
//   carry their own errors, the larger of that and the propagated own errors. A point with one
//   seed and no error gets default_relative_error * value; the output records that assumption.
// * Error floor. No averaged modulus has a relative error below min_relative_error (1%). A real
//   job's error is the standard error over its few averaged cycles (3 in a quick campaign) of one
//   packing: it measures the cycle-to-cycle noise only (in the plateau it comes out 1e-7..1e-4
//   relative) and not the packing-to-packing variation, which at N = 512 is of percent order (the
//   G'_res plateaus of a real N = 512 table, one packing per pressure, scatter by ~2% about
//   greseq). Without a floor a handful of such points set the collapse minimum alone. The synthetic
//   tables' 3% errors are untouched. "errors" records the floor and how many amplitudes it raised.
// * Validity. Every modulus must be finite and every P, gamma0 finite and > 0, else the group is
//   "cannot_fit" with a reason naming the point. A modulus <= 0 (deep in the plastic regime the
//   read-off sigma~ can be noise-negative) has no logarithm: the point leaves the collapse and is
//   listed under "excluded_points". Points whose mu, Omega or N are unknown (NaN, 0: a table
//   without those columns) form one group, shown with null there. Pressures with fewer than
//   min_amplitudes_per_pressure amplitudes are left out (listed under "skipped_pressures"); fewer
//   than two pressures left is "cannot_fit".
// * Plateau G'_res(P). Weighted mean of G' over the amplitudes with gamma0/P <= plateau_x_max
//   (0.1: an order of magnitude below the paper's bending point 1 < gamma0/P < 2); without such an
//   amplitude, G' at the smallest amplitude if that has gamma0/P <= 1, else the pressure is left
//   out. Its error is that of the weighted mean, widened by sqrt(chi2/dof) when the plateau points
//   scatter more than their errors.
// * G'_res/kn = G'_mu + a P^(1/2) (greseq; kn = 1): weighted least squares over the plateaus;
//   standard errors from the covariance, widened by sqrt(chi2/dof) when that exceeds 1.
// * Fitting windows. Only the pressure-scaled regimes enter a collapse; each window starts, per
//   pressure, at the first amplitude that satisfies its condition and takes every larger one.
//   beta': G'/G'_res <= storage_window_level (0.9): the bending region and the x^-1 tail. The
//   plateau is flat (= 1) by construction after normalising by G'_res, so it carries no
//   information on beta; its points only add terms whose residuals measure how flat each plateau
//   is, not the collapse. beta'': G'' >= loss_window_factor (3) times that pressure's G''
//   plateau level (the median G'' over gamma0/P <= plateau_x_max, else G'' at the smallest
//   amplitude). The plateau of regime (i), G''/kn ~ Omega_hat xi_n, is set by the frequency and
//   the dashpots, not by P^beta, and does not collapse; at 3x it contributes at most a third of
//   G'', so the window holds the upper part of regime (ii) (G'' ~ gamma0/P), the peak near
//   gamma0/P ~ 4 and the plastic tail G'' ~ P/gamma0 (which is kept even where it falls below the
//   plateau level again). Pressures with fewer than two amplitudes in a window leave that
//   collapse; fewer than two such pressures is "cannot_fit" (the data do not determine it).
// * Collapse. Each pressure's curve is normalised by its own plateau: y = G'/G'_res(P) (and
//   G''/G'_res(P) for beta''), plotted as ln y against ln x, x = gamma0 / P^beta. Quality
//   (Houdayer-Hartmann): for each point j of curve p, every other curve q whose x-range covers
//   x_pj is interpolated there (linear in ln x of ln y, and of the variance with the same
//   weights); Y_pj is the inverse-variance mean of those interpolants, dY_pj^2 its variance, and
//   S = (1/N_terms) sum (ln y_pj - Y_pj)^2 / (d ln y_pj^2 + dY_pj^2) over the points that have at
//   least one interpolant. S = 1 is ideal; beta values where fewer than half of the best overlap's
//   terms exist are not considered.
// * Minimum. A dense scan of S over [beta_min, beta_max] (beta_scan_steps steps), then a finer
//   scan around the best grid point and a least-squares parabola through the fine points within
//   ~3 sigma of the minimum: its vertex is beta, S there is "quality", and its curvature gives
//   curvature_error = 1/sqrt(N_terms c2) (S ~ S_min + c2 (beta - beta*)^2, i.e. delta chi2 = 1).
//   A minimum on the edge of the range, or an S that never reaches twice max(1, S_min) over
//   the range (the data carry no information on beta, e.g. all amplitudes on the plateau), is
//   "cannot_fit".
// * Errors. bootstrap_error: the spread of beta over replicas with every point redrawn within its
//   error and the plateaus re-estimated (this carries the normalisation's uncertainty, which the
//   curvature does not). jackknife_error: leave one pressure out (>= 3 pressures). The reported
//   "error" is sqrt(max(1, S_min)) * max(curvature_error, bootstrap_error): when the curves do
//   not collapse within their error bars (S_min > 1) the stated errors are too small by about
//   sqrt(S_min). The jackknife replaces it when it is larger beyond its own uncertainty (by a
//   factor above 1 + 2/sqrt(2(n-1)) for n pressures): then the pressures disagree with each
//   other more than the point errors allow. Calibration (fit_calibration_test): with a packing
//   term of 3% (each packing's moduli, bending point and G'' peak moved at random) under cycle
//   errors of 0.3%, 20 realisations of 6 pressures x 20 amplitudes, the reported errors of beta'
//   and beta'' together held the true beta in 65% (1 packing a point), 80% (2), 65% (4) and 75%
//   (8) of 40 cases, rms(deviation / error) 1.28, 0.87, 0.96, 1.01: about the 68% of a one-sigma
//   error; one packing's errors run some 30% small. systematic_error: the largest change of beta
//   when the fitting window is changed (the lowest or the highest quarter of the ln(gamma0/P) range
//   dropped, plateau_x_max divided or multiplied by 3, storage_window_level 0.8 or 0.95,
//   loss_window_factor 2 or 5); each variant is listed (a variant of one exponent's window leaves
//   the other's unchanged).
// * Derived, per pressure and in units of gamma0/P (so they can be set beside the paper's
//   values): the bending point of G' = where the plateau meets the x^-1 tail (G' = C P/gamma0,
//   fitted with slope fixed to -1 on the points with G'/G'_res <= tail_level); the peak of G''
//   (parabola in ln-ln through the largest interior point and its neighbours) and its height;
//   the large-amplitude slopes of ln G', ln G'' against ln gamma0 (free slope on the tail points:
//   G'/G'_res <= tail_level, and beyond the G'' peak G'' <= tail_level * peak); the crossover
//   x_c (the geometric middle of the gamma0/P range where d ln G''/d ln gamma0 rises from 0.4 to
//   0.8, the paper's definition, from slopes between neighbouring amplitudes below the peak); the
//   G'' plateau G''_0 = the intercept of G'' = G''_0 + b gamma0 fitted on gamma0/P <= 2 x_c
//   (regimes (i) + (ii)). Group values are inverse-variance means over pressures (of ln for
//   positive quantities), or geometric means with the spread's standard error where a pressure
//   has no error of its own (peak, x_c). The bending point and the peak position are also moved
//   onto the collapse variable gamma0/P^beta ("collapsed", "collapsed_x"), where they describe
//   the master curve; in gamma0/P they drift with P unless beta = 1.
// * Across Omega (groups of one (mu, N) with >= 2 Omegas): ln G''_0 and ln x_c against ln Omega
//   with one intercept per pressure and a common slope (the paper: both proportional to Omega),
//   and x_c / Omega_hat, G''_0 / Omega_hat (paper: x_c ~ Omega_hat xi_n with xi_n = 1).
#pragma once

#include <cstdint>
#include <limits>
#include <nlohmann/json.hpp>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "base/status.h"

namespace gs::fit {

inline constexpr double NaN = std::numeric_limits<double>::quiet_NaN();

// Changes whenever a fitting rule or what a fit records changes; stored fits of another version
// are refitted (fit-4: the exponents' "window"; fit-5: their "quality_curve" and g_res's
// "plateau_x_max").
inline constexpr const char* kFitVersion = "fit-5";

struct ModulusPoint {
  double mu = 1, omega_hat_over_2pi = 1e-4;  // NaN: unknown (a table without the column)
  int N = 0;                                 // 0: unknown
  std::uint64_t seed = 0;
  double pressure_hat = NaN, gamma0_eff = NaN, storage_modulus = NaN, loss_modulus = NaN;
  double storage_modulus_err = NaN, loss_modulus_err = NaN;  // NaN: unknown
  std::string job_id;
  // Set (finite) when the errors above were not measured but assumed at this relative level,
  // e.g. by ReadModuliCsv for a table without error columns; recorded in the fit output.
  double assumed_relative_error = NaN;
};

struct FitOptions {
  double beta_min = 0.5, beta_max = 2.0;
  double default_relative_error = 0.05;
  double min_relative_error = 0.01;  // error floor of every seed-averaged modulus (0: none)
  bool provisional = false;
  double plateau_x_max = 0.1;  // gamma0/P below which G' counts as the plateau
  double tail_level = 0.25;    // G'/G'_res (or G''/peak) below which a point is in the x^-1 tail
  double storage_window_level = 0.9;  // beta' window: from the first G'/G'_res <= this
  double loss_window_factor = 3.0;    // beta'' window: from the first G'' >= this * G''-plateau
  int min_amplitudes_per_pressure = 3;
  int beta_scan_steps = 600;
  int bootstrap_replicas = 64;  // 0: no bootstrap
  std::uint64_t bootstrap_seed = 20240611;
};

// One JSON object per (mu, omega_hat_over_2pi, N) group, sorted; shape of DESIGN.md §2:
// {"mu","omega_hat_over_2pi","N","status":"final"|"provisional"|"cannot_fit","reason",
//  "beta_prime":{"value","error","quality","jackknife_error","systematic_error"},"beta_double_prime":{...},
//  "g_res":{"offset":{"value","error"},"sqrt_coeff":{"value","error"},
//  "plateaus":[{"pressure_hat","value","error"}]}, "bending_point", "loss_peak":{"x","height"},
//  "large_amplitude_slopes":{...}, "g_loss_plateau", "x_c", "across_omega": {...}  (G''_0 and x_c
//  against Omega across the groups of the same (mu, N), when >= 2 Omegas), "job_ids":[...],
//  "points": n}
// Each of beta_prime, beta_double_prime and g_res is fitted on its own and carries its own
// "status" (final, provisional, cannot_fit) and "reason"; the group's status is cannot_fit when
// either exponent cannot be fitted (its reason lists which and why), and what could be fitted
// is still given. Exponent objects also hold "curvature_error", "bootstrap_error", "terms",
// "variants" (the systematic windows) and "window" (what the collapse was fitted on: per pressure
// that entered it, [{"pressure_hat","gamma0_from","gamma0_to","points"}], for the figures' shaded
// window); a value that cannot be determined is null. Also: "errors"
// (how point errors were obtained: assumed_relative_error, amplitudes_with_assumed_error,
// seed_averaged_amplitudes, max_seeds, min_relative_error, amplitudes_at_floor),
// "skipped_pressures" [{"pressure_hat","reason"}], "pressures" (used), per-pressure lists under
// each derived quantity. Each exponent object of a group with two usable pressures also holds
// "quality_curve" ({"range", "beta": [...], "s": [...], "terms": [...]}: S at 61 betas around the
// fitted one, six errors either side (at least 0.05, at most a quarter of beta_range), or over all
// of beta_range when the exponent is not fitted; s null where too few terms overlap; null with
// fewer than two curves); "g_res" holds "plateau_x_max". A group with status "cannot_fit" may still
// carry its plateaus and G'_res fit when only the exponents failed.
nlohmann::json FitGroups(std::span<const ModulusPoint> points, const FitOptions& options);

// CSV with a header line naming the columns (any order): pressure_hat, gamma0_eff,
// storage_modulus, loss_modulus; optionally mu, omega_hat_over_2pi, N, storage_modulus_err,
// loss_modulus_err, seed, job_id. Without an error column (or with an empty cell) the error is
// default_relative_error * value and the point records that. Blank lines and lines starting with
// '#' are skipped. Errors name the line and column; cells and names quoted in them are cut to
// 40 characters and escaped (any bytes give a printable, valid UTF-8 message). Numbers beyond a
// double (1e999) are errors; nan and inf are read and left for the fit to exclude. A job_id must
// be UTF-8 without control characters, at most 200 bytes. Files above 256 MiB are refused.
// A table with a `state` column is a campaign export (`grainsweep export`): columns the fit
// does not read are ignored there, and rows whose state is not "done" or whose moduli are empty
// are skipped.
base::Result<std::vector<ModulusPoint>> ReadModuliCsv(const std::string& path,
                                                      double default_relative_error = 0.05);
// The same for the table's text; `name` stands for the path in messages.
base::Result<std::vector<ModulusPoint>> ReadModuliCsvText(std::string_view text,
                                                          const std::string& name,
                                                          double default_relative_error = 0.05);

// Human-readable, with the paper's values beside: beta' = 1.00 ± 0.03, beta'' = 1.05 ± 0.01,
// G'_mu = 0.26 ± 0.01, a = 1.49 ± 0.12.
std::string FormatFitTable(const nlohmann::json& groups);
// A refine summary's "target_error" ({"beta_prime", "beta_double_prime"}) as one line:
// "beta' 0.015, beta'' 0.27".
std::string FormatRefineTarget(const nlohmann::json& target);
// What each quantity of that table means and how it is obtained (`fits --explain`).
std::string ExplainFitTable();

}  // namespace gs::fit
