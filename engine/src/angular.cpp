#include "dem/angular.h"

#include <cmath>
#include <limits>
#include <numbers>

namespace dem {
namespace {

constexpr double kTwoPi = 2 * std::numbers::pi;

int BinIndex(double theta, int bins) {
  const double wrapped = theta - kTwoPi * std::floor(theta / kTwoPi);
  const int index = static_cast<int>(wrapped / kTwoPi * bins);
  // wrapped can round up to 2 pi for theta just below a multiple of 2 pi.
  return index < bins ? index : bins - 1;
}

bool IsFinite(const ContactForceSample& c) {
  return std::isfinite(c.theta) && std::isfinite(c.f_n) && std::isfinite(c.f_t);
}

struct Histogram {
  std::vector<double> normal, tangential;
  double total_normal = 0;
};

// Each contact enters at n_ij and at n_ji = -n_ij with the same F_N and F_T: reversing both
// f_ij and t_ij leaves the tangential component unchanged.
Histogram Accumulate(std::span<const ContactForceSample> contacts, int bins) {
  Histogram h{std::vector<double>(bins, 0.0), std::vector<double>(bins, 0.0)};
  for (const ContactForceSample& c : contacts) {
    if (!IsFinite(c)) continue;
    for (double theta : {c.theta, c.theta + std::numbers::pi}) {
      const int i = BinIndex(theta, bins);
      h.normal[i] += c.f_n;
      h.tangential[i] += c.f_t;
      h.total_normal += c.f_n;
    }
  }
  return h;
}

// Least squares of zeta_N on {1, s_i} and of zeta_T on {u_i}, with s_i and u_i the bin averages
// of sin 2 theta and cos 2 theta.
void Fit(AngularDistribution& d, double bin_width) {
  const double smear = std::sin(bin_width) / bin_width;
  double n = 0, s1 = 0, ss = 0, z = 0, zs = 0, uu = 0, tu = 0;
  for (std::size_t i = 0; i < d.theta.size(); ++i) {
    const double s = std::sin(2 * d.theta[i]) * smear;
    const double u = std::cos(2 * d.theta[i]) * smear;
    n += 1;
    s1 += s;
    ss += s * s;
    z += d.zeta_n[i];
    zs += d.zeta_n[i] * s;
    uu += u * u;
    tu += d.zeta_t[i] * u;
  }
  const double det = n * ss - s1 * s1;
  d.a0 = (ss * z - s1 * zs) / det;
  d.b = (n * zs - s1 * z) / det;
  d.c = tu / uu;
}

}  // namespace

AngularDistribution ComputeAngularDistribution(std::span<const ContactForceSample> contacts,
                                               int bins) {
  AngularDistribution d;
  if (bins < kMinAngularBins) {
    d.a0 = d.b = d.c = std::numeric_limits<double>::quiet_NaN();
    return d;
  }
  const double bin_width = kTwoPi / bins;
  const Histogram h = Accumulate(contacts, bins);
  const double norm = h.total_normal == 0 ? 0.0 : 1.0 / (h.total_normal * bin_width);
  for (int i = 0; i < bins; ++i) {
    d.theta.push_back((i + 0.5) * bin_width);
    d.zeta_n.push_back(h.normal[i] * norm);
    d.zeta_t.push_back(h.tangential[i] * norm);
  }
  Fit(d, bin_width);
  return d;
}

}  // namespace dem
