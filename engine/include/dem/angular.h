// Angular distributions of contact forces, the seed's zeta_N(theta) and zeta_T(theta).
//
// zeta_N(theta) = rho(theta) F_N(theta) / <F_N>, zeta_T(theta) = rho(theta) F_T(theta) / <F_N>,
// normalised so that the integral of zeta_N over [0, 2 pi) is 1. Each contact enters twice, at
// the angle of n_ij and of n_ji = -n_ij. F_T is the seed's tangential force, clockwise positive.
// Fits: zeta_N = a0 + b sin(2 theta), zeta_T = c cos(2 theta), least squares over the bins.
//
// Histogram: `bins` equal bins of width dtheta = 2 pi / bins over [0, 2 pi);
//   zeta_N[i] = sum_{entries in bin i} F_N / (sum_{all entries} F_N * dtheta),
//   zeta_T[i] = sum_{entries in bin i} F_T / (sum_{all entries} F_N * dtheta),
// so sum_i zeta_N[i] dtheta = 1 exactly. A bin holds the integral of the density over the bin,
// so the fits use the bin-averaged basis, e.g. (1/dtheta) int_bin sin 2 theta =
// sin(2 theta_i) sin(dtheta) / dtheta: a density a0 + b sin 2 theta is then fitted without the
// O(dtheta^2) bias that centre values would leave (0.5 % of b for 36 bins).
#pragma once

#include <span>
#include <vector>

namespace dem {

// Fewer bins cannot resolve sin 2 theta (for 2 bins its bin averages vanish).
inline constexpr int kMinAngularBins = 3;

struct ContactForceSample {
  double theta;  // angle of the contact normal n_ij, any real value (taken mod 2 pi)
  double f_n;    // normal force magnitude (positive = repulsive)
  double f_t;    // tangential force, clockwise positive
};

struct AngularDistribution {
  std::vector<double> theta;  // bin centres over [0, 2 pi)
  std::vector<double> zeta_n;
  std::vector<double> zeta_t;
  double a0 = 0, b = 0, c = 0;  // fits
};

// bins < kMinAngularBins gives empty vectors and NaN fits. Contacts with a non-finite field are
// skipped. When the normal forces sum to zero (no contacts) every zeta and fit is 0.
AngularDistribution ComputeAngularDistribution(std::span<const ContactForceSample> contacts,
                                               int bins);

}  // namespace dem
