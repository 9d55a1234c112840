// The engine against LAMMPS: reference trajectories of tests/lammps (in.scene, run by
// make_references.py with Debian's lmp, committed as data/<scene>.ref), and an independent
// integrator of the seed's model written out below.
//
// Start-up: LAMMPS's velocity Verlet computes the forces F0 of the initial state (x0, v0) in its
// set-up (without advancing the springs) and opens with a half kick, u1 = v0 + F0 dt / 2m,
// x1 = x0 + u1 dt; from then on it is symplectic Euler in the half-step velocities u_n = v_{n-1/2}
// (forces from x_n and u_n), and its dump holds the full-step v_n = u_n + F_n dt / 2m. So the
// engine starts from (x1, u1), built here from Loads() of (x0, v0), and its state after n - 1
// steps is compared with frame n as (x_n, v_n - F_n dt / 2m, omega_n - T_n dt / 2I).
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
  double dt = 0, mu = 0, amp = 0, omega = 0;
  int steps = 0, every = 0;
};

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

// The scene's world, at the LAMMPS set-up state (x0, v0), drive off.
World MakeWorld(const Scene& s, const LammpsData& data, LeverArm arm) {
  WorldParams p;
  p.dt = s.dt;
  p.skin = 0.3;
  p.contact.mu = s.mu;
  p.contact.lever_arm = arm;
  p.periodic_x = s.bx == "p";
  p.periodic_y = s.by == "p" && s.kind != "walls";
  p.lx = data.xhi - data.xlo;
  p.ly = data.yhi - data.ylo;
  double yb = 0, yt = 0;
  if (s.kind == "walls") {
    p.walls = WallMode::kFixed;
    p.wall_disks = 0;
    for (const LammpsAtom& a : data.atoms) {
      if (a.type == 2) {
        ++p.wall_disks;
        yb = a.y;
      }
      if (a.type == 3) yt = a.y;
    }
    p.wall_diameter = 1.0;
    p.wall_mass = p.wall_disks;
  }
  std::vector<Particle> grains = GrainsOfLammpsData(data);
  for (Particle& g : grains) {  // in.scene sets m = d^2 exactly
    g.mass = 4 * g.radius * g.radius;
    g.inertia = 0;
  }
  auto w = World::Create(p, grains, yb, yt);
  EXPECT_TRUE(w.ok()) << w.status().ToString();
  return std::move(*w);
}

// LAMMPS's first half kick and drift, applied to a world at (x0, v0).
void StartLikeLammps(World* w, const Scene& s) {
  const std::vector<GrainLoad> f0 = w->Loads();
  for (int k = 0; k < w->size(); ++k) {
    Particle q = w->ParticleById(static_cast<std::uint32_t>(k));
    const double inertia = q.inertia;
    q.vx += f0[k].fx * (0.5 * s.dt) / q.mass;
    q.vy += f0[k].fy * (0.5 * s.dt) / q.mass;
    q.omega += f0[k].torque * (0.5 * s.dt) / inertia;
    q.x += q.vx * s.dt;
    q.y += q.vy * s.dt;
    ASSERT_TRUE(w->PlaceGrain(static_cast<std::uint32_t>(k), q).ok());
  }
  if (s.amp != 0) {
    Drive d;
    d.on = true;
    d.amplitude = s.amp;
    d.omega = s.omega;
    d.start_step = -1;  // engine step 0 is LAMMPS step 1
    w->SetDrive(d);
  }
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
    w->Step(n - 1 - done);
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
  World w = MakeWorld(s, *data, LeverArm::kContactPoint);
  StartLikeLammps(&w, s);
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
  World w = MakeWorld(s, *data, LeverArm::kRadius);
  StartLikeLammps(&w, s);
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
    World w = MakeWorld(s, *data, arm);
    StartLikeLammps(&w, s);
    Independent m = IndependentOf(w, s, arm == LeverArm::kContactPoint ? 0.5 : 0.0);
    double scale_x = 0, scale_v = 0, dev_x = 0, dev_v = 0;
    const int stride = s.every;
    for (int n = 0; n + stride < s.steps; n += stride) {
      w.Step(stride);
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

bool HaveLmp() {
  return std::system("command -v lmp > /dev/null 2>&1") == 0;
}

TEST(LammpsDeck, RegeneratedReferencesEqualTheCommittedOnes) {
  if (!HaveLmp()) GTEST_SKIP() << "lmp is not installed (GS_WITH_LAMMPS=1 scripts/setup.sh)";
  gs::testing::TempDir tmp("gs-lammps");
  for (const Scene& s : Scenes()) {
    const std::string out = tmp.File(s.name + ".ref");
    char cmd[2048];
    std::snprintf(cmd, sizeof cmd,
                  "cd '%s' && lmp -nocite -log none -screen none -in in.scene -var scene %s "
                  "-var bx %s -var by %s -var dt %.17g -var mu %.17g -var steps %d -var every %d "
                  "-var amp %.17g -var omega %.17g -var out '%s'",
                  kDir.c_str(), s.name.c_str(), s.bx.c_str(), s.by.c_str(), s.dt, s.mu, s.steps,
                  s.every, s.amp, s.omega, out.c_str());
    ASSERT_EQ(std::system(cmd), 0) << cmd;
    const auto fresh = ReadDump(ReadText(out));
    const auto committed = ReadDump(ReadText(kDir + "/data/" + s.name + ".ref"));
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
