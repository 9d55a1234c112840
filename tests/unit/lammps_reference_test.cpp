// The engine against LAMMPS: reference trajectories of tests/lammps (in.scene, run by
// make_references.py with Debian's lmp, committed as data/<scene>.ref), and an independent
// integrator of the seed's model written out below.
//
// Start-up: World::StartLikeLammps() takes the world from LAMMPS's (x0, v0) to (x1, u1) at step 1,
// and Step() continues in the half-step velocities u_n; LAMMPS's dump holds the full-step
// v_n = u_n + F_n dt / 2m, so the engine at step n is compared with frame n as
// (x_n, v_n - F_n dt / 2m, omega_n - T_n dt / 2I). Wall rows follow in.scene: a sinusoidal drive
// (amp, omega) or a fixed velocity (vwall), which the engine has no drive for: the test sets the
// rows' x and vx before each step, as fix move linear does.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "common/temp_dir.h"
#include "dem/lammps_data.h"
#include "dem/world.h"

namespace dem {
namespace {

const std::string kDir = GS_LAMMPS_DIR;

std::string ReadText(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

struct Scene {
  std::string name, kind, bx, by;
  double dt = 0, mu = 0, amp = 0, omega = 0, vwall = 0;
  int steps = 0, every = 0;
};

void PrintTo(const Scene& s, std::ostream* os) {
  *os << s.name;
}

std::vector<Scene> Scenes() {
  std::vector<Scene> out;
  std::istringstream in(ReadText(kDir + "/scenes.txt"));
  std::string line;
  while (std::getline(in, line)) {
    line = line.substr(0, line.find('#'));
    std::istringstream w(line);
    Scene s;
    if (w >> s.name >> s.kind >> s.bx >> s.by >> s.dt >> s.mu >> s.steps >> s.every >> s.amp >>
        s.omega) {
      if (!(w >> s.vwall)) s.vwall = 0;
      out.push_back(s);
    }
  }
  return out;
}

struct Row {
  double x, y, vx, vy, om, fx, fy, tq;
};
using Frame = std::vector<Row>;  // by grain index (LAMMPS id - 1)

std::map<int, Frame> ReadDump(const std::string& text) {
  std::map<int, Frame> frames;
  std::istringstream in(text);
  std::string line;
  int step = -1, count = 0;
  while (std::getline(in, line)) {
    if (line == "ITEM: TIMESTEP") {
      std::getline(in, line);
      step = std::stoi(line);
    } else if (line == "ITEM: NUMBER OF ATOMS") {
      std::getline(in, line);
      count = std::stoi(line);
    } else if (line.rfind("ITEM: ATOMS", 0) == 0) {
      Frame& f = frames[step];
      f.resize(count);
      for (int k = 0; k < count; ++k) {
        std::getline(in, line);
        std::istringstream w(line);
        int id = 0;
        Row r{};
        w >> id >> r.x >> r.y >> r.vx >> r.vy >> r.om >> r.fx >> r.fy >> r.tq;
        f[id - 1] = r;
      }
    }
  }
  return frames;
}

// data/<scene>.mass: "set atom ID mass M" lines, in.scene's masses of the grains.
std::map<int, double> ReadMasses(const std::string& text) {
  std::map<int, double> out;
  std::istringstream in(text);
  std::string set, atom, mass;
  int id = 0;
  double m = 0;
  while (in >> set >> atom >> id >> mass >> m) out[id] = m;
  return out;
}

// The first line of a reference: "# LAMMPS (29 Sep 2021 - Update 2) in.scene ...".
std::string StampedVersion(const std::string& ref_text) {
  const std::string head = "# LAMMPS (";
  if (ref_text.rfind(head, 0) != 0) return "";
  const std::size_t end = ref_text.find(')', head.size());
  return end == std::string::npos ? "" : ref_text.substr(head.size(), end - head.size());
}

// The scene's world at the LAMMPS set-up state (x0, v0), with in.scene's sinusoidal drive.
World MakeWorld(const Scene& s, const LammpsData& data, LeverArm arm) {
  WorldParams p;
  p.dt = s.dt;
  p.skin = 0.3;
  p.contact.mu = s.mu;
  p.contact.lever_arm = arm;
  p.periodic_x = s.bx == "p";
  p.periodic_y = s.by == "p";
  p.lx = data.xhi - data.xlo;
  p.ly = data.yhi - data.ylo;
  double yb = 0, yt = 0;
  for (const LammpsAtom& a : data.atoms) {
    if (a.type == 2) {
      p.walls = WallMode::kFixed;
      ++p.wall_disks;
      p.wall_diameter = a.diameter;
      yb = a.y;
    }
    if (a.type == 3) yt = a.y;
  }
  p.wall_mass = p.wall_disks;
  std::vector<Particle> grains = GrainsOfLammpsData(data);
  const std::map<int, double> mass = ReadMasses(ReadText(kDir + "/data/" + s.name + ".mass"));
  EXPECT_EQ(mass.size(), grains.size()) << s.name;
  for (std::size_t k = 0; k < grains.size(); ++k) {  // in.scene sets the masses exactly
    grains[k].mass = mass.count(static_cast<int>(k + 1)) ? mass.at(static_cast<int>(k + 1)) : 1;
    grains[k].inertia = 0;  // the disk's m d^2 / 8, LAMMPS's disc
  }
  auto w = World::Create(p, grains, yb, yt);
  EXPECT_TRUE(w.ok()) << w.status().ToString();
  for (const LammpsAtom& a : data.atoms) {  // the rows as the data file has them, moving or not
    if (a.type != 2 && a.type != 3) continue;
    const int side = a.type - 2;
    const double offset = a.x - 0.5 * p.lx / p.wall_disks;
    if (a.id == 1 + static_cast<int>(grains.size()) + side * p.wall_disks) {
      w->SetWall(side, {a.y, a.vy, offset - p.lx * std::round(offset / p.lx), a.vx});
    }
  }
  if (s.amp != 0) {
    Drive d;
    d.on = true;
    d.amplitude = s.amp;
    d.omega = s.omega;
    d.start_step = 0;  // fix move counts from the run's step 0
    w->SetDrive(d);
  }
  return std::move(*w);
}

// Advances n steps; with vwall the rows are put where fix move linear has them at each step.
void Advance(World* w, const Scene& s, std::int64_t n) {
  if (s.vwall == 0) {
    w->Step(n);
    return;
  }
  for (std::int64_t k = 0; k < n; ++k) {
    const double x = s.vwall * (static_cast<double>(w->step_count()) * s.dt);
    for (int side = 0; side < 2; ++side) {
      const double sign = side == 1 ? 1.0 : -1.0;
      w->SetWall(side, {w->wall(side).y, 0.0, sign * x, sign * s.vwall});
    }
    w->Step(1);
  }
}

World StartedWorld(const Scene& s, const LammpsData& data, LeverArm arm) {
  World w = MakeWorld(s, data, arm);
  const base::Status started = w.StartLikeLammps();
  EXPECT_TRUE(started.ok()) << started.ToString();
  EXPECT_EQ(w.step_count(), 1);
  return w;
}

struct Deviation {
  double position = 0, velocity = 0, spin = 0;
  double Max() const { return std::max({position, velocity, spin}); }
};

double Wrap(double d, double period, bool periodic) {
  return periodic ? d - period * std::round(d / period) : d;
}

// Runs the engine through the reference frames; max deviations, each relative to the run's
// scale: the largest displacement from the start, the largest speed, the largest spin.
Deviation Compare(World* w, const Scene& s, const std::map<int, Frame>& ref) {
  const WorldParams& p = w->params();
  const Frame& first = ref.at(0);
  double sx = 0, sv = 0, sw = 0;
  for (const auto& [n, f] : ref) {
    for (std::size_t k = 0; k < f.size(); ++k) {
      const double dx = Wrap(f[k].x - first[k].x, p.lx, p.periodic_x);
      const double dy = Wrap(f[k].y - first[k].y, p.ly, p.periodic_y);
      sx = std::max(sx, std::hypot(dx, dy));
      sv = std::max(sv, std::hypot(f[k].vx, f[k].vy));
      sw = std::max(sw, std::abs(f[k].om));
    }
  }
  Deviation dev;
  std::int64_t done = 0;
  for (const auto& [n, f] : ref) {
    if (n == 0) continue;
    Advance(w, s, n - w->step_count());
    done = n - 1;
    for (std::size_t k = 0; k < f.size(); ++k) {
      const Particle q = w->ParticleById(static_cast<std::uint32_t>(k));
      const double ux = f[k].vx - f[k].fx * (0.5 * s.dt) / q.mass;
      const double uy = f[k].vy - f[k].fy * (0.5 * s.dt) / q.mass;
      const double uw = f[k].om - f[k].tq * (0.5 * s.dt) / q.inertia;
      const double ex = Wrap(q.x - f[k].x, p.lx, p.periodic_x);
      const double ey = Wrap(q.y - f[k].y, p.ly, p.periodic_y);
      if (sx > 0) dev.position = std::max(dev.position, std::hypot(ex, ey) / sx);
      dev.velocity = std::max(dev.velocity, std::hypot(q.vx - ux, q.vy - uy) / sv);
      if (sw > 0) dev.spin = std::max(dev.spin, std::abs(q.omega - uw) / sw);
    }
  }
  EXPECT_EQ(done, s.steps - 1);
  return dev;
}

// The seed's model written out once more, pair by pair, without neighbour lists or anything
// the engine shares: the independent check of the default mode.
struct Independent {
  struct G {
    double x, y, vx, vy, om, r, m, i;
  };
  std::vector<G> g;
  std::map<std::pair<int, int>, double> spring;  // (i, j), j >= n: wall disk
  Scene s;
  double lx = 0, ly = 0, arm_shrink = 0, yw[2] = {0, 0};
  bool px = false, py = false;
  int nw = 0;
  std::int64_t step = 0;

  void Contact(int i, int j, double dx, double dy, double vjx, double vjy, double wj_r,
               std::vector<double>* f) {
    const G& a = g[i];
    const double rj = j < static_cast<int>(g.size()) ? g[j].r : 0.5;
    // A pair this far apart touched in no earlier step either (a grain moves far less than 1 in
    // a step), so it has no spring to drop: skipping it keeps the N = 512 scene quick.
    if (std::abs(dx) > a.r + rj + 1 || std::abs(dy) > a.r + rj + 1) return;
    const double r = std::sqrt(dx * dx + dy * dy);
    auto key = std::make_pair(i, j);
    if (r >= a.r + rj) {
      spring.erase(key);
      return;
    }
    const double nx = dx / r, ny = dy / r, delta = a.r + rj - r;
    const double dvx = a.vx - vjx, dvy = a.vy - vjy;
    const double fn = delta - (dvx * nx + dvy * ny);
    double ft = 0;
    if (s.mu > 0) {
      const double ct = dvy * nx - dvx * ny - (a.r * a.om + wj_r);
      double h = spring[key] + ct * s.dt;
      ft = -0.5 * h - ct;
      if (std::abs(ft) > s.mu * std::abs(fn)) {
        ft = std::copysign(s.mu * std::abs(fn), ft);
        h = -(ft + ct) / 0.5;
      }
      spring[key] = h;
    }
    const double fx = fn * nx - ft * ny, fy = fn * ny + ft * nx;
    (*f)[3 * i] += fx;
    (*f)[3 * i + 1] += fy;
    (*f)[3 * i + 2] -= (a.r - arm_shrink * delta) * ft;
    if (j < static_cast<int>(g.size())) {
      (*f)[3 * j] -= fx;
      (*f)[3 * j + 1] -= fy;
      (*f)[3 * j + 2] -= (g[j].r - arm_shrink * delta) * ft;
    }
  }

  void Step() {
    const int n = static_cast<int>(g.size());
    std::vector<double> f(3 * n, 0.0);
    for (int i = 0; i < n; ++i) {
      for (int j = i + 1; j < n; ++j) {
        Contact(i, j, Wrap(g[i].x - g[j].x, lx, px), Wrap(g[i].y - g[j].y, ly, py), g[j].vx,
                g[j].vy, g[j].r * g[j].om, &f);
      }
    }
    if (nw > 0) {
      double off = 0, vel = 0;
      if (s.amp != 0) {
        auto at = [&](std::int64_t k) {
          return s.amp * std::sin(s.omega * static_cast<double>(k) * s.dt);
        };
        off = at(step + 1);
        vel = (at(step + 1) - at(step)) / s.dt;
      } else if (s.vwall != 0) {
        off = s.vwall * (static_cast<double>(step + 1) * s.dt);
        vel = s.vwall;
      }
      for (int i = 0; i < n; ++i) {
        for (int side = 0; side < 2; ++side) {
          const double sign = side == 1 ? 1.0 : -1.0;
          for (int k = 0; k < nw; ++k) {
            const double xk = sign * off + (k + 0.5) * (lx / nw);
            Contact(i, n + side * nw + k, Wrap(g[i].x - xk, lx, true), g[i].y - yw[side],
                    sign * vel, 0.0, 0.0, &f);
          }
        }
      }
    }
    for (int i = 0; i < n; ++i) {
      g[i].vx += f[3 * i] / g[i].m * s.dt;
      g[i].vy += f[3 * i + 1] / g[i].m * s.dt;
      g[i].om += f[3 * i + 2] / g[i].i * s.dt;
      g[i].x += g[i].vx * s.dt;
      g[i].y += g[i].vy * s.dt;
    }
    ++step;
  }
};

Independent IndependentOf(const World& w, const Scene& s, double arm_shrink) {
  Independent m;
  m.s = s;
  m.arm_shrink = arm_shrink;
  m.lx = w.params().lx;
  m.ly = w.params().ly;
  m.px = w.params().periodic_x;
  m.py = w.params().periodic_y;
  if (w.params().walls != WallMode::kNone) {
    m.nw = w.params().wall_disks;
    m.yw[0] = w.wall(0).y;
    m.yw[1] = w.wall(1).y;
  }
  for (const Particle& q : w.ParticlesById()) {
    m.g.push_back({q.x, q.y, q.vx, q.vy, q.omega, q.radius, q.mass, q.inertia});
  }
  return m;
}

class LammpsScenes : public ::testing::TestWithParam<Scene> {};

TEST_P(LammpsScenes, ContactPointModeEqualsLammps) {
  const Scene s = GetParam();
  auto data = ParseLammpsData(ReadText(kDir + "/data/" + s.name + ".data"));
  ASSERT_TRUE(data.ok()) << data.status().ToString();
  const auto ref = ReadDump(ReadText(kDir + "/data/" + s.name + ".ref"));
  ASSERT_EQ(static_cast<int>(ref.size()), s.steps / s.every + 1);
  World w = StartedWorld(s, *data, LeverArm::kContactPoint);
  const Deviation d = Compare(&w, s, ref);
  std::printf("%s contact_point vs LAMMPS: position %.2e velocity %.2e spin %.2e\n", s.name.c_str(),
              d.position, d.velocity, d.spin);
  EXPECT_LE(d.Max(), 1e-9) << s.name;
  EXPECT_TRUE(w.CheckHealth().ok());
}

TEST_P(LammpsScenes, RadiusModeDiffersFromLammpsByTheLeverArmOnly) {
  const Scene s = GetParam();
  auto data = ParseLammpsData(ReadText(kDir + "/data/" + s.name + ".data"));
  ASSERT_TRUE(data.ok());
  const auto ref = ReadDump(ReadText(kDir + "/data/" + s.name + ".ref"));
  World w = StartedWorld(s, *data, LeverArm::kRadius);
  const Deviation d = Compare(&w, s, ref);
  std::printf("%s radius vs LAMMPS: position %.2e velocity %.2e spin %.2e\n", s.name.c_str(),
              d.position, d.velocity, d.spin);
  if (s.kind == "headon") {
    EXPECT_LE(d.Max(), 1e-9) << "no torques in a head-on collision: the arms do not matter";
  } else {
    EXPECT_GT(d.spin, 1e-6) << "the full-radius arm gives other spins";
  }
}

// Both modes against the independent integrator, from the same start.
TEST_P(LammpsScenes, BothModesEqualTheIndependentIntegrator) {
  const Scene s = GetParam();
  auto data = ParseLammpsData(ReadText(kDir + "/data/" + s.name + ".data"));
  ASSERT_TRUE(data.ok());
  for (LeverArm arm : {LeverArm::kRadius, LeverArm::kContactPoint}) {
    World w = StartedWorld(s, *data, arm);
    Independent m = IndependentOf(w, s, arm == LeverArm::kContactPoint ? 0.5 : 0.0);
    double scale_x = 0, scale_v = 0, dev_x = 0, dev_v = 0;
    const int stride = s.every;
    for (int n = 0; n + stride < s.steps; n += stride) {
      Advance(&w, s, stride);
      for (int k = 0; k < stride; ++k) m.Step();
      for (int k = 0; k < w.size(); ++k) {
        const Particle q = w.ParticleById(static_cast<std::uint32_t>(k));
        const auto& r = m.g[k];
        dev_x =
            std::max(dev_x, std::hypot(Wrap(q.x - r.x, m.lx, m.px), Wrap(q.y - r.y, m.ly, m.py)));
        dev_v = std::max({dev_v, std::hypot(q.vx - r.vx, q.vy - r.vy), std::abs(q.omega - r.om)});
        scale_v = std::max({scale_v, std::hypot(r.vx, r.vy), std::abs(r.om)});
      }
      scale_x = std::max(scale_x, scale_v * s.dt * n);
    }
    std::printf("%s %s vs independent: position %.2e velocity %.2e\n", s.name.c_str(),
                arm == LeverArm::kRadius ? "radius" : "contact_point", dev_x, dev_v / scale_v);
    EXPECT_LE(dev_x, 1e-9 * std::max(scale_x, 1e-3)) << s.name;
    EXPECT_LE(dev_v, 1e-9 * scale_v) << s.name;
  }
}

INSTANTIATE_TEST_SUITE_P(Reference, LammpsScenes, ::testing::ValuesIn(Scenes()),
                         [](const ::testing::TestParamInfo<Scene>& p) {
                           std::string n = p.param.name;
                           std::replace(n.begin(), n.end(), '.', '_');
                           return n;
                         });

// What a scene holds at t = 0: its contacts, those with a wall, and those whose tangential
// dashpot alone exceeds mu |F_n| (LAMMPS's set-up pass gives them no tangential force).
struct StartContacts {
  int contacts = 0, wall_contacts = 0, above_cap = 0;
};

StartContacts CountStartContacts(const World& w) {
  const auto n = static_cast<std::uint32_t>(w.size());
  const WorldParams& p = w.params();
  StartContacts out;
  for (const ContactRecord& c : w.Contacts()) {
    const Particle a = w.ParticleById(c.i);
    const bool wall = c.j >= n;
    const Particle b = wall ? w.WallDisk(static_cast<int>((c.j - n) / p.wall_disks),
                                         static_cast<int>((c.j - n) % p.wall_disks))
                            : w.ParticleById(c.j);
    const double spin_j = wall ? 0.0 : b.radius * b.omega;
    const double ct = (a.vy - b.vy) * c.nx - (a.vx - b.vx) * c.ny - (a.radius * a.omega + spin_j);
    ++out.contacts;
    out.wall_contacts += wall;
    out.above_cap += std::abs(p.contact.eta_t * ct) > p.contact.mu * std::abs(c.f_n);
  }
  return out;
}

// The scenes that start packed have what they are for: frictional overlaps at t = 0, some above
// the cap; grains pressed into the walls; a packing of 512 with all its contacts.
TEST(LammpsScenesAtStart, PackedScenesStartWithTheirContacts) {
  int packed = 0;
  for (const Scene& s : Scenes()) {
    if (s.kind != "packed" && s.kind != "wallpacked" && s.kind != "file") continue;
    ++packed;
    auto data = ParseLammpsData(ReadText(kDir + "/data/" + s.name + ".data"));
    ASSERT_TRUE(data.ok()) << data.status().ToString();
    const World w = MakeWorld(s, *data, LeverArm::kContactPoint);
    const StartContacts c = CountStartContacts(w);
    std::printf("%s at t = 0: %d contacts, %d with a wall, %d above the cap\n", s.name.c_str(),
                c.contacts, c.wall_contacts, c.above_cap);
    if (s.kind == "packed") {
      EXPECT_GE(c.contacts, 40) << s.name;
      EXPECT_GT(c.above_cap, 0) << s.name;
      EXPECT_LT(c.above_cap, c.contacts) << s.name;
    } else if (s.kind == "wallpacked") {
      EXPECT_GE(c.wall_contacts, 6) << s.name;
      EXPECT_GT(c.above_cap, 0) << s.name;
    } else {
      EXPECT_EQ(w.size(), 512) << s.name;
      EXPECT_GE(c.contacts, 512) << s.name;
      EXPECT_GT(c.wall_contacts, 0) << s.name;
    }
  }
  EXPECT_EQ(packed, 6);
}

TEST(LammpsScenesAtStart, EveryReferenceIsStampedWithItsLammpsVersion) {
  for (const Scene& s : Scenes()) {
    EXPECT_NE(StampedVersion(ReadText(kDir + "/data/" + s.name + ".ref")), "") << s.name;
  }
}

// Two grains overlapping by 0.1 (F_n = 0.1), sliding past each other at c_t = -ct_speed.
World SlidingPair(double mu, double ct_speed) {
  WorldParams p;
  p.periodic_x = false;
  p.contact.mu = mu;
  p.contact.lever_arm = LeverArm::kContactPoint;
  Particle a, b;
  a.x = -0.45;
  b.x = 0.45;
  a.vy = 0.5 * ct_speed;
  b.vy = -0.5 * ct_speed;
  auto w = World::Create(p, std::vector<Particle>{a, b});
  EXPECT_TRUE(w.ok()) << w.status().ToString();
  return std::move(*w);
}

TEST(StartLikeLammps, ADashpotAboveTheCapGivesNoTangentialForceAtTheStart) {
  // c_t = (v_a - v_b) . t with t = (-n_y, n_x), n = (-1, 0): t = (0, -1), so c_t = -ct_speed.
  World w = SlidingPair(0.5, 0.2);  // |eta_t c_t| = 0.2 > mu F_n = 0.05
  ASSERT_TRUE(w.StartLikeLammps().ok());
  EXPECT_EQ(w.ParticleById(0).omega, 0.0) << "zeroed, not capped: no torque";
  EXPECT_EQ(w.ParticleById(0).vy, 0.1) << "no tangential force";
  EXPECT_TRUE(w.Springs().empty()) << "the set-up pass does not advance the springs";
  EXPECT_EQ(w.step_count(), 1);
  EXPECT_EQ(w.time(), w.params().dt);
}

TEST(StartLikeLammps, ADashpotBelowTheCapActsAtTheStart) {
  World w = SlidingPair(1.0, 0.05);  // |eta_t c_t| = 0.05 < mu F_n = 0.1
  const Particle a0 = w.ParticleById(0);
  ASSERT_TRUE(w.StartLikeLammps().ok());
  const double dt = w.params().dt;
  const double ft = 0.05;  // -eta_t c_t, along t = (0, -1): a force -0.05 in y on a
  EXPECT_NEAR(w.ParticleById(0).vy, a0.vy - ft * 0.5 * dt / a0.mass, 1e-15);
  // torque on a: -(r - delta/2) f_t
  EXPECT_NEAR(w.ParticleById(0).omega, -(0.5 - 0.05) * ft * 0.5 * dt / a0.inertia, 1e-15);
  EXPECT_NEAR(w.ParticleById(0).y, w.ParticleById(0).vy * dt, 1e-15);
}

TEST(StartLikeLammps, RefusesAWorldItCannotStartAndLeavesItAsItWas) {
  World stepped = SlidingPair(1.0, 0.05);
  stepped.Step(1);
  const std::string before = stepped.Save();
  EXPECT_EQ(stepped.StartLikeLammps().code(), base::StatusCode::kFailedPrecondition);
  EXPECT_EQ(stepped.Save(), before);

  World sprung = SlidingPair(1.0, 0.05);
  ASSERT_TRUE(sprung.SetSpring(0, 1, 0.01).ok());
  EXPECT_EQ(sprung.StartLikeLammps().code(), base::StatusCode::kFailedPrecondition);
  EXPECT_EQ(sprung.step_count(), 0);

  auto data = ParseLammpsData(ReadText(kDir + "/data/walls_mu1.data"));
  ASSERT_TRUE(data.ok());
  Scene walls;
  walls.name = "walls_mu1";
  walls.bx = "p";
  walls.by = "f";
  walls.dt = 0.05;
  walls.mu = 1;
  World pressed = MakeWorld(walls, *data, LeverArm::kContactPoint);
  pressed.SetWallMode(WallMode::kPressure);
  EXPECT_EQ(pressed.StartLikeLammps().code(), base::StatusCode::kFailedPrecondition);
  pressed.SetWallMode(WallMode::kFixed);
  Drive late;
  late.on = true;
  late.amplitude = 0.5;
  late.omega = 0.1;
  late.start_step = 3;
  pressed.SetDrive(late);
  EXPECT_EQ(pressed.StartLikeLammps().code(), base::StatusCode::kFailedPrecondition);
}

bool HaveLmp() {
  return std::system("command -v lmp > /dev/null 2>&1") == 0;
}

TEST(LammpsDeck, RegeneratedReferencesEqualTheCommittedOnes) {
  if (!HaveLmp()) GTEST_SKIP() << "lmp is not installed (GS_WITH_LAMMPS=1 scripts/setup.sh)";
  gs::testing::TempDir tmp("gs-lammps");
  ASSERT_EQ(std::system(("lmp -h > '" + tmp.File("help.txt") + "'").c_str()), 0);
  const std::string help = ReadText(tmp.File("help.txt"));
  const std::size_t banner = help.find("Simulator - ");
  ASSERT_NE(banner, std::string::npos) << help;
  const std::size_t from = banner + std::string("Simulator - ").size();
  std::string version = help.substr(from, help.find('\n', from) - from);
  while (!version.empty() && version.back() == ' ') version.pop_back();
  for (const Scene& s : Scenes()) {
    const std::string out = tmp.File(s.name + ".ref");
    char cmd[2048];
    std::snprintf(cmd, sizeof cmd,
                  "cd '%s' && lmp -nocite -log none -screen none -in in.scene -var scene %s "
                  "-var bx %s -var by %s -var dt %.17g -var mu %.17g -var steps %d -var every %d "
                  "-var amp %.17g -var omega %.17g -var vwall %.17g -var out '%s'",
                  kDir.c_str(), s.name.c_str(), s.bx.c_str(), s.by.c_str(), s.dt, s.mu, s.steps,
                  s.every, s.amp, s.omega, s.vwall, out.c_str());
    ASSERT_EQ(std::system(cmd), 0) << cmd;
    const auto fresh = ReadDump(ReadText(out));
    const std::string committed_text = ReadText(kDir + "/data/" + s.name + ".ref");
    EXPECT_EQ(StampedVersion(committed_text), version)
        << s.name << " was made by another LAMMPS than the installed one";
    const auto committed = ReadDump(committed_text);
    ASSERT_EQ(fresh.size(), committed.size()) << s.name;
    double worst = 0;
    for (const auto& [n, f] : committed) {
      const Frame& g = fresh.at(n);
      ASSERT_EQ(g.size(), f.size());
      for (std::size_t k = 0; k < f.size(); ++k) {
        for (double d :
             {g[k].x - f[k].x, g[k].y - f[k].y, g[k].vx - f[k].vx, g[k].vy - f[k].vy,
              g[k].om - f[k].om, g[k].fx - f[k].fx, g[k].fy - f[k].fy, g[k].tq - f[k].tq}) {
          worst = std::max(worst, std::abs(d));
        }
      }
    }
    EXPECT_LE(worst, 1e-12) << s.name << ": the deck no longer gives the committed reference";
  }
}

World WallWorld() {
  WorldParams p;
  p.lx = 6;
  p.periodic_x = true;
  p.walls = WallMode::kFixed;
  p.wall_disks = 6;
  p.wall_mass = 6;
  p.contact.mu = 1;
  std::vector<Particle> ps;
  const double d[4] = {1.0, 0.9, 0.8, 0.7};
  for (int k = 0; k < 8; ++k) {
    Particle q;
    q.radius = d[k % 4] / 2;
    q.mass = d[k % 4] * d[k % 4];
    q.x = 0.75 * k + 0.3;
    q.y = (k % 2 == 0 ? -0.6 : 0.6);
    q.vx = 0.01 * k;
    q.omega = -0.02 * k;
    ps.push_back(q);
  }
  auto w = World::Create(p, ps, -2, 2);
  EXPECT_TRUE(w.ok()) << w.status().ToString();
  w->Step(50);
  return std::move(*w);
}

TEST(LammpsData, WriteReadRoundTripsAWorld) {
  const World w = WallWorld();
  const LammpsData d = LammpsDataOfWorld(w, "round trip");
  ASSERT_EQ(d.atoms.size(), 8u + 12u);
  auto back = ParseLammpsData(FormatLammpsData(d));
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(FormatLammpsData(*back), FormatLammpsData(d));
  const auto grains = GrainsOfLammpsData(*back);
  ASSERT_EQ(grains.size(), 8u);
  for (std::uint32_t k = 0; k < 8; ++k) {
    const Particle a = w.ParticleById(k);
    EXPECT_EQ(grains[k].x, a.x - 6 * std::floor(a.x / 6));
    EXPECT_EQ(grains[k].y, a.y);
    EXPECT_EQ(grains[k].vx, a.vx);
    EXPECT_EQ(grains[k].omega, a.omega);
    EXPECT_EQ(grains[k].radius, a.radius);
    EXPECT_NEAR(grains[k].mass, a.mass, 1e-15 * a.mass);
    EXPECT_NEAR(grains[k].inertia, a.inertia, 1e-15 * a.inertia);
  }
  int bottom = 0, top = 0;
  for (const LammpsAtom& a : back->atoms) {
    bottom += a.type == 2 && a.y == -2;
    top += a.type == 3 && a.y == 2;
  }
  EXPECT_EQ(bottom, 6);
  EXPECT_EQ(top, 6);
}

TEST(LammpsData, BadInputIsNamed) {
  EXPECT_FALSE(ParseLammpsData("t\n\n2 atoms\n\nAtoms # sphere\n\n1 1 1 1 0 0 0\n").ok());
  auto r = ParseLammpsData("t\n\n1 atoms\n\nAtoms # sphere\n\n1 1 1 x 0 0 0\n");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("line 7"), std::string::npos) << r.status().message();
  EXPECT_FALSE(ParseLammpsData("t\n\n1 atoms\n\nBonds\n\n1 1 1 1 0 0 0\n").ok());
}

TEST(LammpsData, LammpsReadsOurFile) {
  if (!HaveLmp()) GTEST_SKIP() << "lmp is not installed (GS_WITH_LAMMPS=1 scripts/setup.sh)";
  gs::testing::TempDir tmp("gs-lammps");
  const World w = WallWorld();
  {
    std::ofstream f(tmp.File("packing.data"));
    f << FormatLammpsData(LammpsDataOfWorld(w, "grainsweep packing"));
  }
  {
    std::ofstream f(tmp.File("in.read"));
    f << "units lj\ndimension 2\natom_style sphere\nboundary p f p\ncomm_modify vel yes\n"
         "read_data packing.data\npair_style granular\n"
         "pair_coeff * * hooke 1 1 tangential linear_history 0.5 1 1 damping velocity\n"
         "compute m all property/atom mass\ncompute total all reduce sum c_m\n"
         "thermo_style custom step atoms c_total\nthermo_modify norm no\nrun 0\n";
  }
  const std::string cmd =
      "cd '" + tmp.File("") + "' && lmp -nocite -log log.txt -screen none -in in.read";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << ReadText(tmp.File("log.txt"));
  const std::string log = ReadText(tmp.File("log.txt"));
  double mass = 0;
  for (int k = 0; k < w.size(); ++k) mass += w.ParticleById(static_cast<std::uint32_t>(k)).mass;
  mass += 2 * w.params().wall_mass;
  const std::size_t at = log.find("Step Atoms c_total");
  ASSERT_NE(at, std::string::npos) << log;
  std::istringstream row(log.substr(log.find('\n', at) + 1));
  long step = -1, atoms = -1;
  double total = 0;
  row >> step >> atoms >> total;
  EXPECT_EQ(step, 0);
  EXPECT_EQ(atoms, 20);
  EXPECT_NEAR(total, mass, 1e-9 * mass);
}

}  // namespace
}  // namespace dem
