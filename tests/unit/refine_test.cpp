// Adaptive amplitudes and packings (fit/refine.h) on synthetic master curves: the proposals stay
// inside the fitting windows and between existing amplitudes, a coarse grid refined by them is as
// good as a uniform grid of the same cost, and where a packing term makes the pressures disagree
// beyond the points' errors the rule asks for packings.
#include "fit/refine.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <map>
#include <utility>

#include "base/rng.h"
#include "fit_synthetic.h"

namespace gs::fit {
namespace {

using testing::Synthetic;

// Runs a "job": the point of packing (seed, p), each packing drawn once (fit_synthetic.h).
struct Lab {
  explicit Lab(const Synthetic& synthetic, std::uint64_t rng)
      : s(synthetic), gauss(rng), packings(rng + 1) {}
  ModulusPoint Measure(double p, double gamma0, std::uint64_t seed = 1) {
    auto [it, fresh] = drawn.try_emplace({seed, p});
    if (fresh) it->second = testing::DrawPacking(s, packings);
    const testing::Packing& k = it->second;
    const double g_res = (s.g_mu + s.a * std::sqrt(p)) * k.scale;
    const double x = gamma0 / std::pow(p, s.beta);
    ModulusPoint m;
    m.mu = s.mu;
    m.omega_hat_over_2pi = s.omega_hat_over_2pi;
    m.N = s.N;
    m.seed = seed;
    m.pressure_hat = p;
    m.gamma0_eff = gamma0;
    m.storage_modulus = g_res * testing::StorageMaster(k.bend, x) * std::exp(s.noise * gauss());
    m.loss_modulus = g_res * testing::LossMaster(s, k.peak, x) * std::exp(s.noise * gauss());
    m.storage_modulus_err = s.noise * m.storage_modulus;
    m.loss_modulus_err = s.noise * m.loss_modulus;
    char id[64];
    std::snprintf(id, sizeof id, "p%g-g%.6g-s%llu", p, gamma0,
                  static_cast<unsigned long long>(seed));
    m.job_id = id;
    return m;
  }
  // A grid of `amplitudes` a pressure over the synthetic range, `seeds` packings each.
  std::vector<ModulusPoint> Grid(int amplitudes, int seeds = 1) {
    std::vector<ModulusPoint> out;
    for (int seed = 1; seed <= seeds; ++seed) {
      for (double p : s.pressures) {
        for (int i = 0; i < amplitudes; ++i) {
          const double g = s.gamma0_from * std::pow(s.gamma0_to / s.gamma0_from,
                                                    static_cast<double>(i) / (amplitudes - 1));
          out.push_back(Measure(p, g, static_cast<std::uint64_t>(seed)));
        }
      }
    }
    return out;
  }
  Synthetic s;
  base::Normal gauss, packings;
  std::map<std::pair<std::uint64_t, double>, testing::Packing> drawn;
};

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
  Lab lab(s, 7);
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
      EXPECT_FALSE(a.packing) << "noise-limited points ask for no packing: " << a.reason;
      points.push_back(lab.Measure(a.pressure_hat, a.gamma0_eff, a.packing ? a.seed : 1));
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

// A sweep whose packings differ (3% on the moduli, the bending point and the peak) under cycle
// errors of 0.3%: one packing a point, the pressures disagree beyond the points' errors, and the
// gaps ask for packings: a new seed at an existing amplitude of the gap, one job each.
Synthetic PackingLimited() {
  Synthetic s;
  s.amplitudes = 10;
  s.noise = 0.003;
  s.packing = 0.03;
  return s;
}

TEST(Refine, PressuresThatDisagreeBeyondTheirErrorsAskForPackings) {
  Lab lab(PackingLimited(), 21);
  const std::vector<ModulusPoint> points = lab.Grid(10);
  const nlohmann::json group = FitOne(points);
  RefineOptions o;
  o.target_beta_prime = o.target_beta_double_prime = 1e-4;
  o.batch = 100;
  const RefinePlan plan = ProposeAmplitudes(points, group, o, 1000);
  ASSERT_FALSE(plan.done) << plan.why_done;
  int packings = 0;
  for (const ProposedAmplitude& a : plan.add) {
    SCOPED_TRACE(a.reason);
    if (!a.packing) continue;
    ++packings;
    EXPECT_EQ(a.seed, 2u);
    EXPECT_GT(a.residual, o.packing_residual);
    EXPECT_NE(a.reason.find("a packing (seed 2"), std::string::npos);
    bool existing = false;
    for (const ModulusPoint& m : points) {
      existing |= m.pressure_hat == a.pressure_hat && m.gamma0_eff == a.gamma0_eff;
    }
    EXPECT_TRUE(existing) << "a packing goes to an amplitude that has been measured";
  }
  std::printf("%d of %zu proposals are packings\n", packings, plan.add.size());
  EXPECT_GE(packings, 3);
  for (std::size_t i = 0; i < plan.add.size(); ++i) {
    for (std::size_t j = 0; j < i; ++j) {
      EXPECT_FALSE(plan.add[i].pressure_hat == plan.add[j].pressure_hat &&
                   plan.add[i].gamma0_eff == plan.add[j].gamma0_eff &&
                   plan.add[i].packing == plan.add[j].packing)
          << "one proposal a point: " << plan.add[i].reason;
    }
  }
  // Without the packing rule the same gaps would be split.
  o.packing_residual = INFINITY;
  for (const ProposedAmplitude& a : ProposeAmplitudes(points, group, o, 1000).add) {
    EXPECT_FALSE(a.packing) << a.reason;
  }
}

// The budget counts jobs: an amplitude costs one per seed of the spec, a packing one.
TEST(Refine, TheBudgetCountsJobsAPackingOneAnAmplitudeOnePerSeed) {
  Lab lab(PackingLimited(), 21);
  const std::vector<ModulusPoint> points = lab.Grid(10);
  const nlohmann::json group = FitOne(points);
  RefineOptions o;
  o.target_beta_prime = o.target_beta_double_prime = 1e-4;
  o.batch = 100;
  o.jobs_per_amplitude = 4;
  const RefinePlan all = ProposeAmplitudes(points, group, o, 1000);
  int cost = 0;
  bool any_amplitude = false;
  for (const ProposedAmplitude& a : all.add) {
    cost += a.packing ? 1 : 4;
    any_amplitude |= !a.packing;
  }
  ASSERT_TRUE(any_amplitude);
  const RefinePlan three = ProposeAmplitudes(points, group, o, 3);
  ASSERT_FALSE(three.done) << three.why_done;
  EXPECT_LE(three.add.size(), 3u);
  for (const ProposedAmplitude& a : three.add) EXPECT_TRUE(a.packing) << a.reason;
  const RefinePlan capped = ProposeAmplitudes(points, group, o, cost - 1);
  int capped_cost = 0;
  for (const ProposedAmplitude& a : capped.add) capped_cost += a.packing ? 1 : 4;
  EXPECT_LE(capped_cost, cost - 1);
  // Only amplitudes asked for, and less budget than one costs: spent.
  const std::vector<ModulusPoint> quiet = testing::Generate(SevenAmplitudes(), 11);
  const RefinePlan none = ProposeAmplitudes(quiet, FitOne(quiet), o, 3);
  EXPECT_TRUE(none.done);
  EXPECT_EQ(none.why_done, "budget spent");
}

// A point that has its max_packings is split around instead, and a second packing at a point
// takes the next seed.
TEST(Refine, APointAtItsMaxPackingsIsNotAskedForMore) {
  Lab lab(PackingLimited(), 21);
  std::vector<ModulusPoint> points = lab.Grid(10);
  RefineOptions o;
  o.target_beta_prime = o.target_beta_double_prime = 1e-4;
  o.batch = 100;
  o.max_packings = 1;
  for (const ProposedAmplitude& a : ProposeAmplitudes(points, FitOne(points), o, 1000).add) {
    EXPECT_FALSE(a.packing) << a.reason;
  }
  o.max_packings = 8;
  const RefinePlan first = ProposeAmplitudes(points, FitOne(points), o, 1000);
  for (const ProposedAmplitude& a : first.add) {
    if (a.packing) points.push_back(lab.Measure(a.pressure_hat, a.gamma0_eff, a.seed));
  }
  for (const ProposedAmplitude& a : ProposeAmplitudes(points, FitOne(points), o, 1000).add) {
    if (!a.packing) continue;
    std::uint64_t expected = 2;
    for (const ProposedAmplitude& b : first.add) {
      if (b.packing && b.pressure_hat == a.pressure_hat && b.gamma0_eff == a.gamma0_eff) {
        expected = 3;
      }
    }
    EXPECT_EQ(a.seed, expected) << a.reason;
  }
}

// Refinement of a packing-limited sweep, with and without the packing rule, against a uniform
// grid of the same cost (every point with two packings): the errors reached and whether they
// hold the true beta (header: what was measured).
TEST(Refine, PackingsWhereThePressuresDisagreeAgainstAUniformGrid) {
  const Synthetic s = PackingLimited();
  struct Outcome {
    double error_prime = 0, error_double = 0, dev_prime = 0, dev_double = 0;
  };
  auto refine = [&](double packing_residual, std::uint64_t rng, int total) {
    Lab lab(s, rng);
    std::vector<ModulusPoint> points = lab.Grid(10);
    RefineOptions o;
    o.target_beta_prime = o.target_beta_double_prime = 1e-4;
    o.batch = 10;
    o.packing_residual = packing_residual;
    nlohmann::json fit = FitOne(points);
    for (int round = 0; round < 100; ++round) {
      const int budget = total - static_cast<int>(points.size());
      const RefinePlan plan = ProposeAmplitudes(points, fit, o, budget);
      if (plan.done) break;
      for (const ProposedAmplitude& a : plan.add) {
        points.push_back(lab.Measure(a.pressure_hat, a.gamma0_eff, a.packing ? a.seed : 1));
      }
      fit = FitOne(points);
    }
    return Outcome{ErrorOf(fit, "beta_prime"), ErrorOf(fit, "beta_double_prime"),
                   std::abs(fit["beta_prime"]["value"].get<double>() - s.beta),
                   std::abs(fit["beta_double_prime"]["value"].get<double>() - s.beta)};
  };
  const int total = 2 * 10 * static_cast<int>(s.pressures.size());
  Outcome with{}, without{}, uniform{};
  int covered_with = 0, covered_without = 0, covered_uniform = 0;
  const int realisations = 6;
  auto add = [](Outcome& sum, const Outcome& o, int& covered) {
    sum.error_prime += o.error_prime;
    sum.error_double += o.error_double;
    sum.dev_prime += o.dev_prime * o.dev_prime;
    sum.dev_double += o.dev_double * o.dev_double;
    covered += (o.dev_prime <= o.error_prime) + (o.dev_double <= o.error_double);
  };
  for (int r = 0; r < realisations; ++r) {
    add(with, refine(4.0, 300 + r, total), covered_with);
    add(without, refine(INFINITY, 300 + r, total), covered_without);
    Lab lab(s, 300 + r);
    const nlohmann::json u = FitOne(lab.Grid(10, 2));
    add(uniform,
        Outcome{ErrorOf(u, "beta_prime"), ErrorOf(u, "beta_double_prime"),
                std::abs(u["beta_prime"]["value"].get<double>() - s.beta),
                std::abs(u["beta_double_prime"]["value"].get<double>() - s.beta)},
        covered_uniform);
  }
  auto print = [&](const char* name, const Outcome& o, int covered) {
    std::printf("%-28s mean error %.4f %.4f, rms deviation %.4f %.4f, covered %d of %d\n", name,
                o.error_prime / realisations, o.error_double / realisations,
                std::sqrt(o.dev_prime / realisations), std::sqrt(o.dev_double / realisations),
                covered, 2 * realisations);
  };
  print("refined, with packings", with, covered_with);
  print("refined, amplitudes only", without, covered_without);
  print("uniform, 2 packings a point", uniform, covered_uniform);
  // Fixed seeds: what was measured, with the errors still honest.
  EXPECT_LE(std::max(with.dev_prime, with.dev_double),
            std::max(without.dev_prime, without.dev_double));
  EXPECT_GE(covered_with, realisations);
}

}  // namespace
}  // namespace gs::fit
