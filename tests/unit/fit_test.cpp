// The fit module on synthetic tables from known master curves (fit_synthetic.h) and on CSV files.
#include "fit/fit.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "fit/collapse.h"
#include "fit_synthetic.h"

namespace gs::fit {
namespace {

using nlohmann::json;
using testing::Generate;
using testing::Synthetic;

double Num(const json& j) {
  return j.is_number() ? j.get<double>() : NAN;
}

// 6 pressures over 2 decades, 20 amplitudes on one gamma0 grid from 1e-6 to 1 (as a real sweep
// reaching gamma0 = 1), so that even the highest pressure reaches well into the x^-1 tails.
Synthetic Sweep(double beta) {
  Synthetic s;
  s.beta = beta;
  s.pressures = {1e-4, 2.5e-4, 6.3e-4, 1.6e-3, 4e-3, 1e-2};
  s.amplitudes = 20;
  s.gamma0_to = 1.0;
  return s;
}

json FitOne(const std::vector<ModulusPoint>& points, FitOptions options = {}) {
  const json groups = FitGroups(points, options);
  EXPECT_EQ(groups.size(), 1u);
  return groups.at(0);
}

void ExpectCannotFit(const json& g, const std::string& reason_part) {
  EXPECT_EQ(g["status"], "cannot_fit");
  ASSERT_TRUE(g["reason"].is_string());
  EXPECT_NE(g["reason"].get<std::string>().find(reason_part), std::string::npos) << g["reason"];
  for (const char* exponent : {"beta_prime", "beta_double_prime"}) {
    EXPECT_TRUE(g[exponent]["value"].is_null()) << exponent;
    EXPECT_EQ(g[exponent]["status"], "cannot_fit") << exponent;
    EXPECT_TRUE(g[exponent]["reason"].is_string()) << exponent;
  }
}

// ---- the collapse quality ------------------------------------------------------------------

std::vector<detail::CollapseCurve> PowerLawCurves(double beta, double noise, std::uint64_t seed) {
  base::Normal gauss(seed);
  std::vector<detail::CollapseCurve> curves;
  for (double p : {1e-4, 3e-4, 1e-3, 3e-3}) {
    detail::CollapseCurve c;
    c.log_p = std::log(p);
    for (int i = 0; i < 40; ++i) {
      const double log_gamma0 = std::log(1e-5) + 0.15 * i;
      c.log_gamma0.push_back(log_gamma0);
      c.log_y.push_back(-(log_gamma0 - beta * c.log_p) + noise * gauss());  // y = x^-1
      c.var_log_y.push_back(noise * noise);
    }
    curves.push_back(c);
  }
  return curves;
}

TEST(CollapseQuality, IsAboutOneForCurvesThatCollapseWithinTheirErrors) {
  // Straight lines in ln-ln are interpolated exactly, so S measures the noise alone.
  const auto curves = PowerLawCurves(1.0, 0.03, 11);
  const detail::Quality q = detail::CollapseQuality(curves, 1.0);
  EXPECT_GT(q.terms, 100);
  EXPECT_NEAR(q.s, 1.0, 0.3);
  EXPECT_GT(detail::CollapseQuality(curves, 1.05).s, 3 * q.s);
}

TEST(CollapseQuality, NoiselessDataAreMinimalAtTheTrueExponent) {
  const auto curves = PowerLawCurves(0.9, 1e-6, 12);
  const detail::CollapseMinimum m = detail::MinimiseQuality(curves, 0.5, 2.0, 600);
  ASSERT_TRUE(m.ok) << m.problem;
  EXPECT_NEAR(m.beta, 0.9, 1e-4);
  EXPECT_FALSE(m.at_edge);
  EXPECT_FALSE(m.flat);
}

TEST(CollapseQuality, CurvesThatNeverOverlapCannotBeMinimised) {
  auto curves = PowerLawCurves(1.0, 0.03, 13);
  curves.resize(2);
  for (double& g : curves[1].log_gamma0) g += 40;  // 17 decades away from curve 0
  const detail::CollapseMinimum m = detail::MinimiseQuality(curves, 0.5, 2.0, 600);
  EXPECT_FALSE(m.ok);
  EXPECT_NE(m.problem.find("overlap"), std::string::npos);
}

// ---- exponents and G'_res on synthetic sweeps -------------------------------------------------

void ExpectExponentRecovered(const json& x, double beta) {
  ASSERT_TRUE(x.is_object());
  const double value = Num(x["value"]), error = Num(x["error"]);
  EXPECT_NEAR(value, beta, 0.01);
  EXPECT_LT(std::abs(value - beta), 3 * error);
  EXPECT_GT(error, 0.001);  // 3% noise: an honest error is a few 1e-3, not 1e-5
  EXPECT_LT(error, 0.02);
  EXPECT_GT(Num(x["quality"]), 0.5);
  EXPECT_LT(Num(x["quality"]), 2.5);
  EXPECT_TRUE(x["jackknife_error"].is_number());
  EXPECT_TRUE(x["systematic_error"].is_number());
  EXPECT_EQ(x["variants"].size(), 8u);
}

TEST(FitGroups, RecoversBetaOnePointOhFive) {
  const json g = FitOne(Generate(Sweep(1.05), 101));
  EXPECT_EQ(g["status"], "final");
  ExpectExponentRecovered(g["beta_prime"], 1.05);
  ExpectExponentRecovered(g["beta_double_prime"], 1.05);
}

TEST(FitGroups, RecoversBetaPointEight) {
  const json g = FitOne(Generate(Sweep(0.8), 202));
  EXPECT_EQ(g["status"], "final");
  ExpectExponentRecovered(g["beta_prime"], 0.8);
  ExpectExponentRecovered(g["beta_double_prime"], 0.8);
}

TEST(FitGroups, RecoversTheResidualModulusLaw) {
  Synthetic s = Sweep(1.0);
  s.g_mu = 0.3;
  s.a = 2.0;
  const json g = FitOne(Generate(s, 303));
  const json& offset = g["g_res"]["offset"];
  const json& coeff = g["g_res"]["sqrt_coeff"];
  EXPECT_NEAR(Num(offset["value"]), 0.3, 3 * Num(offset["error"]));
  EXPECT_NEAR(Num(coeff["value"]), 2.0, 3 * Num(coeff["error"]));
  EXPECT_LT(Num(offset["error"]), 0.01);
  EXPECT_LT(Num(coeff["error"]), 0.2);
  ASSERT_EQ(g["g_res"]["plateaus"].size(), 6u);
  for (const json& p : g["g_res"]["plateaus"]) {
    const double expected = 0.3 + 2.0 * std::sqrt(Num(p["pressure_hat"]));
    EXPECT_NEAR(Num(p["value"]), expected, 4 * Num(p["error"]));
    EXPECT_EQ(p["rule"], "mean_below_x_max");
  }
}

// What the status page draws beside a fit: S(beta) around the minimum.
TEST(FitGroups, ExponentsCarryTheirQualityCurves) {
  const std::vector<ModulusPoint> points = Generate(Sweep(1.05), 101);
  const json g = FitOne(points);
  ASSERT_EQ(g["status"], "final");
  EXPECT_EQ(Num(g["g_res"]["plateau_x_max"]), 0.1);
  for (const char* key : {"beta_prime", "beta_double_prime"}) {
    const json& x = g[key];
    SCOPED_TRACE(key);
    const json& curve = x["quality_curve"];
    ASSERT_EQ(curve["beta"].size(), 61u);
    ASSERT_EQ(curve["s"].size(), 61u);
    EXPECT_EQ(curve["range"], "around the fitted exponent");
    const double beta = Num(x["value"]);
    EXPECT_LT(Num(curve["beta"].front()), beta - 5 * Num(x["error"]));
    EXPECT_GT(Num(curve["beta"].back()), beta + 5 * Num(x["error"]));
    // Six errors either side (at least 0.05): a close look, not the whole beta_range.
    const double half = std::clamp(6 * Num(x["error"]), 0.05, 0.375);
    EXPECT_NEAR(Num(curve["beta"].back()) - Num(curve["beta"].front()), 2 * half, 1e-9);
    // Its smallest sample lies next to the fitted beta, at about S_min; both ends are higher.
    std::size_t best = 0;
    for (std::size_t i = 0; i < 61; ++i) {
      if (Num(curve["s"][i]) < Num(curve["s"][best])) best = i;
    }
    const double step = Num(curve["beta"][1]) - Num(curve["beta"][0]);
    EXPECT_NEAR(Num(curve["beta"][best]), beta, step);
    EXPECT_NEAR(Num(curve["s"][best]), Num(x["quality"]), 0.05 * Num(x["quality"]));
    EXPECT_GT(Num(curve["s"].front()), 2 * Num(x["quality"]));
    EXPECT_GT(Num(curve["s"].back()), 2 * Num(x["quality"]));
  }
}

// An exponent that cannot be fitted shows S over all of beta_range: why it cannot (here S falls
// all the way to the range's lower edge).
TEST(FitGroups, UnfittedExponentShowsTheQualityOverTheWholeRange) {
  FitOptions o;
  o.beta_min = 1.3;
  o.beta_max = 2.0;
  const json g = FitOne(Generate(Sweep(1.0), 1), o);
  ASSERT_EQ(g["beta_prime"]["status"], "cannot_fit");
  const json& curve = g["beta_prime"]["quality_curve"];
  ASSERT_TRUE(curve.is_object()) << g["beta_prime"];
  EXPECT_EQ(curve["range"], "beta_range");
  EXPECT_EQ(Num(curve["beta"].front()), 1.3);
  EXPECT_EQ(Num(curve["beta"].back()), 2.0);
  EXPECT_LT(Num(curve["s"].front()), Num(curve["s"].back()));
}

TEST(FitGroups, DerivesBendingPointLossPeakTailsAndCrossover) {
  const Synthetic s = Sweep(1.0);
  const json g = FitOne(Generate(s, 404));
  EXPECT_NEAR(Num(g["bending_point"]["value"]), s.bend, 0.1 * s.bend);
  EXPECT_NEAR(Num(g["loss_peak"]["x"]), s.peak, 0.1 * s.peak);
  const double slope_s = Num(g["large_amplitude_slopes"]["storage"]["value"]);
  const double slope_l = Num(g["large_amplitude_slopes"]["loss"]["value"]);
  EXPECT_NEAR(slope_s, -1.0, 0.08);
  EXPECT_NEAR(slope_l, -1.0, 0.15);
  // The paper's x_c (middle of 0.4 <= slope <= 0.8) of g0 + c x is sqrt(2/3 * 4) g0/c.
  EXPECT_NEAR(Num(g["x_c"]["value"]), std::sqrt(8.0 / 3) * s.g0 / s.rise,
              0.2 * std::sqrt(8.0 / 3) * s.g0 / s.rise);
  for (const json& p : g["g_loss_plateau"]["per_pressure"]) {
    if (!p["value"].is_number()) continue;
    const double g_res = s.g_mu + s.a * std::sqrt(Num(p["pressure_hat"]));
    EXPECT_NEAR(Num(p["value"]), s.g0 * g_res, 0.15 * s.g0 * g_res);
  }
}

TEST(FitGroups, BendingPointAndPeakOnTheCollapseVariable) {
  const Synthetic s = Sweep(0.8);
  const json g = FitOne(Generate(s, 505));
  EXPECT_NEAR(Num(g["bending_point"]["collapsed"]["value"]), s.bend, 0.1 * s.bend);
  EXPECT_NEAR(Num(g["loss_peak"]["collapsed_x"]["value"]), s.peak, 0.1 * s.peak);
  // In gamma0/P itself the bending point then drifts with P, which its error shows.
  EXPECT_GT(Num(g["bending_point"]["error"]), 0.1 * Num(g["bending_point"]["value"]));
}

// What each collapse was fitted on, per pressure: from the first amplitude that meets the
// window's condition to the largest (fit.h, "Fitting windows").
TEST(FitGroups, RecordsEachCollapsesWindowPerPressure) {
  const Synthetic s = Sweep(1.0);
  const std::vector<ModulusPoint> points = Generate(s, 606);
  const json g = FitOne(points);
  ASSERT_EQ(g["beta_prime"]["window"].size(), s.pressures.size()) << g["beta_prime"].dump();
  ASSERT_EQ(g["beta_double_prime"]["window"].size(), s.pressures.size());
  for (std::size_t k = 0; k < s.pressures.size(); ++k) {
    const double p = s.pressures[k];
    std::vector<const ModulusPoint*> curve;
    for (const ModulusPoint& m : points) {
      if (m.pressure_hat == p) curve.push_back(&m);
    }
    const double g_res = Num(g["g_res"]["plateaus"][k]["value"]);
    std::vector<double> low_loss;
    for (const ModulusPoint* m : curve) {
      if (m->gamma0_eff / p <= 0.1) low_loss.push_back(m->loss_modulus);
    }
    std::sort(low_loss.begin(), low_loss.end());
    const std::size_t n = low_loss.size();
    const double loss_level =
        3 * (n % 2 ? low_loss[n / 2] : 0.5 * (low_loss[n / 2 - 1] + low_loss[n / 2]));
    std::size_t first_storage = curve.size(), first_loss = curve.size();
    for (std::size_t i = 0; i < curve.size(); ++i) {
      if (curve[i]->storage_modulus <= 0.9 * g_res) {
        first_storage = i;
        break;
      }
    }
    for (std::size_t i = 0; i < curve.size(); ++i) {
      if (curve[i]->loss_modulus >= loss_level) {
        first_loss = i;
        break;
      }
    }
    const auto expect_span = [&](const json& w, std::size_t first, const char* what) {
      SCOPED_TRACE(std::string(what) + " at P = " + std::to_string(p));
      EXPECT_NEAR(Num(w["pressure_hat"]), p, 1e-12 * p);
      EXPECT_NEAR(Num(w["gamma0_from"]), curve[first]->gamma0_eff, 1e-9 * curve[first]->gamma0_eff);
      EXPECT_NEAR(Num(w["gamma0_to"]), curve.back()->gamma0_eff, 1e-9);
      EXPECT_EQ(w["points"], static_cast<int>(curve.size() - first));
    };
    ASSERT_GT(first_storage, 0u);
    ASSERT_LT(first_storage, curve.size() - 1);
    ASSERT_GT(first_loss, 0u);
    expect_span(g["beta_prime"]["window"][k], first_storage, "beta'");
    expect_span(g["beta_double_prime"]["window"][k], first_loss, "beta''");
  }
}

TEST(FitGroups, AcrossOmegaFindsLossPlateauAndCrossoverProportionalToOmega) {
  std::vector<ModulusPoint> points;
  for (double omega : {2.5e-4, 5e-4, 1e-3}) {
    Synthetic s = Sweep(1.0);
    s.omega_hat_over_2pi = omega;
    s.g0 = 2 * std::numbers::pi * omega;  // G''_0/G'_res = Omega_hat xi_n, xi_n = 1
    s.pressures = {1e-4, 3e-4, 1e-3, 3e-3};
    s.gamma0_from = 1e-7;
    const std::vector<ModulusPoint> one = Generate(s, static_cast<std::uint64_t>(omega * 1e7));
    points.insert(points.end(), one.begin(), one.end());
  }
  FitOptions o;
  o.bootstrap_replicas = 8;
  const json groups = FitGroups(points, o);
  ASSERT_EQ(groups.size(), 3u);
  for (const json& g : groups) {
    ASSERT_TRUE(g["across_omega"].is_object()) << g["reason"];
    const json& a = g["across_omega"];
    EXPECT_EQ(a["omegas"].size(), 3u);
    EXPECT_NEAR(Num(a["g_loss_plateau"]["exponent"]["value"]), 1.0, 0.1);
    EXPECT_NEAR(Num(a["x_c"]["exponent"]["value"]), 1.0, 0.15);
    // x_c = 1.63 g0/c = 1.63 Omega_hat / 0.1
    EXPECT_NEAR(Num(a["x_c"]["x_c_over_omega_hat"]["value"]), std::sqrt(8.0 / 3) / 0.1, 4);
  }
  EXPECT_LT(Num(groups[0]["omega_hat_over_2pi"]), Num(groups[2]["omega_hat_over_2pi"]));
}

TEST(FitGroups, AveragesSeedsAndCarriesTheirSpread) {
  Synthetic s = Sweep(1.0);
  s.seeds = {1, 2, 3, 4};
  s.with_errors = false;
  const json g = FitOne(Generate(s, 606));
  EXPECT_EQ(g["status"], "final");
  EXPECT_EQ(g["points"], 6 * 20 * 4);
  EXPECT_EQ(g["errors"]["max_seeds"], 4);
  EXPECT_EQ(g["errors"]["seed_averaged_amplitudes"], 6 * 20);
  EXPECT_EQ(g["errors"]["amplitudes_with_assumed_error"], 0);
  EXPECT_NEAR(Num(g["beta_prime"]["value"]), 1.0, 0.01);
  // 3% per seed, 4 seeds: the plateau error is ~1.5% of G'_res over sqrt(points).
  const json& p0 = g["g_res"]["plateaus"][0];
  EXPECT_LT(Num(p0["error"]), 0.015 * Num(p0["value"]));
}

TEST(FitGroups, PressuresAndGroupKeysEqualWithinRoundingAreOne) {
  Synthetic s = Sweep(1.0);
  s.seeds = {1, 2};
  std::vector<ModulusPoint> points = Generate(s, 616);
  for (ModulusPoint& p : points) {
    if (p.seed == 2) {  // as if read back from text with another rounding
      p.pressure_hat *= 1 + 1e-12;
      p.gamma0_eff *= 1 - 1e-12;
      p.mu *= 1 + 1e-13;
    }
  }
  FitOptions o;
  o.bootstrap_replicas = 0;
  const json g = FitOne(points, o);
  EXPECT_EQ(g["status"], "final") << g["reason"];
  EXPECT_EQ(g["pressures"], 6);
  EXPECT_EQ(g["errors"]["seed_averaged_amplitudes"], 6 * 20);
}

TEST(FitGroups, UnusableOptionsAreAReason) {
  FitOptions o;
  o.beta_min = 2.0;
  o.beta_max = 0.5;
  ExpectCannotFit(FitOne(Generate(Sweep(1.0), 1), o), "beta_range");
}

TEST(FitGroups, RecordsAnAssumedRelativeError) {
  Synthetic s = Sweep(1.0);
  s.with_errors = false;
  FitOptions o;
  o.default_relative_error = 0.04;
  const json g = FitOne(Generate(s, 707), o);
  EXPECT_EQ(g["status"], "final");
  EXPECT_DOUBLE_EQ(Num(g["errors"]["assumed_relative_error"]), 0.04);
  EXPECT_EQ(g["errors"]["amplitudes_with_assumed_error"], 6 * 20);
}

TEST(FitGroups, IsProvisionalWhileTheGridIsIncomplete) {
  FitOptions o;
  o.provisional = true;
  o.bootstrap_replicas = 0;
  const json g = FitOne(Generate(Sweep(1.0), 808), o);
  EXPECT_EQ(g["status"], "provisional");
  EXPECT_TRUE(g["beta_prime"]["value"].is_number());
}

TEST(FitGroups, GroupsAreSortedAndCarryTheDesignKeys) {
  Synthetic a = Sweep(1.0), b = Sweep(1.0);
  a.mu = 1.0;
  b.mu = 0.1;
  std::vector<ModulusPoint> points = Generate(a, 1);
  const std::vector<ModulusPoint> more = Generate(b, 2);
  points.insert(points.end(), more.begin(), more.end());
  FitOptions o;
  o.bootstrap_replicas = 0;
  const json groups = FitGroups(points, o);
  ASSERT_EQ(groups.size(), 2u);
  EXPECT_DOUBLE_EQ(Num(groups[0]["mu"]), 0.1);
  EXPECT_DOUBLE_EQ(Num(groups[1]["mu"]), 1.0);
  for (const json& g : groups) {
    for (const char* key :
         {"mu", "omega_hat_over_2pi", "N", "status", "reason", "beta_prime", "beta_double_prime",
          "g_res", "bending_point", "loss_peak", "large_amplitude_slopes", "g_loss_plateau", "x_c",
          "across_omega", "job_ids", "points"}) {
      EXPECT_TRUE(g.contains(key)) << key;
    }
    for (const char* key : {"value", "error", "quality", "jackknife_error", "systematic_error"}) {
      EXPECT_TRUE(g["beta_prime"].contains(key)) << key;
      EXPECT_TRUE(g["beta_double_prime"].contains(key)) << key;
    }
    EXPECT_TRUE(g["g_res"]["offset"]["value"].is_number());
    EXPECT_TRUE(g["g_res"]["sqrt_coeff"]["error"].is_number());
    EXPECT_EQ(g["N"], 512);
    EXPECT_EQ(g["points"], 6 * 20);
    EXPECT_EQ(g["job_ids"].size(), 6u * 20u);
    EXPECT_TRUE(std::is_sorted(g["job_ids"].begin(), g["job_ids"].end()));
  }
}

// ---- groups that cannot be fitted --------------------------------------------------------------

TEST(FitGroups, OnePressureCannotBeFitted) {
  Synthetic s = Sweep(1.0);
  s.pressures = {1e-3};
  ExpectCannotFit(FitOne(Generate(s, 1)), "only one usable pressure");
}

TEST(FitGroups, TooFewAmplitudesCannotBeFitted) {
  Synthetic s = Sweep(1.0);
  s.amplitudes = 2;
  const json g = FitOne(Generate(s, 1));
  ExpectCannotFit(g, "no pressure with enough amplitudes");
  EXPECT_EQ(g["skipped_pressures"].size(), 6u);
}

TEST(FitGroups, NaNModulusCannotBeFitted) {
  std::vector<ModulusPoint> points = Generate(Sweep(1.0), 1);
  points[7].loss_modulus = NAN;
  ExpectCannotFit(FitOne(points), "loss_modulus is not finite");
}

TEST(FitGroups, NonPositiveModulusIsExcludedAndListed) {
  std::vector<ModulusPoint> points = Generate(Sweep(1.0), 1);
  points[30].storage_modulus = -0.01;
  const json g = FitOne(points);
  EXPECT_NE(g["status"], "cannot_fit") << g.dump();
  ASSERT_EQ(g["excluded_points"].size(), 1u);
  EXPECT_EQ(g["excluded_points"][0]["job_id"], points[30].job_id);
  EXPECT_EQ(g["excluded_points"][0]["reason"], "storage_modulus is not positive");
  EXPECT_NEAR(g["beta_prime"]["value"].get<double>(), 1.0, 0.03);
}

TEST(FitGroups, AllNonPositiveCannotBeFitted) {
  std::vector<ModulusPoint> points = Generate(Sweep(1.0), 1);
  for (auto& p : points) p.loss_modulus = 0;
  ExpectCannotFit(FitOne(points), "no point has positive");
}

TEST(FitGroups, PlateauOnlyDataDoNotDetermineBeta) {
  Synthetic s = Sweep(1.0);
  s.gamma0_from = 1e-9;  // every amplitude far below the bending point
  s.gamma0_to = 1e-7;
  s.g0 = 1.0;  // and G'' flat as well
  s.rise = 1e-9;
  const json g = FitOne(Generate(s, 1));
  ExpectCannotFit(g, "do not determine the exponent");
  // Curves that agree but have no slope: the hint is the missing amplitudes, not disagreement.
  EXPECT_NE(g["reason"].get<std::string>().find("no amplitude past the bending point"),
            std::string::npos)
      << g["reason"];
}

// A flat G'' (never 3x its plateau) leaves beta'' without a window; beta' and G'_res do not
// depend on it and are still fitted and reported, each with its own status.
TEST(FitGroups, EachQuantityIsFittedOnItsOwn) {
  Synthetic s = Sweep(1.0);
  s.g0 = 1.0;
  s.rise = 1e-9;
  FitOptions o;
  o.bootstrap_replicas = 0;
  const json g = FitOne(Generate(s, 1), o);
  EXPECT_EQ(g["status"], "cannot_fit");
  EXPECT_NE(g["reason"].get<std::string>().find("beta''"), std::string::npos) << g["reason"];
  EXPECT_EQ(g["beta_double_prime"]["status"], "cannot_fit");
  EXPECT_TRUE(g["beta_double_prime"]["value"].is_null());
  EXPECT_EQ(g["beta_prime"]["status"], "final");
  EXPECT_NEAR(Num(g["beta_prime"]["value"]), 1.0, 0.05);
  EXPECT_EQ(g["g_res"]["status"], "final");
  EXPECT_TRUE(g["g_res"]["offset"]["value"].is_number());
  const std::string text = FormatFitTable(json::array({g}));
  EXPECT_NE(text.find("beta'  = 0.99"), std::string::npos) << text;
  EXPECT_NE(text.find("beta'' = n/a (cannot be fitted: fewer than two pressures"),
            std::string::npos)
      << text;
  EXPECT_NE(text.find("G'_mu  = "), std::string::npos) << text;
}

TEST(FitGroups, JobIdsAreInNumericOrder) {
  std::vector<ModulusPoint> points = Generate(Sweep(1.0), 1);
  for (std::size_t k = 0; k < points.size(); ++k) points[k].job_id = std::to_string(k + 1);
  FitOptions o;
  o.bootstrap_replicas = 0;
  const json ids = FitOne(points, o)["job_ids"];
  ASSERT_EQ(ids.size(), points.size());
  // Integers in JSON, as every other id the API gives.
  for (std::size_t k = 0; k < ids.size(); ++k) EXPECT_EQ(ids[k], static_cast<std::int64_t>(k + 1));
}

TEST(FitGroups, MinimumOnTheEdgeOfBetaRangeCannotBeFitted) {
  FitOptions o;
  o.beta_min = 1.3;
  o.beta_max = 2.0;
  ExpectCannotFit(FitOne(Generate(Sweep(1.0), 1), o), "edge of beta_range");
}

TEST(FitGroups, PressureWithoutPlateauIsSkipped) {
  Synthetic s = Sweep(1.0);
  s.pressures = {1e-6, 1e-4, 1e-3};  // at 1e-6 the smallest gamma0/P is 2: no plateau
  s.gamma0_from = 2e-6;
  FitOptions o;
  o.bootstrap_replicas = 0;
  const json g = FitOne(Generate(s, 1), o);
  ASSERT_EQ(g["skipped_pressures"].size(), 1u);
  EXPECT_DOUBLE_EQ(Num(g["skipped_pressures"][0]["pressure_hat"]), 1e-6);
  EXPECT_EQ(g["g_res"]["plateaus"].size(), 2u);
}

// ---- CSV tables --------------------------------------------------------------------------------

std::string WriteTemp(const std::string& name, const std::string& text) {
  const std::string path = ::testing::TempDir() + "/" + name;
  std::ofstream(path) << text;
  return path;
}

void ExpectCsvError(const std::string& text, const std::string& part) {
  const auto r = ReadModuliCsv(WriteTemp("fit_bad.csv", text));
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find(part), std::string::npos) << r.status().message();
}

TEST(ReadModuliCsv, ReadsColumnsInAnyOrderAndFitsThem) {
  const auto r = ReadModuliCsv(std::string(GS_FIT_TEST_DATA) + "/synthetic_beta1.csv");
  ASSERT_TRUE(r.ok()) << r.status().message();
  ASSERT_EQ(r->size(), 60u);
  EXPECT_DOUBLE_EQ((*r)[0].gamma0_eff, 1e-6);
  EXPECT_DOUBLE_EQ((*r)[0].pressure_hat, 2e-4);
  EXPECT_EQ((*r)[0].N, 512);
  EXPECT_DOUBLE_EQ((*r)[0].assumed_relative_error, 0.05);
  EXPECT_DOUBLE_EQ((*r)[0].storage_modulus_err, 0.05 * (*r)[0].storage_modulus);
  const json g = FitOne(*r);
  EXPECT_EQ(g["status"], "final") << g["reason"];
  EXPECT_NEAR(Num(g["beta_prime"]["value"]), 1.0, 0.03);
  EXPECT_NEAR(Num(g["beta_double_prime"]["value"]), 1.0, 0.03);
  EXPECT_DOUBLE_EQ(Num(g["errors"]["assumed_relative_error"]), 0.05);
}

// A real quick campaign (mu = 1, N = 512, Omega_hat/2pi = 1e-3, 5 pressures 2e-4..5e-3, 14
// amplitudes gamma0/P = 0.01..300, 2 discarded + 3 averaged cycles, one packing per pressure).
// Its G'' plateau is set by Omega and the dashpots and does not collapse, its cycle-averaged
// errors are down to 1e-7 relative in the plateau, and one G' at the largest amplitude is
// negative: the fitting windows, the error floor and the exclusion list must still give finite
// exponents with honest (non-zero) errors. No agreement with the paper's values is asserted.
TEST(ReadModuliCsv, FitsTheRealQuickN512Table) {
  const auto r = ReadModuliCsv(std::string(GS_FIT_TEST_DATA) + "/quick_n512_real.csv");
  ASSERT_TRUE(r.ok()) << r.status().message();
  ASSERT_EQ(r->size(), 70u);
  const json g = FitOne(*r);
  ASSERT_EQ(g["status"], "final") << g["reason"];
  EXPECT_EQ(g["pressures"], 5);
  EXPECT_EQ(g["excluded_points"].size(), 1u);  // G' < 0 at P = 5e-3, gamma0/P = 300
  const json &bp = g["beta_prime"], &bpp = g["beta_double_prime"];
  const json &g_mu = g["g_res"]["offset"], &a = g["g_res"]["sqrt_coeff"];
  std::printf(
      "real N=512 table: beta' = %.4f +- %.4f (S_min %.2f, sys %.4f), "
      "beta'' = %.4f +- %.4f (S_min %.2f, sys %.4f), G'_mu = %.4f +- %.4f, a = %.3f +- %.3f\n",
      Num(bp["value"]), Num(bp["error"]), Num(bp["quality"]), Num(bp["systematic_error"]),
      Num(bpp["value"]), Num(bpp["error"]), Num(bpp["quality"]), Num(bpp["systematic_error"]),
      Num(g_mu["value"]), Num(g_mu["error"]), Num(a["value"]), Num(a["error"]));
  for (const json* x : {&bp, &bpp}) {
    EXPECT_TRUE(std::isfinite(Num((*x)["value"])));
    EXPECT_GT(Num((*x)["error"]), 0);
    EXPECT_TRUE(std::isfinite(Num((*x)["error"])));
    EXPECT_GT(Num((*x)["quality"]), 0);
  }
  // Both exponents near 1 (the collapse on gamma0 / P): this table gives beta' = 0.994 +- 0.010
  // and beta'' = 1.07 +- 0.12; the bands are about ten and three of those errors, so that a fit
  // stuck at the edge of the beta range (0.5 or 2), or an error bar grown tenfold, fails.
  EXPECT_NEAR(Num(bp["value"]), 1.0, 0.1);
  EXPECT_LT(Num(bp["error"]), 0.05);
  EXPECT_NEAR(Num(bpp["value"]), 1.0, 0.35);
  EXPECT_LT(Num(bpp["error"]), 0.4);
  // S_min is about 1 for curves that collapse within their errors; 12.8 here, with errors at
  // their floor (amplitudes_at_floor below).
  EXPECT_LT(Num(bp["quality"]), 30);
  // G'_mu is the P -> 0 intercept of plateaus that lie between 0.248 and 0.321 here; the band is
  // the paper's 0.26 widened to +-0.08 for N = 512 (finite size), Omega_hat/2pi = 1e-3 and three
  // cycles; it rejects a negative intercept or one above the lowest plateaus.
  EXPECT_GT(Num(g_mu["value"]), 0.18);
  EXPECT_LT(Num(g_mu["value"]), 0.34);
  EXPECT_GT(Num(g_mu["error"]), 0);
  EXPECT_GT(Num(g["errors"]["amplitudes_at_floor"]), 0);
}

// A real table where beta'' is not determined for the other reason: one packing of 512 grains
// per pressure at Omega_hat/2pi = 1e-4 (3 + 3 cycles), whose G'' curves differ between pressures
// by more than their errors (the peak height over G'_res grows about 1.5x over the pressures)
// whatever beta is. The reason must say that, not suggest that amplitudes are missing.
TEST(ReadModuliCsv, DisagreeingPressuresAreNamedAsTheReasonBetaIsUndetermined) {
  const auto r = ReadModuliCsv(std::string(GS_FIT_TEST_DATA) + "/omega1e-4_n512_seed2_real.csv");
  ASSERT_TRUE(r.ok()) << r.status().message();
  ASSERT_EQ(r->size(), 70u);
  const json g = FitOne(*r);
  const json& bpp = g["beta_double_prime"];
  ASSERT_EQ(bpp["status"], "cannot_fit") << g.dump();
  const std::string why = bpp["reason"].get<std::string>();
  EXPECT_NE(why.find("disagree by more than their errors"), std::string::npos) << why;
  EXPECT_EQ(why.find("no amplitude past"), std::string::npos) << why;
  EXPECT_EQ(g["beta_prime"]["status"], "final") << g["beta_prime"];
  EXPECT_NEAR(Num(g["beta_prime"]["value"]), 1.0, 0.05);
}

TEST(ReadModuliCsv, BadCellNamesLineAndColumn) {
  const auto r = ReadModuliCsv(std::string(GS_FIT_TEST_DATA) + "/bad_cell.csv");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("line 4, column 3 (storage_modulus)"), std::string::npos)
      << r.status().message();
  EXPECT_NE(r.status().message().find("'abc' is not a number"), std::string::npos);
}

