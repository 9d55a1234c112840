#include "dem/angular.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

namespace dem {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kA0 = 1 / (2 * kPi);  // the isotropic part; integrates to 1
constexpr double kB = 0.08;
constexpr double kC = 0.03;

double Integral(const std::vector<double>& zeta) {
  double sum = 0;
  for (double z : zeta) sum += z;
  return sum * 2 * kPi / static_cast<double>(zeta.size());
}

// Contacts at equally spaced angles (j + u) 2 pi / M, u from a fixed-seed RNG, with F_N equal to
// the density kA0 + kB sin 2 theta and F_T = kC cos 2 theta (both times a scale). Each angle is
// shifted by a random multiple of pi, which the pi-periodic density cannot see, to exercise the
// wrapping and the double counting.
std::vector<ContactForceSample> StratifiedContacts(int m, double scale) {
  std::mt19937_64 rng(20240917);
  std::uniform_real_distribution<double> offset(0.25, 0.75);  // away from bin edges
  std::uniform_int_distribution<int> turns(-6, 6);
  const double u = offset(rng);
  std::vector<ContactForceSample> contacts;
  for (int j = 0; j < m; ++j) {
    const double theta = (j + u) * 2 * kPi / m;
    contacts.push_back({theta + turns(rng) * kPi, scale * (kA0 + kB * std::sin(2 * theta)),
                        scale * kC * std::cos(2 * theta)});
  }
  return contacts;
}

TEST(AngularDistribution, RecoversBAndCFromStratifiedContacts) {
  // 100 points per bin, spacing h = 2 pi / 3600: each bin sum is a midpoint-type rule whose
  // error on the sin 2 theta and cos 2 theta amplitudes is below h^2 / 2 relative (the offset u
  // only shifts the phase by O(h), which changes b and c at second order).
  const int m = 3600, bins = 36;
  const double h = 2 * kPi / m;
  const auto d = ComputeAngularDistribution(StratifiedContacts(m, 7.5), bins);
  ASSERT_EQ(d.zeta_n.size(), 36u);
  EXPECT_NEAR(d.a0, kA0, 1e-12);
  EXPECT_NEAR(d.b, kB, kB * h * h);
  EXPECT_NEAR(d.c, kC, kC * h * h);
}

TEST(AngularDistribution, CoarseBinsStayUnbiased) {
  // 8 bins: a fit on bin-centre values would give 0.90 b; the bin-averaged basis does not.
  const int m = 8000;
  const double h = 2 * kPi / m;
  const auto d = ComputeAngularDistribution(StratifiedContacts(m, 1.0), 8);
  EXPECT_NEAR(d.b, kB, kB * h * h);
  EXPECT_NEAR(d.c, kC, kC * h * h);
}

TEST(AngularDistribution, RecoversBAndCFromRandomAnglesWithinStatisticalError) {
  // Uniform random angles with F_N proportional to the density. The fits are, up to O(dtheta^2),
  // the ratios b = sum F_N sin 2 theta / (pi sum F_N) and c = sum F_T cos 2 theta / (pi sum F_N);
  // the delta method for a ratio X/Y of means over M contacts (theta uniform, a0 = 1 / 2 pi)
  // gives Var = (Var X - 2 R Cov(X, Y) + R^2 Var Y) / (M E[Y]^2) with R = E[X] / E[Y], i.e. the
  // standard errors below. The tolerance is 5 of them.
  const int m = 200000;
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> angle(0, 2 * kPi);
  std::vector<ContactForceSample> contacts;
  for (int j = 0; j < m; ++j) {
    const double theta = angle(rng);
    contacts.push_back({theta, kA0 + kB * std::sin(2 * theta), kC * std::cos(2 * theta)});
  }
  const auto d = ComputeAngularDistribution(contacts, 36);
  const double pi2 = kPi * kPi;
  const double var_b = kA0 * kA0 / 2 + kB * kB / 8 - kB * kB / 2 + pi2 * std::pow(kB, 4) / 2;
  const double var_c = kC * kC / 8 + pi2 * kC * kC * kB * kB / 2;
  EXPECT_NEAR(d.b, kB, 5 * 2 * std::sqrt(var_b / m));
  EXPECT_NEAR(d.c, kC, 5 * 2 * std::sqrt(var_c / m));
}

TEST(AngularDistribution, ZetaNIntegratesToOneAndZetaTToZeroForASymmetricSet) {
  const auto d = ComputeAngularDistribution(StratifiedContacts(720, 3.0), 24);
  EXPECT_NEAR(Integral(d.zeta_n), 1.0, 1e-14);
  EXPECT_NEAR(Integral(d.zeta_t), 0.0, 1e-14);
}

TEST(AngularDistribution, EachContactCountsAtThetaAndThetaPlusPi) {
  const std::vector<ContactForceSample> one = {{0.1, 2.0, 0.5}};
  const auto d = ComputeAngularDistribution(one, 4);
  const double width = 2 * kPi / 4;
  EXPECT_DOUBLE_EQ(d.zeta_n[0], 1 / (2 * width));
  EXPECT_DOUBLE_EQ(d.zeta_n[2], 1 / (2 * width));
  EXPECT_EQ(d.zeta_n[1], 0.0);
  EXPECT_EQ(d.zeta_n[3], 0.0);
  EXPECT_DOUBLE_EQ(d.zeta_t[0], 0.5 / (2 * 2.0 * width));  // F_T over the sum of F_N
  EXPECT_DOUBLE_EQ(d.zeta_t[2], d.zeta_t[0]);
}

TEST(AngularDistribution, AnglesOutsideTheCircleWrap) {
  const std::vector<ContactForceSample> inside = {{0.3, 1.0, 0.2}, {2.0, 2.0, -0.1}};
  const std::vector<ContactForceSample> outside = {{0.3 + 14 * kPi, 1.0, 0.2},
                                                   {2.0 - 6 * kPi, 2.0, -0.1}};
  const auto a = ComputeAngularDistribution(inside, 12);
  const auto b = ComputeAngularDistribution(outside, 12);
  EXPECT_EQ(a.zeta_n, b.zeta_n);
  EXPECT_EQ(a.zeta_t, b.zeta_t);
  const std::vector<ContactForceSample> negative = {{-0.01, 1.0, 0.0}};
  EXPECT_GT(ComputeAngularDistribution(negative, 12).zeta_n[11], 0.0);  // just below 2 pi
}

TEST(AngularDistribution, BinCentresCoverTheCircle) {
  const auto d = ComputeAngularDistribution({}, 6);
  ASSERT_EQ(d.theta.size(), 6u);
  EXPECT_DOUBLE_EQ(d.theta.front(), kPi / 6);
  EXPECT_DOUBLE_EQ(d.theta.back(), 11 * kPi / 6);
}

TEST(AngularDistribution, NoContactsGivesZeros) {
  const auto d = ComputeAngularDistribution({}, 36);
  for (double z : d.zeta_n) EXPECT_EQ(z, 0.0);
  EXPECT_EQ(d.a0, 0.0);
  EXPECT_EQ(d.b, 0.0);
  EXPECT_EQ(d.c, 0.0);
}

TEST(AngularDistribution, TooFewBinsGivesNaNFits) {
  const std::vector<ContactForceSample> one = {{0.1, 1.0, 0.0}};
  const auto d = ComputeAngularDistribution(one, 2);
  EXPECT_TRUE(d.zeta_n.empty());
  EXPECT_TRUE(std::isnan(d.b));
}

TEST(AngularDistribution, SkipsNonFiniteContacts) {
  const std::vector<ContactForceSample> some = {
      {0.1, 1.0, 0.0}, {NAN, 1.0, 0.0}, {0.2, INFINITY, 0.0}};
  EXPECT_NEAR(Integral(ComputeAngularDistribution(some, 8).zeta_n), 1.0, 1e-15);
}

}  // namespace
}  // namespace dem
