// Moduli of an oscillatory-shear stress signal.
//
// Input: one cycle of sigma_xy sampled at S equally spaced phases Omega t_k = 2 pi k / S,
// k = 0..S-1 (S a multiple of 4, so the phases 0, pi/2, pi, 3pi/2 are samples), for the strain
// gamma(t) = gamma0 sin(Omega t). Pure functions, no state.
#pragma once

#include <span>
#include <vector>

namespace dem {

struct CycleModuli {
  double mean_stress = 0;          // sigma-bar: mean of sigma_xy over the period
  double storage_modulus = 0;      // the seed's G': sigma~(Omega t = pi/2) / gamma0 (Ewoldt G'_L)
  double loss_modulus = 0;         // the seed's G'': sigma~ at gamma = 0 on the branch sigma~ >= 0
  double storage_modulus_h1 = 0;   // first-harmonic G'_1
  double loss_modulus_h1 = 0;      // first-harmonic G''_1
  double storage_modulus_m = 0;    // Ewoldt G'_M = d sigma / d gamma at gamma = 0
  double storage_modulus_l = 0;    // Ewoldt G'_L = sigma / gamma at gamma = gamma0 (waveform)
  double viscosity_m = 0;          // Ewoldt eta'_M = d sigma / d gammadot at gammadot = 0
  double viscosity_l = 0;          // Ewoldt eta'_L = sigma / gammadot at gammadot max (waveform)
  double stiffening_ratio = 0;     // S = (G'_L - G'_M) / G'_L
  double thickening_ratio = 0;     // T = (eta'_L - eta'_M) / eta'_L
  std::vector<double> storage_harmonics;  // G'_n for n = 1, 3, 5, ...
  std::vector<double> loss_harmonics;     // G''_n for n = 1, 3, 5, ...
};

// omega: angular frequency (for the viscosities). Requires sigma.size() % 4 == 0, >= 8.
CycleModuli AnalyzeCycle(std::span<const double> sigma, double gamma0, double omega);

struct MeanError {
  double mean = 0;
  double error = 0;  // standard error of the mean over cycles (0 for a single cycle)
};
MeanError MeanAndStandardError(std::span<const double> values);

}  // namespace dem