TEST(ReadModuliCsv, RejectsMalformedTables) {
  ExpectCsvError("pressure_hat,gamma0_eff,storage_modulus\n1e-3,1e-4,0.3\n",
                 "missing required column 'loss_modulus'");
  ExpectCsvError("pressure_hat,gamma0_eff,storage_modulus,loss_modulus,colour\n",
                 "line 1, column 5 (colour): unknown column");
  ExpectCsvError("pressure_hat,gamma0_eff,storage_modulus,loss_modulus,gamma0_eff\n",
                 "column given twice");
  ExpectCsvError("pressure_hat,gamma0_eff,storage_modulus,loss_modulus\n1e-3,1e-4,0.3\n",
                 "line 2: 3 cells, the header has 4 columns");
  ExpectCsvError("pressure_hat,gamma0_eff,storage_modulus,loss_modulus\n1e-3,,0.3,0.01\n",
                 "line 2, column 2 (gamma0_eff): empty cell");
  ExpectCsvError("pressure_hat,gamma0_eff,storage_modulus,loss_modulus,N\n1e-3,1e-4,0.3,0.01,5.5\n",
                 "column 5 (N): must be a non-negative integer");
  ExpectCsvError("pressure_hat,gamma0_eff,storage_modulus,loss_modulus\n", "no data rows");
  ExpectCsvError("", "no header line");
}

