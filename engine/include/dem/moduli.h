// Moduli of an oscillatory-shear stress signal.
//
// Input: one cycle of sigma_xy sampled at S equally spaced phases Omega t_k = 2 pi k / S,
// k = 0..S-1 (S a multiple of 4, so the phases 0, pi/2, pi, 3pi/2 are samples), for the strain
// gamma(t) = gamma0 sin(Omega t). Pure functions, no state.
//
// Three families of moduli come out of one cycle:
//  * the seed's G' and G'' (its eqs. G' and G''), read off the waveform sigma~ = sigma - mean:
//    G' = sigma~(k = S/4) / gamma0, and G'' = sigma~ at gamma = 0 on the branch sigma~ >= 0.
//    gamma = 0 at k = 0 (Omega t = 0) and k = S/2 (Omega t = pi); we take the larger of
//    sigma~(0) and sigma~(S/2), which is the one with sigma~ >= 0 whenever either is (for a
//    signal with odd harmonics only they are opposite). If both are negative (even harmonics
//    or noise), the larger (less negative) one is still reported, so G'' is never undefined.
//  * Fourier moduli, sigma(t) = mean + gamma0 sum_n (G'_n sin n Omega t + G''_n cos n Omega t),
//    odd n = 1, 3, ..., up to min(S/2 - 1, max_harmonic), by a DFT of the samples.
//  * Ewoldt, McKinley & Hyun (J. Rheol. 52, 1427 (2008)): G'_M = sum n G'_n and
//    eta'_M = (1/Omega) sum n G''_n (-1)^((n-1)/2) from the harmonics; G'_L = sigma~(S/4)/gamma0
//    and eta'_L = sigma~(0)/(gamma0 Omega) from the waveform, because a truncated Fourier sum
//    underestimates them deep in the plastic regime.
#pragma once

#include <cstddef>
#include <span>
#include <vector>

#include "base/status.h"

namespace dem {

// Harmonics above this carry mostly noise in a DEM signal, and n G'_n in G'_M amplifies it.
inline constexpr int kDefaultMaxHarmonic = 15;

struct CycleModuli {
  double mean_stress = 0;         // sigma-bar: mean of sigma_xy over the period
  double storage_modulus = 0;     // the seed's G': sigma~(Omega t = pi/2) / gamma0 (Ewoldt G'_L)
  double loss_modulus = 0;        // the seed's G'': sigma~ at gamma = 0 on the branch sigma~ >= 0
  double storage_modulus_h1 = 0;  // first-harmonic G'_1
  double loss_modulus_h1 = 0;     // first-harmonic G''_1
  double storage_modulus_m = 0;   // Ewoldt G'_M = d sigma / d gamma at gamma = 0
  double storage_modulus_l = 0;   // Ewoldt G'_L = sigma / gamma at gamma = gamma0 (waveform)
  double viscosity_m = 0;         // Ewoldt eta'_M = d sigma / d gammadot at gammadot = 0
  double viscosity_l = 0;         // Ewoldt eta'_L = sigma / gammadot at gammadot max (waveform)
  double stiffening_ratio = 0;    // S = (G'_L - G'_M) / G'_L (0 when G'_L = 0)
  double thickening_ratio = 0;    // T = (eta'_L - eta'_M) / eta'_L (0 when eta'_L = 0)
  std::vector<double> storage_harmonics;  // G'_n for n = 1, 3, 5, ...
  std::vector<double> loss_harmonics;     // G''_n for n = 1, 3, 5, ...
};

// Ok when AnalyzeCycle accepts the input: samples % 4 == 0, samples >= 8, gamma0 and omega
// finite and > 0. Otherwise InvalidArgument naming the offending value.
base::Status ValidateCycle(std::size_t samples, double gamma0, double omega);

// omega: angular frequency (for the viscosities). Requires sigma.size() % 4 == 0, >= 8.
// Input rejected by ValidateCycle gives every scalar NaN and no harmonics.
CycleModuli AnalyzeCycle(std::span<const double> sigma, double gamma0, double omega,
                         int max_harmonic = kDefaultMaxHarmonic);

struct MeanError {
  double mean = 0;
  double error = 0;  // standard error of the mean over cycles (0 for a single cycle)
};
// Mean and sample standard deviation / sqrt(n). An empty span gives NaN for both.
MeanError MeanAndStandardError(std::span<const double> values);

}  // namespace dem
