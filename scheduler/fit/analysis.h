// Pieces of a group's fit: per-pressure curves, plateaus, G'_res(P), the derived quantities
// (bending point, G'' peak, tails, x_c, G''_0) and the exponent analysis with its errors.
// Internal to the fit module (and its tests); the rules are documented in fit.h.
#pragma once

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "base/numbers.h"
#include "fit/collapse.h"
#include "fit/least_squares.h"

namespace gs::fit::detail {

using base::kNaN;

// One seed-averaged amplitude of one pressure.
struct Amplitude {
  double gamma0 = 0;
  double storage = 0, storage_err = 0;
  double loss = 0, loss_err = 0;
  int seeds = 1;
};

struct PressureCurve {
  double pressure_hat = 0;
  std::vector<Amplitude> amps;  // ascending gamma0
};

struct Estimate {
  double value = kNaN, error = kNaN;
  bool ok() const;
};

struct Plateau {
  Estimate estimate;
  std::string rule;  // "mean_below_x_max" | "smallest_amplitude"; "" if none
  int points = 0;
};

// G'_res of one pressure (fit.h, "Plateau").
Plateau StoragePlateau(const PressureCurve& curve, double x_max);

// Inverse-variance mean, its error widened by sqrt(chi2/dof) when > 1.
Estimate WeightedMean(const std::vector<double>& values, const std::vector<double>& errors);

// G'_res/kn = G'_mu + a sqrt(P): coeffs {offset, sqrt_coeff}.
LinearFit FitResidualModulus(const std::vector<double>& pressure_hat,
                             const std::vector<Estimate>& plateaus);

// Per-pressure derived quantities, in units of gamma0/P; NaN when not determinable.
struct CurveFeatures {
  Estimate bending_point;
  double peak_x = kNaN, peak_height = kNaN;
  Estimate storage_tail_slope, loss_tail_slope;
  double x_c = kNaN;
  Estimate loss_plateau;
};
CurveFeatures AnalyseCurve(const PressureCurve& curve, const Estimate& g_res, double tail_level);

// The paper's crossover (0.4 <= d ln G''/d ln gamma0 <= 0.8) from neighbouring amplitudes
// below the G'' peak; NaN if either crossing is outside the data.
double LossCrossover(const PressureCurve& curve);

// Which points of each pressure enter the collapse of G' and of G'' (fit.h, "Fitting windows").
struct CollapseWindow {
  double plateau_x_max = 0.1;  // G'_res and the G'' plateau level from gamma0/P <= this
  double storage_level = 0.9;  // beta': from the first amplitude with G'/G'_res <= this
  double loss_factor = 3.0;    // beta'': from the first with G'' >= this * G''-plateau level
  double log_x_lo = -1e300, log_x_hi = 1e300;  // ln(gamma0/P) kept (the systematic variants)
};

struct ExponentOptions {
  double beta_min = 0.5, beta_max = 2.0;
  CollapseWindow window;
  int steps = 600;
  int bootstrap_replicas = 64;
  std::uint64_t seed = 1;
};

struct Variant {
  std::string window;
  double beta = kNaN;
};

// One pressure's part of a collapse: the amplitudes that entered it (gamma0 from..to, inclusive).
struct WindowSpan {
  double pressure_hat = kNaN, gamma0_from = kNaN, gamma0_to = kNaN;
  int points = 0;
};

struct Exponent {
  CollapseMinimum minimum;
  std::vector<WindowSpan> window;  // per pressure that entered the collapse
  double bootstrap_error = kNaN, jackknife_error = kNaN, systematic_error = kNaN;
  double error = kNaN;  // the reported statistical error (fit.h, "Errors")
  std::vector<Variant> variants;
};

struct Exponents {
  Exponent storage, loss;  // beta', beta''
};

// Both exponents of a group whose every curve has a plateau.
Exponents FitExponents(const std::vector<PressureCurve>& curves, const ExponentOptions& options);

// The G'' plateau level of one pressure: the median G'' over gamma0/P <= x_max, else G'' at the
// smallest amplitude; NaN without amplitudes.
double LossPlateauLevel(const PressureCurve& curve, double x_max);

// The collapse data for G'/G'_res (loss = false) or G''/G'_res (loss = true), each curve cut to
// its fitting window (fit.h, "Fitting windows"); curves left with fewer than two points dropped.
std::vector<CollapseCurve> CollapseData(const std::vector<PressureCurve>& curves,
                                        const std::vector<double>& g_res, bool loss,
                                        const CollapseWindow& window);

}  // namespace gs::fit::detail