TEST(ReadModuliCsv, ReadsErrorsAndOptionalColumns) {
  const auto r = ReadModuliCsv(WriteTemp(
      "fit_good.csv",
      "# comment\n\nloss_modulus_err,job_id,loss_modulus,storage_modulus,gamma0_eff,pressure_hat,"
      "storage_modulus_err,seed,mu,omega_hat_over_2pi\r\n"
      "0.001,j1,0.01,0.3,1e-4,1e-3,0.02,7,0.1,1e-3\r\n"
      ",j2,0.02,0.3,2e-4,1e-3,0.02,7,0.1,1e-3\r\n"));
  ASSERT_TRUE(r.ok()) << r.status().message();
  ASSERT_EQ(r->size(), 2u);
  EXPECT_EQ((*r)[0].job_id, "j1");
  EXPECT_EQ((*r)[0].seed, 7u);
  EXPECT_DOUBLE_EQ((*r)[0].mu, 0.1);
  EXPECT_DOUBLE_EQ((*r)[0].loss_modulus_err, 0.001);
  EXPECT_TRUE(std::isnan((*r)[0].assumed_relative_error));
  EXPECT_DOUBLE_EQ((*r)[1].loss_modulus_err, 0.05 * 0.02);  // empty cell: assumed
  EXPECT_DOUBLE_EQ((*r)[1].assumed_relative_error, 0.05);
}

