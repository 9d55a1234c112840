// Longer physics checks: energy conservation, the wall stress identity, pressure balance.
#include <gtest/gtest.h>

#include <cmath>

#include "dem/protocol.h"
#include "dem/scenes.h"
#include "dem/world.h"

namespace dem {
namespace {

struct EnergyTrace {
  double amplitude = 0;   // max |E - E0| / E0
  double drift = 0;       // |mean(E) of last tenth - mean(E) of first tenth| / E0
};

EnergyTrace RunElastic(double dt, double duration) {
  ContactParams c;
  c.eta_n = c.eta_t = 0;
  c.mu = 0;
  auto base = MakePeriodicPacking(100, 0.86, 21, c, dt);
  EXPECT_TRUE(base.ok());
  auto ps = base->ParticlesById();
  for (int k = 0; k < static_cast<int>(ps.size()); ++k) {
    ps[k].vx = 0.02 * std::sin(1.3 * k + 0.2);
    ps[k].vy = 0.02 * std::cos(0.9 * k);
  }
  WorldParams p = base->params();
  p.dt = dt;
  auto w = World::Create(p, ps);
  const auto steps = static_cast<std::int64_t>(duration / dt);
  const std::int64_t every = steps / 2000;
  std::vector<double> e;
  for (std::int64_t s = 0; s < steps; s += every) {
    const Observables o = w->Measure();
    e.push_back(o.kinetic + 0.5 * o.vn);  // vn counts each pair twice
    w->Step(every);
  }
  EnergyTrace t;
  const double e0 = e[0];
  for (double v : e) t.amplitude = std::max(t.amplitude, std::abs(v - e0) / e0);
  const std::size_t tenth = e.size() / 10;
  double first = 0, last = 0;
  for (std::size_t k = 0; k < tenth; ++k) {
    first += e[k];
    last += e[e.size() - 1 - k];
  }
  t.drift = std::abs(last - first) / tenth / e0;
  return t;
}

TEST(Energy, BoundedFirstOrderNoDrift) {
  const double duration = 1e5 * 0.05;  // 1e5 steps at dt = 0.05
  const EnergyTrace coarse = RunElastic(0.05, duration);
  const EnergyTrace fine = RunElastic(0.025, duration);
  EXPECT_LT(coarse.amplitude, 0.05);
  EXPECT_LT(coarse.drift, 0.25 * coarse.amplitude) << "no secular drift";
  EXPECT_LT(fine.drift, 0.25 * fine.amplitude);
  const double ratio = coarse.amplitude / fine.amplitude;
  EXPECT_GT(ratio, 1.6) << coarse.amplitude << " vs " << fine.amplitude;
  EXPECT_LT(ratio, 2.5) << coarse.amplitude << " vs " << fine.amplitude;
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
