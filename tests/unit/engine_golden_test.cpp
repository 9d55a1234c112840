// Determinism across builds: a fixed scene, stepped, hashes to a pinned constant.
//
// Results are reused across builds by their job key, which holds dem::EngineVersion() but not
// the compiler, the flags or the machine; this test is what makes that reuse safe. The hash must
// be the same in every preset (release -O3, asan RelWithDebInfo, debug) and on every machine.
//
// A deliberate physics change (contact law, integrator, neighbour order, walls, drive, anything
// that moves a bit) changes the hash: update kGoldenHash below AND bump dem::kEngineVersion in
// dem/version.h in the same commit, so that no result of the old physics is reused as if it were
// of the new one. A hash that changes without a physics change is a determinism bug (FMA
// contraction, excess precision, an unordered reduction): find it, do not re-pin.
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <vector>

#include "base/rng.h"
#include "dem/force_kernel.h"
#include "dem/protocol.h"
#include "dem/scenes.h"
#include "dem/world.h"

namespace dem {
namespace {

// FNV-1a over the little-endian bytes of each value.
class Fnv1a64 {
 public:
  void U64(std::uint64_t v) {
    for (int k = 0; k < 8; ++k) Byte(static_cast<std::uint8_t>(v >> (8 * k)));
  }
  void F64(double v) { U64(std::bit_cast<std::uint64_t>(v)); }
  std::uint64_t value() const { return h_; }

 private:
  void Byte(std::uint8_t b) {
    h_ ^= b;
    h_ *= 0x100000001b3ull;
  }
  std::uint64_t h_ = 0xcbf29ce484222325ull;
};

// Positions, velocities and spins by grain id; both walls; the tangential springs by stable
// contact id; the clock.
std::uint64_t StateHash(const World& w) {
  Fnv1a64 h;
  h.U64(static_cast<std::uint64_t>(w.size()));
  for (const Particle& p : w.ParticlesById()) {
    for (double v : {p.x, p.y, p.vx, p.vy, p.omega}) h.F64(v);
  }
  for (int s = 0; s < 2; ++s) {
    const WallState ws = w.wall(s);
    for (double v : {ws.y, ws.vy, ws.x, ws.vx}) h.F64(v);
  }
  const std::vector<SpringRecord> springs = w.Springs();
  h.U64(springs.size());
  for (const SpringRecord& c : springs) {
    h.U64((static_cast<std::uint64_t>(c.i) << 32) | c.j);
    h.F64(c.delta_t);
  }
  h.U64(static_cast<std::uint64_t>(w.step_count()));
  h.F64(w.time());
  return h.value();
}

// 48 grains of the four species on a jittered 8 x 6 grid between two walls under pressure, with
// friction mu = 0.5 and the walls driven in x; random initial velocities and spins from the
// project's own portable generator (no std:: distribution, whose output differs by library).
World GoldenScene() {
  constexpr int kCols = 8, kRows = 6;
  WorldParams p;
  p.contact.mu = 0.5;
  p.dt = 0.05;
  p.lx = kCols;
  p.periodic_x = true;
  p.walls = WallMode::kPressure;
  p.wall_disks = kCols;
  p.wall_diameter = 1.0;
  p.wall_mass = kCols;
  p.wall_damping = 1.0;
  p.pressure = 1e-2;
  base::Rng rng(20240917);
  std::vector<Particle> ps;
  for (int row = 0; row < kRows; ++row) {
    for (int col = 0; col < kCols; ++col) {
      const auto id = static_cast<std::uint32_t>(ps.size());
      Particle q;
      const double d = FullDiameter(id);
      q.radius = d / 2;
      q.mass = d * d;
      q.x = col + 0.5 + rng.Uniform(-0.1, 0.1);
      q.y = row - 2.5 + rng.Uniform(-0.05, 0.05);
      q.vx = rng.Uniform(-0.05, 0.05);
      q.vy = rng.Uniform(-0.05, 0.05);
      q.omega = rng.Uniform(-0.1, 0.1);
      ps.push_back(q);
    }
  }
  auto w = World::Create(p, ps, -3.5, 3.5);
  EXPECT_TRUE(w.ok()) << w.status().ToString();
  Drive drive;
  drive.on = true;
  drive.amplitude = 0.3;
  drive.omega = 2 * std::numbers::pi / 200;
  drive.start_step = 0;
  w->SetDrive(drive);
  return std::move(*w);
}

constexpr std::int64_t kStepsBefore = 1500;  // N: then a checkpoint
constexpr std::int64_t kStepsAfter = 1500;   // M
// The pinned hash after N + M steps. See the top of the file before changing it.
constexpr std::uint64_t kGoldenHash = 0x2ddcea9dbb66bd06ull;

int SlidingContacts(const World& w) {
  const double mu = w.params().contact.mu;
  int sliding = 0;
  for (const ContactRecord& c : w.Contacts()) {
    if (c.f_n > 0 && std::abs(c.f_t) >= mu * c.f_n * (1 - 1e-12)) ++sliding;
  }
  return sliding;
}

TEST(Golden, SceneHashIsPinned) {
  World w = GoldenScene();
  int sliding = 0;
  for (std::int64_t done = 0; done < kStepsBefore + kStepsAfter; done += 100) {
    w.Step(100);
    sliding += SlidingContacts(w);
  }
  // The scene exercises what the hash is meant to pin: rebuilds, sliding and sticking contacts
  // with springs, grain-wall contacts.
  EXPECT_GT(w.neighbor_rebuilds(), 2);
  EXPECT_GT(sliding, 0);
  EXPECT_GT(w.Springs().size(), 20u);
  EXPECT_TRUE(w.CheckHealth().ok());
  EXPECT_EQ(StateHash(w), kGoldenHash) << std::hex << "0x" << StateHash(w);
}

TEST(Golden, CheckpointAndRestoreIntoAFreshWorldGiveThePinnedHash) {
  World a = GoldenScene();
  a.Step(kStepsBefore);
  const std::string image = a.Save();
  World fresh;
  ASSERT_TRUE(fresh.Restore(image).ok());
  fresh.Step(kStepsAfter);
  EXPECT_EQ(StateHash(fresh), kGoldenHash) << std::hex << "0x" << StateHash(fresh);
}

// The kernels this CPU runs: scalar always, AVX2 where it has it.
std::vector<ForceKernel> Kernels() {
  std::vector<ForceKernel> out = {ForceKernel::kScalar};
  const ForceKernel before = CurrentForceKernel();
  if (SetForceKernel(ForceKernel::kAvx2)) out.push_back(ForceKernel::kAvx2);
  SetForceKernel(before);
  return out;
}

// Selects a kernel for one scope.
class KernelScope {
 public:
  explicit KernelScope(ForceKernel k) : before_(CurrentForceKernel()) {
    EXPECT_TRUE(SetForceKernel(k));
  }
  ~KernelScope() { SetForceKernel(before_); }
  KernelScope(const KernelScope&) = delete;
  KernelScope& operator=(const KernelScope&) = delete;