TEST(ReadModuliCsv, ColumnsATableDoesNotHaveAreUnknownNotDefaults) {
  std::string text = "pressure_hat,gamma0_eff,storage_modulus,loss_modulus\n";
  for (const ModulusPoint& m : Generate(Sweep(1.0), 1)) {
    text += std::to_string(m.pressure_hat) + "," + std::to_string(m.gamma0_eff) + "," +
            std::to_string(m.storage_modulus) + "," + std::to_string(m.loss_modulus) + "\n";
  }
  const auto r = ReadModuliCsv(WriteTemp("fit_no_keys.csv", text));
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_TRUE(std::isnan((*r)[0].mu));
  EXPECT_TRUE(std::isnan((*r)[0].omega_hat_over_2pi));
  EXPECT_EQ((*r)[0].N, 0);
  FitOptions o;
  o.bootstrap_replicas = 0;
  const json groups = FitGroups(*r, o);
  ASSERT_EQ(groups.size(), 1u);
  EXPECT_TRUE(groups[0]["mu"].is_null());
  EXPECT_TRUE(groups[0]["N"].is_null());
  EXPECT_NE(groups[0]["status"], "cannot_fit") << groups[0]["reason"];
  const std::string table = FormatFitTable(groups);
  EXPECT_NE(table.find("mu=unknown Omega/2pi=unknown N=unknown"), std::string::npos) << table;
}

