// Longer physics checks: energy conservation, the wall stress identity, pressure balance.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "dem/protocol.h"
#include "dem/scenes.h"
#include "dem/world.h"

namespace dem {
namespace {

struct EnergyTrace {
  double amplitude = 0;  // std(E) / mean(E)
  double drift = 0;      // |fitted slope of E| * duration / mean(E)
};

EnergyTrace RunElastic(double dt, double duration) {
  ContactParams c;
  c.eta_n = c.eta_t = 0;
  c.mu = 0;
  auto base = MakePeriodicPacking(100, 0.90, 21, c, 0.05);
  EXPECT_TRUE(base.ok());
  auto ps = base->ParticlesById();
  for (int k = 0; k < static_cast<int>(ps.size()); ++k) {
    ps[k].vx = 0.002 * std::sin(1.3 * k + 0.2);
    ps[k].vy = 0.002 * std::cos(0.9 * k);
  }
  WorldParams p = base->params();
  p.dt = dt;
  auto w = World::Create(p, ps);
  // Let the hand-set velocities equilibrate first: the O(dt) offset of E(x_n, v_n) depends on
  // how energy is shared between springs and motion, which settles in a few hundred times.
  w->Step(static_cast<std::int64_t>(1000 / dt));
  const auto steps = static_cast<std::int64_t>(duration / dt);
  const std::int64_t every = steps / 2000;
  std::vector<double> e;
  for (std::int64_t s = 0; s < steps; s += every) {
    const Observables o = w->Measure();
    e.push_back(o.kinetic + 0.5 * o.vn);  // vn counts each pair twice
    w->Step(every);
  }
  EnergyTrace t;
  // Amplitude: the standard deviation of E over the run (robust, unlike a max over samples).
  double mean = 0, var = 0;
  for (double v : e) mean += v;
  mean /= static_cast<double>(e.size());
  for (double v : e) var += (v - mean) * (v - mean);
  const double e0 = mean;
  t.amplitude = std::sqrt(var / static_cast<double>(e.size())) / e0;
  // Drift: the least-squares slope of E over the run, times the run length.
  const double n = static_cast<double>(e.size());
  double st = 0, se = 0, stt = 0, ste = 0;
  for (std::size_t k = 0; k < e.size(); ++k) {
    const double tk = static_cast<double>(k);
    st += tk;
    se += e[k];
    stt += tk * tk;
    ste += tk * e[k];
  }
  const double slope = (n * ste - st * se) / (n * stt - st * st);
  t.drift = std::abs(slope) * n / e0;
  return t;
}

TEST(Energy, BoundedFirstOrderNoDrift) {
  // 1e5 steps at the production dt, the same span of time at dt/2 and dt/4. At dt = 0.05 the
  // stiffest modes of this dense packing have omega dt ~ 0.3, where the second-order term is
  // still visible (measured ratio 2.6); the first-order halving is checked below it.
  const double duration = 1e5 * 0.05;
  const EnergyTrace coarse = RunElastic(0.05, duration);
  const EnergyTrace fine = RunElastic(0.025, duration);
  const EnergyTrace finer = RunElastic(0.0125, duration);
  std::printf("energy std/mean: %.3g %.3g %.3g; drift: %.3g %.3g %.3g\n", coarse.amplitude,
              fine.amplitude, finer.amplitude, coarse.drift, fine.drift, finer.drift);
  EXPECT_LT(coarse.amplitude, 2e-3);
  for (const EnergyTrace* t : {&coarse, &fine, &finer}) {
    EXPECT_LT(t->drift, 0.25 * t->amplitude) << "no secular drift";
  }
  EXPECT_GT(coarse.amplitude / fine.amplitude, 1.7);
  const double ratio = fine.amplitude / finer.amplitude;
  EXPECT_GT(ratio, 1.7) << fine.amplitude << " vs " << finer.amplitude;
  EXPECT_LT(ratio, 2.3) << fine.amplitude << " vs " << finer.amplitude;
}

TEST(Walls, StressIdentityAndPressureBalance) {
  double l0 = 0;
  auto w = MakePreparedPacking(128, 2e-3, 3, &l0);
  ASSERT_TRUE(w.ok()) << w.status().ToString();
  const double p = 2e-3;
  // At rest after the compression, the walls feel P.
  const Observables rest = w->Measure();
  EXPECT_NEAR(rest.pw_top / p, 1.0, 1e-3);
  EXPECT_NEAR(rest.pw_bottom / p, 1.0, 1e-3);
  // Shear it with friction so every term of the identity is alive.
  w->SetFriction(1.0);
  Drive d;
  d.on = true;
  d.amplitude = 0.05 * l0 / 2;
  d.omega = 2 * M_PI * 1e-3;
  d.start_step = w->step_count();
  w->SetDrive(d);
  auto unobserved = World::Load(w->Save());
  ASSERT_TRUE(unobserved.ok());
  double worst = 0;
  for (int s = 0; s < 3000; ++s) {
    const auto before = w->ParticlesById();
    const double yc = 0.5 * (w->wall(0).y + w->wall(1).y);
    const double dt = w->params().dt;
    const Observables o = w->StepObserved();
    const auto after = w->ParticlesById();
    double sum = 0;
    for (std::size_t k = 0; k < before.size(); ++k) {
      sum += before[k].mass * (before[k].y - yc) * (after[k].vy - before[k].vy) / dt;
    }
    const double rhs = 0.5 * (o.pw_top + o.pw_bottom) + sum / (w->params().lx * o.ly);
    worst = std::max(worst, std::abs(-o.sigma_yy - rhs) / std::abs(o.sigma_yy));
  }
  EXPECT_LT(worst, 1e-9);
  // Observing a step does not change it: the same bits as 3000 plain steps.
  unobserved->Step(3000);
  EXPECT_EQ(unobserved->Save(), w->Save());
}

TEST(Preparation, ReachesFullSizeAndJamsUnderPressure) {
  JobParams job;
  job.N = 256;
  job.pressure_hat = 2e-3;
  auto p = Preparation::Start(job);
  ASSERT_TRUE(p.ok());
  EXPECT_EQ(p->increments_total(), 20);
  bool done = false;
  while (!done) ASSERT_TRUE(p->Advance(50000, &done).ok());
  const Observables o = p->world().Measure();
  EXPECT_GT(o.phi, 0.82);
  EXPECT_LT(o.phi, 0.9);
  EXPECT_GT(o.z, 3.0);
  EXPECT_NEAR(-0.5 * (o.sigma_xx + o.sigma_yy) / job.pressure_hat, 1.0, 0.1);
}

}  // namespace
}  // namespace dem
