// World-level invariants: neighbour search, stress, momentum, energy, save/restore.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <new>
#include <set>
#include <utility>

#include "dem/scenes.h"
#include "dem/world.h"

namespace dem {
namespace {

std::set<std::pair<std::uint32_t, std::uint32_t>> TouchingBruteForce(const World& w) {
  std::set<std::pair<std::uint32_t, std::uint32_t>> out;
  const auto ps = w.ParticlesById();
  const double lx = w.params().lx, ly = w.params().ly;
  for (std::uint32_t a = 0; a < ps.size(); ++a) {
    for (std::uint32_t b = a + 1; b < ps.size(); ++b) {
      double dx = ps[a].x - ps[b].x, dy = ps[a].y - ps[b].y;
      dx -= lx * std::round(dx / lx);
      dy -= ly * std::round(dy / ly);
      const double sr = ps[a].radius + ps[b].radius;
      if (dx * dx + dy * dy < sr * sr) out.insert({a, b});
    }
  }
  return out;
}

TEST(Neighbors, CellListFindsExactlyTheTouchingPairs) {
  ContactParams c;
  auto w = MakePeriodicPacking(400, 0.86, 7, c);
  ASSERT_TRUE(w.ok()) << w.status().ToString();
  for (int round = 0; round < 5; ++round) {
    std::set<std::pair<std::uint32_t, std::uint32_t>> found;
    for (const auto& k : w->Contacts()) found.insert({std::min(k.i, k.j), std::max(k.i, k.j)});
    EXPECT_EQ(found, TouchingBruteForce(*w));
    EXPECT_GT(found.size(), 300u);
    w->Step(200);
  }
  EXPECT_GT(w->neighbor_rebuilds(), 0);
}

TEST(Stress, HandBuiltConfiguration) {
  // Three disks, open box Lx = Ly = 10, at rest: f = kn delta n on each touching pair.
  WorldParams p;
  p.periodic_x = false;
  p.lx = p.ly = 10;
  Particle a, b, c;
  a.radius = 0.5;
  b.radius = 0.45;
  c.radius = 0.4;
  a.x = 0;
  a.y = 0;
  b.x = 0.9;
  b.y = 0.1;
  c.x = 0.2;
  c.y = 0.85;
  Particle ps[3] = {a, b, c};
  auto w = World::Create(p, ps);
  ASSERT_TRUE(w.ok());
  const Observables o = w->Measure();
  double sxx = 0, syy = 0, sxy = 0, vn = 0;
  const Particle q[3] = {a, b, c};
  int contacts = 0;
  for (int i = 0; i < 3; ++i) {
    for (int j = i + 1; j < 3; ++j) {
      const double dx = q[i].x - q[j].x, dy = q[i].y - q[j].y, r = std::hypot(dx, dy);
      const double delta = q[i].radius + q[j].radius - r;
      if (delta <= 0) continue;
      ++contacts;
      const double fxv = delta * dx / r, fyv = delta * dy / r;
      sxx += dx * fxv;
      syy += dy * fyv;
      sxy += dx * fyv + dy * fxv;
      vn += delta * delta;
    }
  }
  ASSERT_EQ(contacts, 2);
  EXPECT_NEAR(o.sigma_xx, -sxx / 100, 1e-15);
  EXPECT_NEAR(o.sigma_yy, -syy / 100, 1e-15);
  EXPECT_NEAR(o.sigma_xy, -sxy / 200, 1e-15);
  EXPECT_NEAR(o.vn, vn, 1e-15);
  EXPECT_NEAR(o.coupled_stress, 0, 1e-15);  // no tangential force: R = 0
  EXPECT_DOUBLE_EQ(o.z, 4.0 / 3.0);
}

TEST(Momentum, ConservedInFullyPeriodicBox) {
  ContactParams c;
  c.mu = 0.5;
  auto w = MakePeriodicPacking(200, 0.86, 3, c);
  ASSERT_TRUE(w.ok());
  // Give it random-ish motion with zero total momentum.
  auto ps = w->ParticlesById();
  double px = 0, py = 0, m = 0;
  for (int k = 0; k < static_cast<int>(ps.size()); ++k) {
    ps[k].vx = 0.01 * std::sin(1.7 * k);
    ps[k].vy = 0.01 * std::cos(2.3 * k);
    ps[k].omega = 0.02 * std::sin(0.7 * k);
    px += ps[k].mass * ps[k].vx;
    py += ps[k].mass * ps[k].vy;
    m += ps[k].mass;
  }
  for (auto& q : ps) {
    q.vx -= px / m;
    q.vy -= py / m;
  }
  auto w2 = World::Create(w->params(), ps);
  ASSERT_TRUE(w2.ok());
  double p0x, p0y, l0;
  w2->Momentum(&p0x, &p0y, &l0);
  w2->Step(5000);
  double p1x, p1y, l1;
  w2->Momentum(&p1x, &p1y, &l1);
  EXPECT_LT(std::abs(p1x - p0x), 1e-13);
  EXPECT_LT(std::abs(p1y - p0y), 1e-13);
}

TEST(Snapshot, RestoredRunContinuesBitIdentically) {
  ContactParams c;
  c.mu = 0.5;
  auto w = MakePeriodicPacking(300, 0.84, 11, c);
  ASSERT_TRUE(w.ok());
  auto ps = w->ParticlesById();
  for (int k = 0; k < static_cast<int>(ps.size()); ++k) ps[k].vx = 0.02 * std::sin(0.37 * k);
  auto a = World::Create(w->params(), ps);
  ASSERT_TRUE(a.ok());
  a->Step(3000);
  const std::string saved = a->Save();
  a->Step(4000);
  auto b = World::Load(saved);
  ASSERT_TRUE(b.ok()) << b.status().ToString();
  b->Step(4000);
  EXPECT_EQ(a->Save(), b->Save());
  EXPECT_GT(a->neighbor_rebuilds(), 1);
}

TEST(Snapshot, DamagedOrTruncatedIsRejected) {
  ContactParams c;
  auto w = MakePeriodicPacking(64, 0.8, 2, c);
  ASSERT_TRUE(w.ok());
  std::string s = w->Save();
  std::string flipped = s;
  flipped[s.size() / 2] ^= 0x10;
  EXPECT_EQ(World::Load(flipped).status().code(), base::StatusCode::kCorruption);
  EXPECT_EQ(World::Load(s.substr(0, s.size() - 9)).status().code(), base::StatusCode::kCorruption);
  EXPECT_EQ(World::Load("").status().code(), base::StatusCode::kCorruption);
  EXPECT_TRUE(World::Load(s).ok());
}

TEST(Determinism, SameInputsSameBits) {
  ContactParams c;
  c.mu = 1.0;
  auto a = MakePeriodicPacking(200, 0.85, 5, c);
  auto b = MakePeriodicPacking(200, 0.85, 5, c);
  ASSERT_TRUE(a.ok() && b.ok());
  a->Step(2000);
  b->Step(2000);
  EXPECT_EQ(a->Save(), b->Save());
}

TEST(Determinism, ObservedAndUnobservedStepsGiveTheSameBits) {
  ContactParams c;
  c.mu = 0.3;  // low enough that some contacts slide
  auto w = MakePeriodicPacking(400, 0.86, 9, c);
  ASSERT_TRUE(w.ok());
  auto ps = w->ParticlesById();
  for (int k = 0; k < static_cast<int>(ps.size()); ++k) {
    ps[k].vx = 0.05 * std::sin(0.91 * k);
    ps[k].omega = 0.05 * std::cos(1.3 * k);
  }
  auto a = World::Create(w->params(), ps);
  auto b = World::Create(w->params(), ps);
  ASSERT_TRUE(a.ok() && b.ok());
  for (int s = 0; s < 3000; ++s) (void)a->StepObserved();
  b->Step(3000);
  EXPECT_EQ(a->Save(), b->Save());
  EXPECT_GT(a->neighbor_rebuilds(), 1);
}

// Snapshot bytes do not depend on what the padding of the parameter structs held.
TEST(Snapshot, BytesDoNotDependOnPaddingGarbage) {
  ContactParams c;
  auto clean = MakePeriodicPacking(64, 0.8, 4, c);
  ASSERT_TRUE(clean.ok());
  alignas(WorldParams) unsigned char raw[sizeof(WorldParams)];
  std::memset(raw, 0xA5, sizeof raw);
  auto* dirty = new (raw) WorldParams;
  const WorldParams& p = clean->params();
  dirty->contact = p.contact;
  dirty->dt = p.dt;
  dirty->skin = p.skin;
  dirty->lx = p.lx;
  dirty->ly = p.ly;
  dirty->periodic_x = p.periodic_x;
  dirty->periodic_y = p.periodic_y;
  dirty->walls = p.walls;
  dirty->wall_disks = p.wall_disks;
  dirty->wall_diameter = p.wall_diameter;
  dirty->wall_mass = p.wall_mass;
  dirty->wall_damping = p.wall_damping;
  dirty->pressure = p.pressure;
  auto a = World::Create(p, clean->ParticlesById());
  auto b = World::Create(*dirty, clean->ParticlesById());
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->Save(), b->Save());
}

TEST(Create, RejectsBadInput) {
  WorldParams p;
  p.lx = 10;
  Particle q;
  q.radius = -1;
  EXPECT_EQ(World::Create(p, std::span<const Particle>(&q, 1)).status().code(),
            base::StatusCode::kInvalidArgument);
  q.radius = 0.5;
  q.x = NAN;
  EXPECT_EQ(World::Create(p, std::span<const Particle>(&q, 1)).status().code(),
            base::StatusCode::kInvalidArgument);
  q.x = 0;
  p.dt = 0;
  EXPECT_FALSE(World::Create(p, std::span<const Particle>(&q, 1)).ok());
}

}  // namespace
}  // namespace dem