TEST(ReadModuliCsv, MissingFileIsNotFound) {
  const auto r = ReadModuliCsv("/nonexistent/table.csv");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), base::StatusCode::kNotFound);
}

// ---- the text table ----------------------------------------------------------------------------

TEST(FormatFitTable, ShowsValuesBesideThePapers) {
  Synthetic one = Sweep(1.0);
  one.pressures = {1e-3};
  one.mu = 0.5;
  std::vector<ModulusPoint> points = Generate(Sweep(1.0), 1);
  const std::vector<ModulusPoint> bad = Generate(one, 2);
  points.insert(points.end(), bad.begin(), bad.end());
  FitOptions o;
  o.bootstrap_replicas = 0;
  const std::string text = FormatFitTable(FitGroups(points, o));
  for (const char* part : {"beta'  = ", "paper: 1.00 ± 0.03", "paper: 1.05 ± 0.01", "G'_mu  = 0.2",
                           "paper: 0.26 ± 0.01", "paper: 1.49 ± 0.12", "mu=0.5", "cannot_fit",
                           "only one usable pressure", "S_min ="}) {
    EXPECT_NE(text.find(part), std::string::npos) << part << "\n" << text;
  }
  EXPECT_EQ(FormatFitTable(json::array()), "no fit groups\n");
  EXPECT_NE(text.find("S_min: collapse quality"), std::string::npos) << text;  // the legend
}

TEST(FormatFitTable, TheExplanationCoversEveryColumnOfTheTable) {
  const std::string text = ExplainFitTable();
  for (const char* part : {"G'_res", "beta'", "beta''", "S_min", "sys", "jackknife", "status"}) {
    EXPECT_NE(text.find(part), std::string::npos) << part;
  }
}

}  // namespace
}  // namespace gs::fit
