// The collapse quality (Houdayer-Hartmann) and its minimisation over the exponent beta.
// Rules are documented in fit.h; this header is internal to the fit module (and its tests).
#pragma once

#include <span>
#include <string>
#include <vector>

namespace gs::fit::detail {

// One pressure's curve in ln-ln form; x = gamma0 / P^beta, so ln x = log_gamma0 - beta * log_p.
struct CollapseCurve {
  double log_p = 0;
  double pressure_hat = 0;         // exp(log_p) as given, for the record of the window
  std::vector<double> log_gamma0;  // strictly ascending
  std::vector<double> log_y;
  std::vector<double> var_log_y;  // (relative error)^2
};

struct Quality {
  double s = 0;   // NaN when no point has an interpolant
  int terms = 0;  // points that entered S
};

Quality CollapseQuality(std::span<const CollapseCurve> curves, double beta);

struct CollapseMinimum {
  bool ok = false;
  std::string problem;  // why not ok
  double beta = 0;
  double quality = 0;          // S at beta
  double curvature_error = 0;  // 1/sqrt(N_terms c2); NaN if the parabola is not convex
  int terms = 0;
  bool at_edge = false;  // the best grid point is an end of [lo, hi]
  bool flat = false;     // S never doubles over the range: the data carry no information on beta
  double scan_min = 0, scan_max = 0;  // S's smallest and largest over the admissible scan
};

// S at `samples` evenly spaced beta from lo to hi (both included): the quality curve shown beside
// a fit. A sample with fewer than half the terms of the best-overlapping one is NaN, as the
// minimisation does not consider it either.
struct QualitySample {
  double beta = 0, s = 0;
  int terms = 0;
};
std::vector<QualitySample> QualityCurve(std::span<const CollapseCurve> curves, double lo, double hi,
                                        int samples);

// Dense scan of [lo, hi] in `steps` steps, finer scan around the best point, parabola through
// the fine points within ~3 sigma of the minimum. An edge minimum is returned with at_edge set
// (ok stays true, so local scans of bootstrap replicas can use it).
CollapseMinimum MinimiseQuality(std::span<const CollapseCurve> curves, double lo, double hi,
                                int steps);

}  // namespace gs::fit::detail
