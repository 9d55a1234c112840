// Angular distributions of contact forces, the seed's zeta_N(theta) and zeta_T(theta).
//
// zeta_N(theta) = rho(theta) F_N(theta) / <F_N>, zeta_T(theta) = rho(theta) F_T(theta) / <F_N>,
// normalised so that the integral of zeta_N over [0, 2 pi) is 1. Each contact enters twice, at
// the angle of n_ij and of n_ji = -n_ij. F_T is the seed's tangential force, clockwise positive.
// Fits: zeta_N = a0 + b sin(2 theta), zeta_T = c cos(2 theta), least squares over the bins.
#pragma once

#include <span>
#include <vector>

namespace dem {

struct ContactForceSample {
  double theta;  // angle of the contact normal n_ij, any real value (taken mod 2 pi)
  double f_n;    // normal force magnitude (positive = repulsive)
  double f_t;    // tangential force, clockwise positive
};

struct AngularDistribution {
  std::vector<double> theta;   // bin centres over [0, 2 pi)
  std::vector<double> zeta_n;
  std::vector<double> zeta_t;
  double a0 = 0, b = 0, c = 0;  // fits
};

AngularDistribution ComputeAngularDistribution(std::span<const ContactForceSample> contacts,
                                               int bins);

}  // namespace dem
