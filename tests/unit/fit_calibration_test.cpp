// Are the reported exponent errors honest? Over 20 noise realisations of the same synthetic sweep
// the scatter of the fitted beta must match the reported statistical error within a factor 2
// (too wide is as wrong as too narrow), and the mean must sit on the true exponent.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <vector>

#include "fit/fit.h"
#include "fit_synthetic.h"

namespace gs::fit {
namespace {

struct Tally {
  std::vector<double> values, errors;
  double Mean(const std::vector<double>& v) const {
    double m = 0;
    for (double x : v) m += x;
    return m / static_cast<double>(v.size());
  }
  double Scatter() const {
    const double m = Mean(values);
    double ss = 0;
    for (double x : values) ss += (x - m) * (x - m);
    return std::sqrt(ss / static_cast<double>(values.size() - 1));
  }
};

void Calibrate(double beta) {
  testing::Synthetic s;
  s.beta = beta;
  s.pressures = {1e-4, 2.5e-4, 6.3e-4, 1.6e-3, 4e-3, 1e-2};
  s.amplitudes = 20;
  s.gamma0_to = 1.0;
  Tally storage, loss;
  int within = 0;
  const int realisations = 20;
  for (int r = 0; r < realisations; ++r) {
    const nlohmann::json g = FitGroups(testing::Generate(s, 5000 + r), {}).at(0);
    ASSERT_EQ(g["status"], "final") << g["reason"];
    for (auto [tally, key] : {std::pair{&storage, "beta_prime"}, {&loss, "beta_double_prime"}}) {
      tally->values.push_back(g[key]["value"].get<double>());
      tally->errors.push_back(g[key]["error"].get<double>());
      within += std::abs(tally->values.back() - beta) < 0.01;
    }
  }
  for (auto [tally, name] : {std::pair{&storage, "beta'"}, {&loss, "beta''"}}) {
    const double scatter = tally->Scatter(), error = tally->Mean(tally->errors);
    std::printf("%s: true %.3f mean %.4f scatter %.4f mean error %.4f ratio %.2f\n", name, beta,
                tally->Mean(tally->values), scatter, error, scatter / error);
    EXPECT_NEAR(tally->Mean(tally->values), beta, 0.005) << name;
    EXPECT_GT(scatter / error, 0.5) << name;
    EXPECT_LT(scatter / error, 2.0) << name;
  }
  std::printf("within 0.01 of the true beta: %d of %d\n", within, 2 * realisations);
  EXPECT_GE(within, 2 * realisations * 85 / 100);  // ~96% expected; 0.01 is ~2 sigma for beta'
}

TEST(FitCalibration, ScatterOverRealisationsMatchesTheErrorAtBetaOnePointOhFive) {
  Calibrate(1.05);
}

TEST(FitCalibration, ScatterOverRealisationsMatchesTheErrorAtBetaPointEight) {
  Calibrate(0.8);
}

// Real short runs do not collapse within their error bars. Here each pressure's bending point
// and G'' peak are moved at random by 10%: S_min >> 1, the curvature error is far too small, and
// the reported error must still match the scatter of beta over realisations of the distortion.
TEST(FitCalibration, CurvesThatDoNotCollapseWithinTheirErrorsGetAnHonestError) {
  const double beta = 1.0;
  Tally storage, loss;
  double curvature = 0, quality = 0;
  const int realisations = 20;
  for (int r = 0; r < realisations; ++r) {
    base::Normal distortion(900 + static_cast<std::uint64_t>(r));
    std::vector<ModulusPoint> points;
    for (double p : {1e-4, 2.5e-4, 6.3e-4, 1.6e-3, 4e-3, 1e-2}) {
      testing::Synthetic s;
      s.beta = beta;
      s.pressures = {p};
      s.amplitudes = 20;
      s.gamma0_to = 1.0;
      s.bend *= std::exp(0.1 * distortion());
      s.peak *= std::exp(0.1 * distortion());
      const std::vector<ModulusPoint> one =
          testing::Generate(s, 7000 + 10 * static_cast<std::uint64_t>(r) + points.size());
      points.insert(points.end(), one.begin(), one.end());
    }
    const nlohmann::json g = FitGroups(points, {}).at(0);
    ASSERT_EQ(g["status"], "final") << g["reason"];
    for (auto [tally, key] : {std::pair{&storage, "beta_prime"}, {&loss, "beta_double_prime"}}) {
      tally->values.push_back(g[key]["value"].get<double>());
      tally->errors.push_back(g[key]["error"].get<double>());
    }
    curvature += g["beta_prime"]["curvature_error"].get<double>() / realisations;
    quality += g["beta_prime"]["quality"].get<double>() / realisations;
  }
  for (auto [tally, name] : {std::pair{&storage, "beta'"}, {&loss, "beta''"}}) {
    double ss = 0;
    for (double v : tally->values) ss += (v - beta) * (v - beta);
    const double rms = std::sqrt(ss / realisations), error = tally->Mean(tally->errors);
    std::printf("%s: rms deviation %.4f mean error %.4f ratio %.2f\n", name, rms, error,
                rms / error);
    EXPECT_GT(rms / error, 0.5) << name;
    EXPECT_LT(rms / error, 2.0) << name;
  }
  std::printf("beta': mean S_min %.2f, mean curvature error %.4f\n", quality, curvature);
  EXPECT_GT(quality, 1.5);
  EXPECT_GT(storage.Mean(storage.errors), 3 * curvature);
}

// A packing term of known size (fit_synthetic.h: 3% on the moduli, the bending point and the G''
// peak of each packing) under cycle errors that know nothing of it (0.3%, raised to the 1% floor),
// for k = 1, 2, 4, 8 packings a grid point. The fit averages a point's packings and takes the
// larger of their standard error and the cycles' error; one packing leaves the spread to the
// collapse's S_min and the jackknife. Coverage: the share of realisations whose reported error
// holds the true beta, for beta' and beta'' together; 68% for an honest one-sigma error.
double PackingCoverage(int packings, int realisations) {
  const double beta = 1.0;
  testing::Synthetic s;
  s.beta = beta;
  s.pressures = {1e-4, 2.5e-4, 6.3e-4, 1.6e-3, 4e-3, 1e-2};
  s.amplitudes = 20;
  s.gamma0_to = 1.0;
  s.noise = 0.003;
  s.packing = 0.03;
  s.seeds.clear();
  for (int k = 1; k <= packings; ++k) s.seeds.push_back(static_cast<std::uint64_t>(k));
  int covered = 0, total = 0;
  double z2 = 0;
  for (int r = 0; r < realisations; ++r) {
    const nlohmann::json g =
        FitGroups(testing::Generate(s, 11000 + 100 * static_cast<std::uint64_t>(packings) + r), {})
            .at(0);
    EXPECT_EQ(g["status"], "final") << g["reason"];
    if (g["status"] != "final") continue;
    for (const char* key : {"beta_prime", "beta_double_prime"}) {
      const double d = g[key]["value"].get<double>() - beta, e = g[key]["error"].get<double>();
      covered += std::abs(d) <= e;
      z2 += d * d / (e * e);
      ++total;
    }
  }
  const double rate = static_cast<double>(covered) / total;
  std::printf("%d packings: the error covers the truth in %d of %d (%.0f%%), rms(d/error) %.2f\n",
              packings, covered, total, 100 * rate, std::sqrt(z2 / total));
  return rate;
}

TEST(FitCalibration, ErrorsCoverTheTruthAtTheirRateWithAPackingTermForOneToEightPackings) {
  for (int packings : {1, 2, 4, 8}) {
    SCOPED_TRACE(packings);
    const double rate = PackingCoverage(packings, 20);
    EXPECT_GE(rate, 0.5);
    EXPECT_LE(rate, 0.95);
  }
}

}  // namespace
}  // namespace gs::fit
