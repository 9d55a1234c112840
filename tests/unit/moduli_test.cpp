#include "dem/moduli.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <vector>

namespace dem {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kTol = 1e-12;  // relative; the DFT of S = 64 samples loses a few ulps

struct Term {
  int n;
  double storage;  // G'_n
  double loss;     // G''_n
};

// sigma_k = offset + gamma0 sum_n (G'_n sin n phi_k + G''_n cos n phi_k), phi_k = 2 pi k / S.
std::vector<double> Synthesize(int samples, double gamma0, double offset,
                               const std::vector<Term>& terms) {
  std::vector<double> sigma(samples, offset);
  for (int k = 0; k < samples; ++k) {
    const double phi = 2 * kPi * k / samples;
    for (const Term& t : terms) {
      sigma[k] += gamma0 * (t.storage * std::sin(t.n * phi) + t.loss * std::cos(t.n * phi));
    }
  }
  return sigma;
}

void ExpectRelNear(double actual, double expected, double scale) {
  EXPECT_NEAR(actual, expected, kTol * scale) << "expected " << expected;
}

class NonlinearSignal : public ::testing::Test {
 protected:
  static constexpr double kGamma0 = 0.02;
  static constexpr double kOmega = 0.5;
  static constexpr double kOffset = 0.7;
  const std::vector<Term> terms_ = {{1, 1.3, 0.4}, {3, 0.1, -0.05}, {5, -0.02, 0.015}};
  const std::vector<double> sigma_ = Synthesize(64, kGamma0, kOffset, terms_);
  const CycleModuli m_ = AnalyzeCycle(sigma_, kGamma0, kOmega);
};

TEST_F(NonlinearSignal, RecoversMeanAndFirstHarmonic) {
  ExpectRelNear(m_.mean_stress, kOffset, kOffset);
  ExpectRelNear(m_.storage_modulus_h1, 1.3, 1.3);
  ExpectRelNear(m_.loss_modulus_h1, 0.4, 0.4);
}

TEST_F(NonlinearSignal, RecoversHigherHarmonicsAndZerosElsewhere) {
  ASSERT_EQ(m_.storage_harmonics.size(), 8u);  // n = 1, 3, ..., 15
  ASSERT_EQ(m_.loss_harmonics.size(), 8u);
  ExpectRelNear(m_.storage_harmonics[1], 0.1, 1.3);
  ExpectRelNear(m_.loss_harmonics[1], -0.05, 1.3);
  ExpectRelNear(m_.storage_harmonics[2], -0.02, 1.3);
  ExpectRelNear(m_.loss_harmonics[2], 0.015, 1.3);
  for (std::size_t i = 3; i < 8; ++i) {
    EXPECT_NEAR(m_.storage_harmonics[i], 0, kTol * 1.3) << "n = " << 2 * i + 1;
    EXPECT_NEAR(m_.loss_harmonics[i], 0, kTol * 1.3) << "n = " << 2 * i + 1;
  }
}

TEST_F(NonlinearSignal, SeedModuliAreTheWaveformAtQuarterAndZeroPhase) {
  // sigma~(pi/2)/gamma0 = sum G'_n sin(n pi/2); sigma~(0)/gamma0 = sum G''_n (> 0 here).
  const double g_storage = 1.3 - 0.1 - 0.02;
  const double g_loss = 0.4 - 0.05 + 0.015;
  ExpectRelNear(m_.storage_modulus, g_storage, g_storage);
  ExpectRelNear(m_.loss_modulus, g_loss, g_loss);
}

TEST_F(NonlinearSignal, EwoldtMeasuresEqualTheirAnalyticSums) {
  const double g_m = 1.3 + 3 * 0.1 + 5 * -0.02;
  const double g_l = 1.3 - 0.1 - 0.02;
  const double eta_m = (0.4 - 3 * -0.05 + 5 * 0.015) / kOmega;
  const double eta_l = (0.4 - 0.05 + 0.015) / kOmega;
  ExpectRelNear(m_.storage_modulus_m, g_m, g_m);
  ExpectRelNear(m_.storage_modulus_l, g_l, g_l);
  ExpectRelNear(m_.viscosity_m, eta_m, eta_m);
  ExpectRelNear(m_.viscosity_l, eta_l, eta_l);
  EXPECT_NEAR(m_.stiffening_ratio, (g_l - g_m) / g_l, 1e-11);
  EXPECT_NEAR(m_.thickening_ratio, (eta_l - eta_m) / eta_l, 1e-11);
}

TEST(AnalyzeCycle, PurelyElasticSignalHasNoLoss) {
  const auto sigma = Synthesize(200, 1e-3, -0.3, {{1, 2.5, 0.0}});
  const CycleModuli m = AnalyzeCycle(sigma, 1e-3, 1.0);
  EXPECT_NEAR(m.storage_modulus, 2.5, kTol * 2.5);
  EXPECT_NEAR(m.loss_modulus, 0, kTol * 2.5);
  EXPECT_NEAR(m.loss_modulus_h1, 0, kTol * 2.5);
  EXPECT_NEAR(m.viscosity_l, 0, kTol * 2.5);
  EXPECT_TRUE(std::isfinite(m.thickening_ratio));  // no 0/0 when eta'_L vanishes
}

TEST(AnalyzeCycle, PurelyViscousSignalHasNoStorage) {
  const auto sigma = Synthesize(200, 1e-3, 0.0, {{1, 0.0, 0.8}});
  const CycleModuli m = AnalyzeCycle(sigma, 1e-3, 2.0);
  EXPECT_NEAR(m.storage_modulus, 0, kTol * 0.8);
  EXPECT_NEAR(m.storage_modulus_h1, 0, kTol * 0.8);
  EXPECT_NEAR(m.loss_modulus, 0.8, kTol * 0.8);
  EXPECT_NEAR(m.viscosity_l, 0.4, kTol * 0.4);  // G'' / Omega
  EXPECT_NEAR(m.viscosity_m, 0.4, kTol * 0.4);
}

TEST(AnalyzeCycle, LossTakesThePiBranchWhenSigmaAtZeroIsNegative) {
  // sigma = gamma0 A sin(phi + delta), delta = -0.4: sigma~(0) < 0 < sigma~(pi).
  const double a = 1.7, delta = -0.4, gamma0 = 0.05;
  const auto sigma = Synthesize(48, gamma0, 0.2, {{1, a * std::cos(delta), a * std::sin(delta)}});
  const CycleModuli m = AnalyzeCycle(sigma, gamma0, 1.0);
  ASSERT_LT(sigma[0] - m.mean_stress, 0);
  EXPECT_NEAR(m.loss_modulus, a * std::sin(0.4), kTol * a);
  EXPECT_NEAR(m.loss_modulus_h1, a * std::sin(delta), kTol * a);
}

TEST(AnalyzeCycle, SmallestCycleReportsHarmonicsBelowNyquist) {
  const auto sigma = Synthesize(8, 0.1, 0.0, {{1, 1.0, 0.5}, {3, 0.2, 0.1}});
  const CycleModuli m = AnalyzeCycle(sigma, 0.1, 1.0);
  ASSERT_EQ(m.storage_harmonics.size(), 2u);
  EXPECT_NEAR(m.storage_harmonics[1], 0.2, kTol);
  EXPECT_NEAR(m.loss_harmonics[1], 0.1, kTol);
}

TEST(AnalyzeCycle, HighHarmonicsStayAccurateForLongCycles) {
  const auto sigma = Synthesize(4096, 0.01, 1.0, {{1, 1.0, 0.3}, {15, 0.01, -0.02}});
  const CycleModuli m = AnalyzeCycle(sigma, 0.01, 1.0);
  ASSERT_EQ(m.storage_harmonics.size(), 8u);
  EXPECT_NEAR(m.storage_harmonics[7], 0.01, 1e-11);
  EXPECT_NEAR(m.loss_harmonics[7], -0.02, 1e-11);
}

TEST(AnalyzeCycle, MaxHarmonicCapsTheSeriesAndTheTangents) {
  const auto sigma = Synthesize(64, 0.1, 0.0, {{1, 1.0, 0.0}, {7, 0.5, 0.0}});
  const CycleModuli m = AnalyzeCycle(sigma, 0.1, 1.0, 5);
  EXPECT_EQ(m.storage_harmonics.size(), 3u);  // n = 1, 3, 5
  EXPECT_NEAR(m.storage_modulus_m, 1.0, kTol);
  EXPECT_NEAR(m.storage_modulus_l, 1.0 - 0.5, kTol);  // the waveform still sees n = 7
}

TEST(AnalyzeCycle, RejectsBadInputWithNaN) {
  const std::vector<double> six(6, 1.0), eight(8, 1.0);
  EXPECT_TRUE(std::isnan(AnalyzeCycle(six, 0.1, 1.0).storage_modulus));
  EXPECT_TRUE(std::isnan(AnalyzeCycle(eight, 0.0, 1.0).loss_modulus));
  EXPECT_TRUE(std::isnan(AnalyzeCycle(eight, 0.1, -1.0).viscosity_m));
  EXPECT_TRUE(AnalyzeCycle(six, 0.1, 1.0).storage_harmonics.empty());
}

TEST(ValidateCycle, NamesTheOffendingValue) {
  EXPECT_TRUE(ValidateCycle(200, 1e-3, 0.1).ok());
  const base::Status bad_samples = ValidateCycle(10, 1e-3, 0.1);
  EXPECT_EQ(bad_samples.code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(bad_samples.message().find("10"), std::string::npos);
  EXPECT_NE(ValidateCycle(4, 1e-3, 0.1).message().find("multiple of 4"), std::string::npos);
  EXPECT_NE(ValidateCycle(8, NAN, 0.1).message().find("gamma0"), std::string::npos);
  EXPECT_NE(ValidateCycle(8, 1.0, 0.0).message().find("omega"), std::string::npos);
}

TEST(MeanAndStandardError, KnownSet) {
  const std::vector<double> v = {1, 2, 3, 4, 5};  // sample variance 2.5
  const MeanError e = MeanAndStandardError(v);
  EXPECT_DOUBLE_EQ(e.mean, 3.0);
  EXPECT_DOUBLE_EQ(e.error, std::sqrt(2.5 / 5));
}

TEST(MeanAndStandardError, SingleValueHasZeroError) {
  const std::vector<double> v = {4.25};
  const MeanError e = MeanAndStandardError(v);
  EXPECT_EQ(e.mean, 4.25);
  EXPECT_EQ(e.error, 0.0);
}

TEST(MeanAndStandardError, EmptyIsNaN) {
  const MeanError e = MeanAndStandardError({});
  EXPECT_TRUE(std::isnan(e.mean));
  EXPECT_TRUE(std::isnan(e.error));
}

}  // namespace
}  // namespace dem
