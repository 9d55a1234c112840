// When to stop discarding cycles: a trend test on the per-cycle G' and G''.
//
// With ShearParams::steady.on, the shear runs at least steady.min cycles and at most
// steady.max before it averages cycles_average; after each completed cycle n >= steady.min it
// fits a least-squares line to the last kSteadyWindow cycles' G' and G'' (the seed's moduli,
// read off the waveform as AnalyzeCycle does) against the cycle index and computes
//   t = slope / sqrt(SE(slope)^2 + (kSteadyRelativeTolerance * |mean|)^2)
// for each. Both |t| < kSteadyTCritical: steady, the n cycles are discarded. Under white noise
// the floor term only shrinks |t|, so t is at most Student-t with kSteadyWindow - 2 degrees of
// freedom and each modulus raises a false alarm (one more cycle discarded) with probability
// <= kSteadyAlpha. The floor keeps a noiseless elastic cycle, whose residuals are rounding,
// from chasing a drift of less than 0.1% per cycle, below the fit's 1% error floor.
//
// Pure functions of the samples in a fixed order, basic IEEE operations and sqrt only (no
// libm), so the decision is the same bits on every machine and after a checkpoint restore.
#pragma once

#include <span>

namespace dem {

inline constexpr int kSteadyWindow = 4;
// Two-sided 10% quantile of Student's t with kSteadyWindow - 2 = 2 degrees of freedom:
// (1 - a) sqrt(2 / (1 - (1 - a)^2)) with a = kSteadyAlpha (closed-form for 2 degrees).
inline constexpr double kSteadyAlpha = 0.10;
inline constexpr double kSteadyTCritical = 2.9199855803537265;
inline constexpr double kSteadyRelativeTolerance = 1e-3;
// Names the test and its constants in a job's key: a change to any of them is a new name.
inline constexpr const char* kSteadyTestName = "slope-t/4/0.10/1e-3";
// The smallest steady.min: the window must be full before the first test.
inline constexpr int kSteadyMinCycles = kSteadyWindow;

struct Trend {
  double slope = 0;           // per cycle
  double standard_error = 0;  // of the slope, from the residuals
  double t = 0;               // slope over the floored error (see above); 0 for a flat series
};
// The trend of values against their index 0..n-1 (n >= 3).
Trend TrendOf(std::span<const double> values, double relative_tolerance = kSteadyRelativeTolerance);

struct SteadyVerdict {
  bool steady = false;
  double t_storage = 0, t_loss = 0;  // TrendOf over the last kSteadyWindow values
};
// storage and loss hold one value per completed cycle (>= kSteadyWindow of each).
SteadyVerdict TestSteady(std::span<const double> storage, std::span<const double> loss);

// The seed's G' and G'' of one cycle of sigma_xy samples (size a multiple of 4, >= 8), the
// same values as AnalyzeCycle's storage_modulus and loss_modulus.
struct WaveformModuli {
  double storage = 0, loss = 0;
};
WaveformModuli WaveformModuliOf(std::span<const double> sigma, double gamma0);

}  // namespace dem
