// The slow energy gain of the tangential spring under symplectic Euler (docs/model.md):
// a stuck, dashpot-free crystal gains energy at a rate that scales as dt^2.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <vector>

#include "dem/world.h"

namespace dem {
namespace {

// A hexagonal crystal of 16 unit disks, 3% compressed, periodic, mu = 1 (every contact stays
// stuck), no dashpots; small random velocities and spins without net momentum.
World StuckCrystal(double dt) {
  const int nx = 4, ny = 4;
  const double a = 0.97, h = a * std::sqrt(3.0) / 2;
  WorldParams p;
  p.dt = dt;
  p.contact.mu = 1;
  p.contact.eta_n = p.contact.eta_t = 0;
  p.periodic_x = p.periodic_y = true;
  p.lx = nx * a;
  p.ly = ny * h;
  std::vector<Particle> ps;
  std::uint64_t state = 7;
  auto uniform = [&] {  // a fixed LCG: the scene must not depend on a library's generator
    state = state * 6364136223846793005ull + 1442695040888963407ull;
    return static_cast<double>(state >> 11) / 9007199254740992.0 - 0.5;
  };
  double mvx = 0, mvy = 0;
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      Particle q;
      q.radius = 0.5;
      q.mass = 1;
      q.x = (i + 0.5 * (j % 2)) * a;
      q.y = j * h;
      q.vx = 2e-2 * uniform();
      q.vy = 2e-2 * uniform();
      q.omega = 4e-2 * uniform();
      mvx += q.vx;
      mvy += q.vy;
      ps.push_back(q);
    }
  }
  for (Particle& q : ps) {
    q.vx -= mvx / static_cast<double>(ps.size());
    q.vy -= mvy / static_cast<double>(ps.size());
  }
  auto w = World::Create(p, ps);
  EXPECT_TRUE(w.ok()) << w.status().ToString();
  return std::move(*w);
}

// Kinetic + normal + tangential spring energy; Observables::vn counts each pair twice.
double Energy(const Observables& o) {
  return o.kinetic + 0.5 * o.vn + o.vt;
}

// Relative energy gain between the mean over the first and the last window of a run of
// duration t, and the largest ratio |f_t| / (mu |f_n|) seen (stuck: well below 1).
double RelativeGain(double dt, double t) {
  World w = StuckCrystal(dt);
  const auto steps = static_cast<std::int64_t>(std::lround(t / dt));
  const std::int64_t window = steps / 10;
  double first = 0, last = 0;
  for (std::int64_t s = 0; s < steps; ++s) {
    const double e = Energy(w.StepObserved());
    if (s < window) first += e;
    if (s >= steps - window) last += e;
  }
  EXPECT_TRUE(w.CheckHealth().ok());
  for (const ContactRecord& c : w.Contacts()) {
    EXPECT_LT(std::abs(c.f_t), 0.9 * std::abs(c.f_n)) << "a contact slipped";
  }
  return (last - first) / first;
}

TEST(EnergyDrift, StuckSpringGainScalesAsDtSquared) {
  const double t = 2000;
  const double coarse = RelativeGain(0.05, t);
  const double fine = RelativeGain(0.025, t);
  std::printf("relative energy gain over t = %g: dt 0.05 %.3e, dt 0.025 %.3e (ratio %.2f)\n", t,
              coarse, fine, coarse / fine);
  EXPECT_GT(coarse, 0) << "the spring gains energy";
  // dt^2: halving dt divides the gain by 4; the windows' means leave a little oscillation.
  EXPECT_GT(coarse / fine, 3.0);
  EXPECT_LT(coarse / fine, 5.0);
  // Measured 5.5e-5 here (5.4e-3 over t = 2e4: the gain grows faster than t): twice that.
  EXPECT_LT(coarse, 1.2e-4);
}

}  // namespace
}  // namespace dem