 private:
  ForceKernel before_;
};

TEST(Golden, EveryForceKernelGivesThePinnedHash) {
  for (ForceKernel k : Kernels()) {
    const KernelScope scope(k);
    World w = GoldenScene();
    w.Step(kStepsBefore + kStepsAfter);
    EXPECT_EQ(StateHash(w), kGoldenHash)
        << "kernel " << static_cast<int>(k) << std::hex << " 0x" << StateHash(w);
  }
}

// Every step observed: the state's hash after each step and every observable's bits.
std::vector<std::uint64_t> ObservedTrajectory(World w, std::int64_t steps) {
  std::vector<std::uint64_t> out;
  for (std::int64_t s = 0; s < steps; ++s) {
    const Observables o = w.StepObserved();
    Fnv1a64 h;
    for (double v : {o.sigma_xx, o.sigma_xy, o.sigma_yy, o.coupled_stress, o.vn, o.vt, o.kinetic}) {
      h.F64(v);
    }
    h.U64(static_cast<std::uint64_t>(o.grain_contacts));
    h.U64(StateHash(w));
    out.push_back(h.value());
  }
  return out;
}

// Trajectories with friction and without, with walls and fully periodic, the lever arm at the
// contact point, an odd number of grains (the integrator's last grain alone), observed at every
// step and not: bit for bit the same under every kernel.
TEST(Golden, ForceKernelsGiveTheSameTrajectoryBitForBit) {
  const std::vector<ForceKernel> kernels = Kernels();
  if (kernels.size() < 2) GTEST_SKIP() << "this CPU has no AVX2";
  auto packing = MakePeriodicPacking(400, 0.9, 7, ContactParams{});
  ASSERT_TRUE(packing.ok()) << packing.status().ToString();
  packing->SetFriction(0.5);
  auto odd = MakePeriodicPacking(401, 0.88, 11, ContactParams{});
  ASSERT_TRUE(odd.ok()) << odd.status().ToString();
  odd->SetFriction(1.0);
  World frictionless = GoldenScene();
  frictionless.SetFriction(0);
  World contact_arm = GoldenScene();
  contact_arm.SetLeverArm(LeverArm::kContactPoint);
  const World scenes[] = {GoldenScene(), frictionless, contact_arm, *packing, *odd};
  for (std::size_t s = 0; s < std::size(scenes); ++s) {
    std::vector<std::uint64_t> observed[2];
    std::uint64_t unobserved[2] = {0, 0};
    std::size_t contacts = 0;
    for (std::size_t k = 0; k < 2; ++k) {
      const KernelScope scope(kernels[k]);
      observed[k] = ObservedTrajectory(scenes[s], 400);
      World w = scenes[s];
      w.Step(1000);
      unobserved[k] = StateHash(w);
      contacts = w.Contacts().size();
    }
    EXPECT_GT(contacts, 20u) << "scene " << s;
    EXPECT_EQ(observed[0], observed[1]) << "scene " << s;
    EXPECT_EQ(unobserved[0], unobserved[1]) << "scene " << s;
  }
}

}  // namespace
}  // namespace dem
