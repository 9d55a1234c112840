// Two-disk collisions against the analytic linear spring-dashpot and Coulomb results.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "dem/world.h"

namespace dem {
namespace {

WorldParams OpenBox(double dt, double mu) {
  WorldParams p;
  p.dt = dt;
  p.periodic_x = false;
  p.contact.mu = mu;
  p.lx = p.ly = 10;
  return p;
}

// Head-on collision of two equal disks; returns the relative speed after separation over the
// one before, and the largest overlap seen.
double Restitution(double d, double dt, double* final_overlap, bool* parted) {
  const double v0 = 0.01;
  Particle a, b;
  a.radius = b.radius = d / 2;
  a.mass = b.mass = d * d;
  a.x = -d / 2 - 1e-3;
  b.x = d / 2 + 1e-3;
  a.vx = v0 / 2;
  b.vx = -v0 / 2;
  Particle ps[2] = {a, b};
  auto w = World::Create(OpenBox(dt, 0), ps);
  EXPECT_TRUE(w.ok()) << w.status().ToString();
  const std::int64_t steps = static_cast<std::int64_t>(40.0 / dt);
  *parted = false;
  for (std::int64_t s = 0; s < steps; ++s) {
    w->Step();
    const Particle pa = w->ParticleById(0), pb = w->ParticleById(1);
    if (pb.x - pa.x > d && pb.vx - pa.vx > 0) {
      *parted = true;
      break;
    }
  }
  const Particle pa = w->ParticleById(0), pb = w->ParticleById(1);
  *final_overlap = d - (pb.x - pa.x);
  return (pb.vx - pa.vx) / v0;
}

TEST(Collision, RestitutionMatchesLinearSpringDashpot) {
  const double m_eff = 0.5, omega0 = std::sqrt(1.0 / m_eff), gamma = 1.0 / (2 * m_eff);
  const double expected =
      std::exp(-std::numbers::pi * gamma / std::sqrt(omega0 * omega0 - gamma * gamma));
  double overlap = 0;
  bool parted = false;
  const double e = Restitution(1.0, 1e-4, &overlap, &parted);
  ASSERT_TRUE(parted);
  EXPECT_NEAR(e / expected, 1.0, 1e-3) << "e = " << e << " expected " << expected;
}

TEST(Collision, OverdampedSmallPairDoesNotRebound) {
  double overlap = 0;
  bool parted = false;
  const double e = Restitution(0.7, 1e-4, &overlap, &parted);
  if (parted) {
    EXPECT_LT(e, 1e-6);
  } else {
    EXPECT_LT(overlap, 1e-6);  // the overlap decays (creeping, never a rebound)
    EXPECT_GE(overlap, -1e-6);
  }
}

struct Oblique {
  double max_ratio = 0;  // max |f_t| / (mu |f_n|)
  int slipping_steps = 0;
  int contact_steps = 0;
  double max_dp = 0;
  double max_dl_error = 0;
  double lz_scale = 0;
  double max_fn = 0;
  int slipping_loaded = 0;  // slipping while |f_n| > 0.3 max |f_n|
};

Oblique RunOblique(double vt, double mu, double spin) {
  const double dt = 1e-3;
  Particle a, b;
  a.radius = 0.5;
  a.mass = 1;
  b.radius = 0.4;
  b.mass = 0.64;
  a.x = -0.455;
  a.y = 0.02;
  b.x = 0.445;
  a.vx = 0.01;
  a.vy = vt;
  b.omega = spin;
  Particle ps[2] = {a, b};
  auto w = World::Create(OpenBox(dt, mu), ps);
  Oblique out;
  double px0, py0, l0;
  w->Momentum(&px0, &py0, &l0);
  for (int s = 0; s < 30000; ++s) {
    const auto contacts = w->Contacts();
    double predicted = 0;
    const Particle pa = w->ParticleById(0), pb = w->ParticleById(1);
    for (const auto& c : contacts) {
      ++out.contact_steps;
      const double ratio = std::abs(c.f_t) / (mu * std::abs(c.f_n));
      out.max_ratio = std::max(out.max_ratio, ratio);
      if (ratio > 1 - 1e-9) {
        ++out.slipping_steps;
        // Near separation |f_n| passes through 0 (the dashpot), where any contact slips.
        if (std::abs(c.f_n) > 0.3 * out.max_fn) ++out.slipping_loaded;
      }
      out.max_fn = std::max(out.max_fn, std::abs(c.f_n));
      const double r = std::hypot(pa.x - pb.x, pa.y - pb.y);
      const double delta = pa.radius + pb.radius - r;
      predicted += -dt * delta * c.f_t;
    }
    double pxb, pyb, lb;
    w->Momentum(&pxb, &pyb, &lb);
    w->Step();
    double px, py, l;
    w->Momentum(&px, &py, &l);
    out.max_dp = std::max({out.max_dp, std::abs(px - px0), std::abs(py - py0)});
    out.max_dl_error = std::max(out.max_dl_error, std::abs((l - lb) - predicted));
    out.lz_scale = std::max(out.lz_scale, std::abs(l));
  }
  return out;
}

TEST(Collision, CoulombBoundGrazingSlidesSlowSticks) {
  const double mu = 0.3;
  const Oblique grazing = RunOblique(0.05, mu, 0.003);
  ASSERT_GT(grazing.contact_steps, 100);
  EXPECT_LE(grazing.max_ratio, 1 + 1e-12);
  EXPECT_GT(grazing.slipping_steps, grazing.contact_steps / 2) << "a grazing impact slides";
  EXPECT_GT(grazing.slipping_loaded, 0);

  const Oblique slow = RunOblique(0.0002, mu, 0);
  ASSERT_GT(slow.contact_steps, 100);
  EXPECT_LE(slow.max_ratio, 1 + 1e-12);
  EXPECT_EQ(slow.slipping_loaded, 0) << "a slow impact sticks";
  EXPECT_LT(slow.slipping_steps, slow.contact_steps / 10);
}

TEST(Collision, MomentumAndAngularMomentumBalance) {
  const Oblique o = RunOblique(0.05, 0.3, 0.003);
  EXPECT_LT(o.max_dp, 1e-16);
  // Angular momentum changes each step by exactly -dt sum delta f_t (full-radius arm).
  EXPECT_LT(o.max_dl_error, 1e-16 + 1e-13 * o.lz_scale);
}

TEST(Collision, FrictionlessHasNoTangentialForce) {
  Particle a, b;
  a.radius = b.radius = 0.5;
  a.x = -0.49;
  b.x = 0.49;
  a.vy = 0.1;
  a.omega = 0.2;
  Particle ps[2] = {a, b};
  auto w = World::Create(OpenBox(1e-3, 0), ps);
  for (int s = 0; s < 100; ++s) {
    for (const auto& c : w->Contacts()) EXPECT_EQ(c.f_t, 0.0);
    w->Step();
  }
  EXPECT_EQ(w->ParticleById(0).omega, 0.2);  // no torque at all
}

}  // namespace
}  // namespace dem
