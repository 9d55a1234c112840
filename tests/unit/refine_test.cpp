// Adaptive amplitudes (fit/refine.h) on synthetic master curves: the proposals stay inside the
// fitting windows and between existing amplitudes, and a coarse grid refined by them is as good
// as a uniform grid of the same cost.
#include "fit/refine.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "base/rng.h"
#include "fit_synthetic.h"

namespace gs::fit {
namespace {

using testing::Synthetic;

ModulusPoint Measure(const Synthetic& s, double p, double gamma0, base::Normal& gauss) {
  const double g_res = s.g_mu + s.a * std::sqrt(p);
  const double x = gamma0 / std::pow(p, s.beta);
  ModulusPoint m;
  m.mu = s.mu;
  m.omega_hat_over_2pi = s.omega_hat_over_2pi;
  m.N = s.N;
  m.seed = 1;
  m.pressure_hat = p;
  m.gamma0_eff = gamma0;
  m.storage_modulus = g_res * testing::StorageMaster(s, x) * std::exp(s.noise * gauss());
  m.loss_modulus = g_res * testing::LossMaster(s, x) * std::exp(s.noise * gauss());
  m.storage_modulus_err = s.noise * m.storage_modulus;
  m.loss_modulus_err = s.noise * m.loss_modulus;
  char id[64];
  std::snprintf(id, sizeof id, "p%g-g%.6g", p, gamma0);
  m.job_id = id;
  return m;
}

nlohmann::json FitOne(const std::vector<ModulusPoint>& points) {
  const nlohmann::json groups = FitGroups(points, FitOptions{});
  EXPECT_EQ(groups.size(), 1u);
  return groups.at(0);
}

// The coarse grid of the proposal tests: 7 amplitudes a pressure.
Synthetic SevenAmplitudes() {
  Synthetic s;
  s.amplitudes = 7;
  return s;
}

double ErrorOf(const nlohmann::json& g, const char* key) {
  const nlohmann::json& e = g[key]["error"];
  return e.is_number() ? e.get<double>() : INFINITY;
}

TEST(Refine, DoneWhenBothExponentsReachTheTarget) {
  const nlohmann::json group = {{"beta_prime", {{"value", 1.0}, {"error", 0.01}}},
                                {"beta_double_prime", {{"value", 1.05}, {"error", 0.015}}}};
  RefineOptions o;
  o.target_beta_prime = o.target_beta_double_prime = 0.02;
  const RefinePlan plan = ProposeAmplitudes({}, group, o, 10);
  EXPECT_TRUE(plan.done);
  EXPECT_EQ(plan.why_done, "target reached");
  EXPECT_TRUE(plan.add.empty());
  o.target_beta_prime = o.target_beta_double_prime = 0.012;
  const RefinePlan more = ProposeAmplitudes({}, group, o, 0);
  EXPECT_TRUE(more.done);
  EXPECT_EQ(more.why_done, "budget spent");
  // Each exponent against its own target: beta'' at 0.015 misses 0.012, beta' at 0.01 does not.
  o.target_beta_prime = 0.05;
  o.target_beta_double_prime = 0.015;
  EXPECT_EQ(ProposeAmplitudes({}, group, o, 10).why_done, "target reached");
  o.target_beta_double_prime = 0.012;
  EXPECT_FALSE(ProposeAmplitudes({}, group, o, 0).why_done == "target reached");
}

// With one exponent at its target only the other asks for amplitudes.
TEST(Refine, AnExponentAtItsTargetAsksForNothing) {
  const Synthetic s = SevenAmplitudes();
  const std::vector<ModulusPoint> coarse = testing::Generate(s, 11);
  const nlohmann::json group = FitOne(coarse);
  RefineOptions o;
  o.target_beta_prime = 1.0;
  o.target_beta_double_prime = 1e-4;
  const RefinePlan plan = ProposeAmplitudes(coarse, group, o, 100);
  ASSERT_FALSE(plan.done) << plan.why_done;
  ASSERT_FALSE(plan.add.empty());
  for (const ProposedAmplitude& a : plan.add)
    EXPECT_EQ(a.exponent, "beta_double_prime") << a.reason;
  o.target_beta_prime = 1e-4;
  o.target_beta_double_prime = 1.0;
  const RefinePlan other = ProposeAmplitudes(coarse, group, o, 100);
  ASSERT_FALSE(other.add.empty());
  for (const ProposedAmplitude& a : other.add) EXPECT_EQ(a.exponent, "beta_prime") << a.reason;
}

TEST(Refine, ProposalsLieInsideTheWindowsBetweenAmplitudesAndRepeat) {
  const Synthetic s = SevenAmplitudes();
  const std::vector<ModulusPoint> coarse = testing::Generate(s, 11);
  const nlohmann::json group = FitOne(coarse);
  RefineOptions o;
  o.target_beta_prime = o.target_beta_double_prime = 1e-4;  // unreachable: both want points
  const RefinePlan plan = ProposeAmplitudes(coarse, group, o, 100);
  ASSERT_FALSE(plan.done) << plan.why_done;
  ASSERT_EQ(plan.add.size(), s.pressures.size());  // batch 0: one per pressure
  for (const ProposedAmplitude& a : plan.add) {
    SCOPED_TRACE(a.reason);
    double below = 0, above = INFINITY;
    for (const ModulusPoint& m : coarse) {
      if (m.pressure_hat != a.pressure_hat) continue;
      EXPECT_GT(std::abs(std::log(m.gamma0_eff / a.gamma0_eff)), 0.05);
      if (m.gamma0_eff < a.gamma0_eff) below = std::max(below, m.gamma0_eff);
      if (m.gamma0_eff > a.gamma0_eff) above = std::min(above, m.gamma0_eff);
    }
    ASSERT_GT(below, 0);
    ASSERT_LT(above, INFINITY);
    EXPECT_NEAR(a.gamma0_eff, std::sqrt(below * above), 1e-12 * a.gamma0_eff);
    const double x_hi = above / std::pow(a.pressure_hat, s.beta);
    if (a.exponent == "beta_prime") {
      EXPECT_LE(testing::StorageMaster(s, x_hi), 0.95 * std::exp(3 * s.noise));
    } else {
      EXPECT_EQ(a.exponent, "beta_double_prime");
    }
    EXPECT_NE(a.reason.find(a.exponent), std::string::npos);
    EXPECT_GT(a.score, 0);
  }
  const RefinePlan again = ProposeAmplitudes(coarse, group, o, 100);
  ASSERT_EQ(again.add.size(), plan.add.size());
  for (std::size_t k = 0; k < plan.add.size(); ++k) {
    EXPECT_EQ(again.add[k].gamma0_eff, plan.add[k].gamma0_eff);
    EXPECT_EQ(again.add[k].reason, plan.add[k].reason);
  }
  const RefinePlan capped = ProposeAmplitudes(coarse, group, o, 2);
  EXPECT_EQ(capped.add.size(), 2u);
}

// A coarse grid (5 amplitudes a pressure) refined to 60% of the dense grid's points (16 a
// pressure), against the dense grid and against a uniform grid of about the same cost (10 a
// pressure). Noise-limited points: the refined grid matches the uniform one, and does not
// reach the dense one's errors (header: what was measured).
TEST(Refine, RefinedGridIsAsGoodAsAUniformGridOfTheSameCost) {
  Synthetic s;
  const std::vector<ModulusPoint> dense = testing::Generate(s, 5);
  const nlohmann::json dense_fit = FitOne(dense);
  Synthetic u = s;
  u.amplitudes = 10;
  const nlohmann::json uniform_fit = FitOne(testing::Generate(u, 8));
  const double uniform_error =
      std::max(ErrorOf(uniform_fit, "beta_prime"), ErrorOf(uniform_fit, "beta_double_prime"));
  const int budget_total = static_cast<int>(0.6 * static_cast<double>(dense.size()));

  Synthetic c = s;
  c.amplitudes = 5;
  std::vector<ModulusPoint> points = testing::Generate(c, 6);
  base::Normal gauss(7);
  RefineOptions o;
  o.target_beta_prime = o.target_beta_double_prime = 0.5 * uniform_error;  // out of reach
  nlohmann::json fit = FitOne(points);
  int rounds = 0;
  for (;;) {
    const int budget = budget_total - static_cast<int>(points.size());
    const RefinePlan plan = ProposeAmplitudes(points, fit, o, budget);
    if (plan.done) {
      EXPECT_EQ(plan.why_done, "budget spent");
      break;
    }
    for (const ProposedAmplitude& a : plan.add) {
      points.push_back(Measure(s, a.pressure_hat, a.gamma0_eff, gauss));
    }
    fit = FitOne(points);
    ASSERT_LT(++rounds, 50);
  }
  const double refined_error =
      std::max(ErrorOf(fit, "beta_prime"), ErrorOf(fit, "beta_double_prime"));
  std::printf(
      "dense %zu points: errors %.4f %.4f; uniform 50: %.4f %.4f; refined %zu in %d "
      "rounds: %.4f %.4f (beta' %.4f, beta'' %.4f)\n",
      dense.size(), ErrorOf(dense_fit, "beta_prime"), ErrorOf(dense_fit, "beta_double_prime"),
      ErrorOf(uniform_fit, "beta_prime"), ErrorOf(uniform_fit, "beta_double_prime"), points.size(),
      rounds, ErrorOf(fit, "beta_prime"), ErrorOf(fit, "beta_double_prime"),
      fit["beta_prime"]["value"].get<double>(), fit["beta_double_prime"]["value"].get<double>());
  EXPECT_EQ(points.size(), static_cast<std::size_t>(budget_total));
  EXPECT_LE(refined_error, 1.1 * uniform_error);
  EXPECT_NEAR(fit["beta_prime"]["value"].get<double>(), s.beta, 3 * ErrorOf(fit, "beta_prime"));
  EXPECT_NEAR(fit["beta_double_prime"]["value"].get<double>(), s.beta,
              3 * ErrorOf(fit, "beta_double_prime"));
}

}  // namespace
}  // namespace gs::fit
