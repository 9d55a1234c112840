#include "dem/world.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <initializer_list>
#include <numbers>
#include <type_traits>
#include <utility>

#include "base/bytes.h"
#include "contact_law.h"
#include "neighbor_list.h"
#include "pair_kernel.h"
#include "state_image.h"

namespace dem {
namespace {

constexpr int kWallSlots = 3;  // a grain can touch at most 3 disks of a row spaced ~d0
constexpr std::uint32_t kNoDisk = 0xffffffffu;

struct Accum {
  double sxx = 0, sxy = 0, syy = 0, r = 0, vn = 0, vt = 0;
  std::int64_t grain_contacts = 0, wall_contacts = 0;

  // One contact's share of the stress sums: branch (dx, dy), force (fx, fy), overlap.
  void AddContact(double dx, double dy, double fx, double fy, double delta) {
    sxx += dx * fx;
    syy += dy * fy;
    sxy += dx * fy + dy * fx;
    r += dx * fy - dy * fx;
    vn += delta * delta;
  }
};

}  // namespace

// The tangential springs of a pair list, bucketed by the smaller stable id of each pair, so
// that a rebuilt list finds its pairs' springs in O(1) each (a grain has a handful of contacts).
class SpringsById {
 public:
  void Collect(const PairList& pairs, const std::vector<std::uint32_t>& id) {
    start_.assign(id.size() + 1, 0);
    for (std::size_t k = 0; k < pairs.size(); ++k) {
      if (pairs.delta_t[k] != 0.0) ++start_[Low(id[pairs.i[k]], id[pairs.j[k]]) + 1];
    }
    for (std::size_t a = 0; a < id.size(); ++a) start_[a + 1] += start_[a];
    other_.resize(start_.back());
    spring_.resize(start_.back());
    fill_.assign(start_.begin(), start_.end() - 1);
    for (std::size_t k = 0; k < pairs.size(); ++k) {
      if (pairs.delta_t[k] == 0.0) continue;
      const std::uint32_t a = id[pairs.i[k]], b = id[pairs.j[k]];
      const std::uint32_t q = fill_[Low(a, b)]++;
      other_[q] = std::max(a, b);
      spring_[q] = pairs.delta_t[k];
    }
  }
  // The spring of the pair (a, b), 0 if it had none.
  double Find(std::uint32_t a, std::uint32_t b) const {
    const std::uint32_t lo = Low(a, b), hi = std::max(a, b);
    for (std::uint32_t q = start_[lo]; q < start_[lo + 1]; ++q) {
      if (other_[q] == hi) return spring_[q];
    }
    return 0.0;
  }
  // Empties the buckets (keeping their memory), so that copies of a world stay cheap.
  void Clear() {
    start_.clear();
    other_.clear();
    spring_.clear();
    fill_.clear();
  }

 private:
  static std::uint32_t Low(std::uint32_t a, std::uint32_t b) { return std::min(a, b); }
  std::vector<std::uint32_t> start_, other_, fill_;
  std::vector<double> spring_;
};

struct World::Impl {
  WorldParams p;
  // Particle state, slot order (re-sorted by cell at every neighbour rebuild).
  // What a contact reads of each grain and what it accumulates (pair_kernel.h); everything
  // else stays SoA.
  using Body = kernel::Body;
  using Load = kernel::Load;
  std::vector<Body> body;
  std::vector<Load> load;
  std::vector<double> inv_mass, inv_inertia, mass, inertia;
  std::vector<double> sx, sy, srad;  // scratch copies of x, y, radius for the neighbour builder
  std::vector<std::uint32_t> id;
  std::vector<std::uint32_t> slot_of_id;
  // Verlet list and the positions it was built at.
  PairList pairs;
  std::vector<double> x_ref, y_ref;
  double wall_y_ref[2] = {0, 0};
  bool needs_rebuild = true;
  // The integrator zeroes the loads as it reads them, for the next force pass.
  bool loads_zero = false;
  std::int64_t rebuilds = 0;
  // Grains near each wall, and per candidate up to kWallSlots (disk, delta_t) histories.
  std::vector<std::uint32_t> wall_cand[2];
  std::vector<std::uint32_t> wall_disk[2];
  std::vector<double> wall_hist[2];
  WallState wall[2];
  double wall_f[2][2] = {{0, 0}, {0, 0}};  // force of grains on wall side: x, y
  Drive drive;
  std::int64_t step = 0;
  double time = 0;
  double grain_area = 0;
  NeighborBuilder builder;
  SpringsById springs;
  std::vector<std::uint32_t> order_scratch;
  std::vector<double> permute_scratch;

  int n() const { return static_cast<int>(body.size()); }
  bool has_walls() const { return p.walls != WallMode::kNone; }
  double wall_spacing() const { return p.lx / p.wall_disks; }
  double wall_radius() const { return 0.5 * p.wall_diameter; }
  double box_ly() const { return has_walls() ? wall[1].y - wall[0].y : p.ly; }
  double volume() const {
    const double ly = box_ly();
    return (p.lx > 0 ? p.lx : 1.0) * (ly > 0 ? ly : 1.0);
  }
  BoxGeometry box() const { return {p.lx, p.ly, p.periodic_x, p.periodic_y}; }

  void Rebuild();
  void Permute(const std::vector<std::uint32_t>& order);
  void UpdateDriveWalls();
  template <bool kFriction, bool kObserve>
  void Forces(Accum* acc);
  template <bool kFriction, bool kObserve>
  void WallForces(int side, Accum* acc);
  bool Integrate();
  void ForcePass(Accum* acc, bool observe);
  Observables Finish(const Accum& acc) const;
  void CollectContacts(std::vector<ContactRecord>* out) const;
};

namespace {

template <class T>
void ApplyOrder(std::vector<T>& v, const std::vector<std::uint32_t>& order,
                std::vector<T>& scratch) {
  scratch.resize(v.size());
  for (std::size_t k = 0; k < order.size(); ++k) scratch[k] = v[order[k]];
  v.swap(scratch);
}

// v if keep, else +0.0, without a branch.
double KeepIf(bool keep, double v) {
  std::uint64_t bits;
  std::memcpy(&bits, &v, sizeof bits);
  bits &= -static_cast<std::uint64_t>(keep);
  std::memcpy(&v, &bits, sizeof bits);
  return v;
}

}  // namespace

void World::Impl::Permute(const std::vector<std::uint32_t>& order) {
  for (auto* v : {&inv_mass, &inv_inertia, &mass, &inertia}) ApplyOrder(*v, order, permute_scratch);
  std::vector<Body> body_scratch;
  ApplyOrder(body, order, body_scratch);
  std::vector<std::uint32_t> scratch;
  ApplyOrder(id, order, scratch);
  for (int k = 0; k < n(); ++k) slot_of_id[id[k]] = static_cast<std::uint32_t>(k);
}

void World::Impl::Rebuild() {
  // History of touching pairs, keyed by stable ids so it survives the re-sort.
  springs.Collect(pairs, id);
  struct WallHist {
    std::uint64_t key;  // side, id
    std::uint32_t disk;
    double delta_t;
  };
  std::vector<WallHist> old_wall;
  for (int s = 0; s < 2; ++s) {
    for (std::size_t c = 0; c < wall_cand[s].size(); ++c) {
      for (int m = 0; m < kWallSlots; ++m) {
        const std::size_t k = c * kWallSlots + m;
        if (wall_disk[s][k] != kNoDisk) {
          old_wall.push_back({(static_cast<std::uint64_t>(s) << 32) | id[wall_cand[s][c]],
                              wall_disk[s][k], wall_hist[s][k]});
        }
      }
    }
  }
  std::stable_sort(old_wall.begin(), old_wall.end(),
                   [](const WallHist& a, const WallHist& b) { return a.key < b.key; });

  if (p.periodic_x) {
    for (auto& b : body) b.x -= p.lx * std::floor(b.x / p.lx);
  }
  if (p.periodic_y) {
    for (auto& b : body) b.y -= p.ly * std::floor(b.y / p.ly);
  }
  auto extract = [&] {
    sx.resize(body.size());
    sy.resize(body.size());
    srad.resize(body.size());
    for (std::size_t k = 0; k < body.size(); ++k) {
      sx[k] = body[k].x;
      sy[k] = body[k].y;
      srad[k] = body[k].rad;
    }
  };
  extract();
  double max_radius = 0;
  for (double r : srad) max_radius = std::max(max_radius, r);
  builder.SortOrder(sx, sy, max_radius, p.skin, box(), &order_scratch);
  Permute(order_scratch);
  extract();
  builder.Build(sx, sy, srad, p.skin, box(), &pairs);
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    pairs.delta_t[k] = springs.Find(id[pairs.i[k]], id[pairs.j[k]]);
  }
  springs.Clear();

  if (has_walls()) {
    const double reach = wall_radius() + p.skin;
    for (int s = 0; s < 2; ++s) {
      wall_cand[s].clear();
      for (int k = 0; k < n(); ++k) {
        if (std::abs(body[k].y - wall[s].y) < body[k].rad + reach) {
          wall_cand[s].push_back(static_cast<std::uint32_t>(k));
        }
      }
      wall_disk[s].assign(wall_cand[s].size() * kWallSlots, kNoDisk);
      wall_hist[s].assign(wall_cand[s].size() * kWallSlots, 0.0);
      for (std::size_t c = 0; c < wall_cand[s].size(); ++c) {
        const std::uint64_t key = (static_cast<std::uint64_t>(s) << 32) | id[wall_cand[s][c]];
        auto it = std::lower_bound(old_wall.begin(), old_wall.end(), key,
                                   [](const WallHist& a, std::uint64_t k) { return a.key < k; });
        for (int m = 0; m < kWallSlots && it != old_wall.end() && it->key == key; ++m, ++it) {
          wall_disk[s][c * kWallSlots + m] = it->disk;
          wall_hist[s][c * kWallSlots + m] = it->delta_t;
        }
      }
      wall_y_ref[s] = wall[s].y;
    }
  }
  x_ref = sx;
  y_ref = sy;
  needs_rebuild = false;
  ++rebuilds;
}

void World::Impl::UpdateDriveWalls() {
  if (!drive.on) return;  // x and vx stay as set (SetDrive, SetWall)
  auto offset = [&](std::int64_t s) {
    return drive.amplitude *
           std::sin(drive.omega * static_cast<double>(s - drive.start_step) * p.dt);
  };
  const double now = offset(step);
  // Backward difference: the velocity that moved the row from step-1 to step, the same
  // meaning the grains' velocities have under symplectic Euler.
  const double vel = step > drive.start_step ? (now - offset(step - 1)) / p.dt : 0.0;
  wall[1].x = now;
  wall[1].vx = vel;
  wall[0].x = -now;
  wall[0].vx = -vel;
}

template <bool kFriction, bool kObserve>
void World::Impl::Forces(Accum* acc) {
  const ContactLaw law(p.contact, p.dt);
  const double lx = p.lx, ly = p.ly;
  const std::size_t np = pairs.size();
  const std::uint32_t* pi = pairs.i.data();
  const std::uint32_t* pj = pairs.j.data();
  const std::int8_t* imx = pairs.image_x.data();
  const std::int8_t* imy = pairs.image_y.data();
  double* hist = pairs.delta_t.data();
  const Body* bd = body.data();
  Load* ld = load.data();
  // Two passes per block of pairs. About 40% of listed pairs do not touch, in no pattern a
  // branch predictor can hold beyond a few thousand grains (and the pattern changes under
  // shear and at every rebuild), so the touch test is done without branches first, listing the
  // touching pairs; the contact law (pair_kernel.h) then computes their forces and adds them
  // into the loads in list order, so the bits are those of a plain loop.
  const kernel::PairView view{pi, pj, hist, bd};
  const bool avx2 = kernel::ActiveKernel() == ForceKernel::kAvx2;
  kernel::TouchBlock tb;
  for (std::size_t k0 = 0; k0 < np; k0 += kernel::kBlock) {
    const std::size_t k1 = std::min(np, k0 + kernel::kBlock);
    tb.n = 0;
    std::size_t k = k0;
    if (avx2) k = kernel::TouchAvx2<kFriction>(view, imx, imy, lx, ly, k0, k1, &tb);
    std::size_t nt = tb.n;
    for (; k < k1; ++k) {
      const Body& bi = bd[pi[k]];
      const Body& bj = bd[pj[k]];
      const double dx = bi.x - bj.x + imx[k] * lx;
      const double dy = bi.y - bj.y + imy[k] * ly;
      const double r2 = dx * dx + dy * dy;
      const double sr = bi.rad + bj.rad;
      const bool t = r2 < sr * sr;
      tb.k[nt] = static_cast<std::uint32_t>(k);
      tb.i[nt] = pi[k];
      tb.j[nt] = pj[k];
      tb.dx[nt] = dx;
      tb.dy[nt] = dy;
      tb.r2[nt] = r2;
      nt += t;
      if constexpr (kFriction) hist[k] = KeepIf(t, hist[k]);
    }
    tb.n = nt;
    std::size_t done = 0;
    if (avx2) done = kernel::LawAddAvx2<kFriction, kObserve>(law, view, &tb, ld);
    kernel::LawAddScalar<kFriction, kObserve>(law, view, &tb, done, ld);
    if constexpr (kObserve) {
      for (std::size_t c = 0; c < nt; ++c) {
        const kernel::PairLoad& pl = tb.load[c];
        acc->AddContact(tb.dx[c], tb.dy[c], pl.fx, pl.fy, tb.delta[c]);
        if constexpr (kFriction) acc->vt += hist[tb.k[c]] * hist[tb.k[c]];
        ++acc->grain_contacts;
      }
    }
  }
}

template <bool kFriction, bool kObserve>
void World::Impl::WallForces(int side, Accum* acc) {
  const ContactLaw law(p.contact, p.dt);
  const double spacing = wall_spacing(), rw = wall_radius();
  const WallState& w = wall[side];
  const auto nw = static_cast<std::int64_t>(p.wall_disks);
  double wfx = 0, wfy = 0;
  std::uint32_t new_disk[kWallSlots];
  double new_hist[kWallSlots];
  const std::vector<std::uint32_t>& cand = wall_cand[side];
  std::uint32_t* disks = wall_disk[side].data();
  double* hists = wall_hist[side].data();
  for (std::size_t ci = 0; ci < cand.size(); ++ci) {
    const std::uint32_t i = cand[ci];
    const Body& bi = body[i];
    Load& li = load[i];
    const double u = bi.x - w.x;
    const double dy = bi.y - w.y;
    const auto q = static_cast<std::int64_t>(std::floor(u / spacing));
    int m_new = 0;
    for (std::int64_t kd = q - 1; kd <= q + 1; ++kd) {
      const double dx = u - (static_cast<double>(kd) + 0.5) * spacing;
      const double r2 = dx * dx + dy * dy;
      const double sr = bi.rad + rw;
      if (r2 >= sr * sr) continue;
      const double r = std::sqrt(r2);
      const double nx = dx / r, ny = dy / r;
      const double delta = sr - r;
      const double dvx = bi.vx - w.vx, dvy = bi.vy - w.vy;
      const double fn = law.Normal(delta, dvx * nx + dvy * ny);
      double ft = 0;
      const auto disk = static_cast<std::uint32_t>(((kd % nw) + nw) % nw);
      if constexpr (kFriction) {
        double ht = 0;
        for (int m = 0; m < kWallSlots; ++m) {
          if (disks[ci * kWallSlots + m] == disk) ht = hists[ci * kWallSlots + m];
        }
        const double ct = dvy * nx - dvx * ny - bi.rad * bi.om;
        ft = law.Tangential(fn, ct, &ht);
        new_disk[m_new] = disk;
        new_hist[m_new] = ht;
        ++m_new;
        li.tq -= law.Arm(bi.rad, delta) * ft;
        if constexpr (kObserve) acc->vt += ht * ht;
      }
      const double fxk = fn * nx - ft * ny;
      const double fyk = fn * ny + ft * nx;
      li.fx += fxk;
      li.fy += fyk;
      wfx -= fxk;
      wfy -= fyk;
      if constexpr (kObserve) {
        acc->AddContact(dx, dy, fxk, fyk, delta);
        ++acc->wall_contacts;
      }
    }
    if constexpr (kFriction) {
      for (int m = 0; m < kWallSlots; ++m) {
        disks[ci * kWallSlots + m] = m < m_new ? new_disk[m] : kNoDisk;
        hists[ci * kWallSlots + m] = m < m_new ? new_hist[m] : 0.0;
      }
    }
  }
  wall_f[side][0] = wfx;
  wall_f[side][1] = wfy;
}

void World::Impl::ForcePass(Accum* acc, bool observe) {
  if (needs_rebuild) Rebuild();
  UpdateDriveWalls();
  if (!loads_zero) std::fill(load.begin(), load.end(), Load{0, 0, 0, 0});
  loads_zero = false;
  const bool friction = p.contact.mu > 0;
  if (friction) {
    observe ? Forces<true, true>(acc) : Forces<true, false>(acc);
  } else {
    observe ? Forces<false, true>(acc) : Forces<false, false>(acc);
  }
  if (has_walls()) {
    for (int s = 0; s < 2; ++s) {
      if (friction) {
        observe ? WallForces<true, true>(s, acc) : WallForces<true, false>(s, acc);
      } else {
        observe ? WallForces<false, true>(s, acc) : WallForces<false, false>(s, acc);
      }
    }
  }
}

bool World::Impl::Integrate() {
  const double dt = p.dt;
  const double half_skin2 = 0.25 * p.skin * p.skin;
  const auto nn = static_cast<std::size_t>(n());
  const double max_d2 =
      kernel::ActiveKernel() == ForceKernel::kAvx2
          ? kernel::IntegrateAvx2(dt, inv_mass.data(), inv_inertia.data(), x_ref.data(),
                                  y_ref.data(), load.data(), body.data(), nn)
          : kernel::IntegrateScalar(dt, inv_mass.data(), inv_inertia.data(), x_ref.data(),
                                    y_ref.data(), load.data(), body.data(), nn);
  loads_zero = true;
  bool rebuild = max_d2 > half_skin2;
  if (p.walls == WallMode::kPressure) {
    for (int s = 0; s < 2; ++s) {
      const double sign = s == 1 ? 1.0 : -1.0;
      // Outward push of the grains per length: +Fy on the top wall, -Fy on the bottom one.
      const double pw = sign * wall_f[s][1] / p.lx;
      const double force = sign * (pw - p.pressure) * p.lx - p.wall_damping * wall[s].vy;
      wall[s].vy += force / p.wall_mass * dt;
      wall[s].y += wall[s].vy * dt;
      if (std::abs(wall[s].y - wall_y_ref[s]) > 0.5 * p.skin) rebuild = true;
    }
  }
  ++step;
  time += dt;
  return rebuild;
}

Observables World::Impl::Finish(const Accum& acc) const {
  Observables o;
  const double v = volume();
  o.sigma_xx = -acc.sxx / v;
  o.sigma_yy = -acc.syy / v;
  o.sigma_xy = -acc.sxy / (2 * v);
  o.coupled_stress = acc.r / v;
  o.vn = p.contact.kn * acc.vn;
  o.vt = 0.5 * p.contact.kt * acc.vt;
  o.grain_contacts = acc.grain_contacts;
  o.wall_contacts = acc.wall_contacts;
  o.z = n() > 0 ? static_cast<double>(2 * acc.grain_contacts + acc.wall_contacts) / n() : 0;
  if (has_walls()) {
    o.pw_top = wall_f[1][1] / p.lx;
    o.pw_bottom = -wall_f[0][1] / p.lx;
    o.wall_fx_top = wall_f[1][0];
    o.wall_fx_bottom = wall_f[0][0];
    o.ly = box_ly();
    o.phi = grain_area / (p.lx * (o.ly - p.wall_diameter));
  } else {
    o.ly = p.ly;
    o.phi = p.lx * p.ly > 0 ? grain_area / (p.lx * p.ly) : 0;
  }
  double ke = 0;
  for (int k = 0; k < n(); ++k) {
    const Body& b = body[k];
    ke += 0.5 * mass[k] * (b.vx * b.vx + b.vy * b.vy) + 0.5 * inertia[k] * b.om * b.om;
  }
  o.kinetic = ke;
  return o;
}

namespace {

// What Create and Load both require of the parameters.
base::Status CheckParams(const WorldParams& params) {
  const ContactParams& c = params.contact;
  auto finite_nonneg = [](double v) { return std::isfinite(v) && v >= 0; };
  auto finite_pos = [](double v) { return std::isfinite(v) && v > 0; };
  if (!finite_pos(c.kn)) return base::Status::InvalidArgument("contact.kn must be > 0");
  if (!finite_nonneg(c.eta_n) || !finite_nonneg(c.eta_t) || !finite_nonneg(c.mu)) {
    return base::Status::InvalidArgument("contact: eta_n, eta_t and mu must be finite and >= 0");
  }
  if (!std::isfinite(c.kt) || (c.mu > 0 && !(c.kt > 0)))
    return base::Status::InvalidArgument("contact.kt must be finite, and > 0 when mu > 0");
  if (c.lever_arm != LeverArm::kRadius && c.lever_arm != LeverArm::kContactPoint)
    return base::Status::InvalidArgument("contact.lever_arm is neither radius nor contact_point");
  if (!finite_pos(params.dt)) return base::Status::InvalidArgument("dt must be > 0");
  if (!finite_pos(params.skin)) return base::Status::InvalidArgument("skin must be > 0");
  if (!std::isfinite(params.lx) || !std::isfinite(params.ly))
    return base::Status::InvalidArgument("lx and ly must be finite");
  if (params.periodic_x && !(params.lx > 0)) return base::Status::InvalidArgument("lx must be > 0");
  if (params.periodic_y && !(params.ly > 0)) return base::Status::InvalidArgument("ly must be > 0");
  if (!finite_pos(params.wall_diameter) || !std::isfinite(params.wall_mass) ||
      !finite_nonneg(params.wall_damping) || !std::isfinite(params.pressure)) {
    return base::Status::InvalidArgument(
        "wall_diameter must be > 0, wall_damping >= 0, wall_mass and pressure finite");
  }
  if (params.walls != WallMode::kNone) {
    if (params.periodic_y) return base::Status::InvalidArgument("walls need a non-periodic y");
    if (!params.periodic_x) return base::Status::InvalidArgument("walls need a periodic x");
    if (params.wall_disks < 1) return base::Status::InvalidArgument("wall_disks must be >= 1");
    if (!(params.wall_mass > 0)) return base::Status::InvalidArgument("wall_mass must be > 0");
  }
  return base::Status::Ok();
}

}  // namespace

// ---------------------------------------------------------------------------------------------

World::World() : impl_(std::make_unique<Impl>()) {}
World::World(World&&) noexcept = default;
World& World::operator=(World&&) noexcept = default;
World::World(const World& o) : impl_(std::make_unique<Impl>(*o.impl_)) {}
World& World::operator=(const World& o) {
  if (this != &o) impl_ = std::make_unique<Impl>(*o.impl_);
  return *this;
}
World::~World() = default;

base::Result<World> World::Create(const WorldParams& params, std::span<const Particle> particles,
                                  double wall_y_bottom, double wall_y_top) {
  GS_RETURN_IF_ERROR(CheckParams(params));
  if (params.walls != WallMode::kNone && !(wall_y_top > wall_y_bottom))
    return base::Status::InvalidArgument("wall_y_top <= wall_y_bottom");
  if (particles.empty()) return base::Status::InvalidArgument("no particles");
  World w;
  Impl& m = *w.impl_;
  m.p = params;
  const std::size_t n = particles.size();
  double max_r = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const Particle& q = particles[k];
    if (!(std::isfinite(q.x) && std::isfinite(q.y) && std::isfinite(q.vx) && std::isfinite(q.vy) &&
          std::isfinite(q.omega))) {
      return base::Status::InvalidArgument("particle " + std::to_string(k) + " is not finite");
    }
    if (!(q.radius > 0 && q.mass > 0)) {
      return base::Status::InvalidArgument("particle " + std::to_string(k) +
                                           " needs radius, mass > 0");
    }
    max_r = std::max(max_r, q.radius);
    m.body.push_back({q.x, q.y, q.vx, q.vy, q.omega, q.radius});
    m.mass.push_back(q.mass);
    const double inertia = q.inertia > 0 ? q.inertia : q.mass * (2 * q.radius) * (2 * q.radius) / 8;
    m.inertia.push_back(inertia);
    m.inv_mass.push_back(1.0 / q.mass);
    m.inv_inertia.push_back(1.0 / inertia);
    m.id.push_back(static_cast<std::uint32_t>(k));
    m.grain_area += std::numbers::pi * q.radius * q.radius;
  }
  const double reach = 2 * (2 * max_r + params.skin);
  if (params.periodic_x && params.lx < reach) return base::Status::InvalidArgument("lx too small");
  if (params.periodic_y && params.ly < reach) return base::Status::InvalidArgument("ly too small");
  m.load.assign(n, Impl::Load{0, 0, 0, 0});
  m.slot_of_id.resize(n);
  for (std::size_t k = 0; k < n; ++k) m.slot_of_id[k] = static_cast<std::uint32_t>(k);
  m.wall[0].y = wall_y_bottom;
  m.wall[1].y = wall_y_top;
  return w;
}

void World::Step(std::int64_t n) {
  Impl& m = *impl_;
  Accum acc;
  for (std::int64_t s = 0; s < n; ++s) {
    m.ForcePass(&acc, false);
    if (m.Integrate()) m.needs_rebuild = true;
  }
}

Observables World::StepObserved() {
  Impl& m = *impl_;
  Accum acc;
  m.ForcePass(&acc, true);
  Observables o = m.Finish(acc);
  if (m.Integrate()) m.needs_rebuild = true;
  return o;
}

Observables World::Measure() const {
  // A copy keeps the measurement from touching the state (history updates, rebuilds).
  Impl copy = *impl_;
  Accum acc;
  copy.ForcePass(&acc, true);
  return copy.Finish(acc);
}

void World::Impl::CollectContacts(std::vector<ContactRecord>* out) const {
  Impl copy = *this;
  Accum acc;
  copy.ForcePass(&acc, false);
  const double mu = p.contact.mu;
  const ContactLaw law(p.contact, p.dt);
  for (std::size_t k = 0; k < copy.pairs.size(); ++k) {
    const std::uint32_t i = copy.pairs.i[k], j = copy.pairs.j[k];
    const double dx = copy.body[i].x - copy.body[j].x + copy.pairs.image_x[k] * p.lx;
    const double dy = copy.body[i].y - copy.body[j].y + copy.pairs.image_y[k] * p.ly;
    const double sr = copy.body[i].rad + copy.body[j].rad;
    const double r = std::sqrt(dx * dx + dy * dy);
    if (r >= sr) continue;
    const double nx = dx / r, ny = dy / r;
    const double dvx = copy.body[i].vx - copy.body[j].vx, dvy = copy.body[i].vy - copy.body[j].vy;
    const double fn = law.Normal(sr - r, dvx * nx + dvy * ny);
    double ft = 0;
    if (mu > 0) {
      const double ct = dvy * nx - dvx * ny -
                        (copy.body[i].rad * copy.body[i].om + copy.body[j].rad * copy.body[j].om);
      ft = law.ReportedTangential(fn, ct, copy.pairs.delta_t[k]);
    }
    out->push_back({copy.id[i], copy.id[j], nx, ny, fn, ft});
  }
  if (!has_walls()) return;
  const auto n_grains = static_cast<std::uint32_t>(n());
  for (int s = 0; s < 2; ++s) {
    const WallState& w = copy.wall[s];
    for (std::size_t ci = 0; ci < copy.wall_cand[s].size(); ++ci) {
      const std::uint32_t i = copy.wall_cand[s][ci];
      const double u = copy.body[i].x - w.x, dy = copy.body[i].y - w.y;
      const auto q = static_cast<std::int64_t>(std::floor(u / wall_spacing()));
      for (std::int64_t kd = q - 1; kd <= q + 1; ++kd) {
        const double dx = u - (static_cast<double>(kd) + 0.5) * wall_spacing();
        const double sr = copy.body[i].rad + wall_radius();
        const double r = std::sqrt(dx * dx + dy * dy);
        if (r >= sr) continue;
        const double nx = dx / r, ny = dy / r;
        const double dvx = copy.body[i].vx - w.vx, dvy = copy.body[i].vy - w.vy;
        const double fn = law.Normal(sr - r, dvx * nx + dvy * ny);
        const auto nw = static_cast<std::int64_t>(p.wall_disks);
        const auto disk = static_cast<std::uint32_t>(((kd % nw) + nw) % nw);
        double ft = 0;
        if (mu > 0) {
          double ht = 0;
          for (int m = 0; m < kWallSlots; ++m) {
            if (copy.wall_disk[s][ci * kWallSlots + m] == disk) {
              ht = copy.wall_hist[s][ci * kWallSlots + m];
            }
          }
          const double ct = dvy * nx - dvx * ny - copy.body[i].rad * copy.body[i].om;
          ft = law.ReportedTangential(fn, ct, ht);
        }
        out->push_back({copy.id[i], n_grains + static_cast<std::uint32_t>(s * p.wall_disks) + disk,
                        nx, ny, fn, ft});
      }
    }
  }
}

std::vector<ContactRecord> World::Contacts() const {
  std::vector<ContactRecord> out;
  impl_->CollectContacts(&out);
  return out;
}

std::vector<SpringRecord> World::Springs() const {
  const Impl& m = *impl_;
  std::vector<SpringRecord> out;
  for (std::size_t k = 0; k < m.pairs.size(); ++k) {
    if (m.pairs.delta_t[k] == 0.0) continue;
    const std::uint32_t a = m.id[m.pairs.i[k]], b = m.id[m.pairs.j[k]];
    out.push_back({std::min(a, b), std::max(a, b), m.pairs.delta_t[k]});
  }
  const auto n_grains = static_cast<std::uint32_t>(m.n());
  for (int s = 0; s < 2; ++s) {
    for (std::size_t c = 0; c < m.wall_cand[s].size(); ++c) {
      for (int q = 0; q < kWallSlots; ++q) {
        const std::size_t k = c * kWallSlots + q;
        if (m.wall_disk[s][k] == kNoDisk || m.wall_hist[s][k] == 0.0) continue;
        out.push_back(
            {m.id[m.wall_cand[s][c]],
             n_grains + static_cast<std::uint32_t>(s * m.p.wall_disks) + m.wall_disk[s][k],
             m.wall_hist[s][k]});
      }
    }
  }
  std::sort(out.begin(), out.end(), [](const SpringRecord& a, const SpringRecord& b) {
    return a.i != b.i ? a.i < b.i : a.j < b.j;
  });
  return out;
}

std::vector<GrainLoad> World::Loads() const {
  Impl copy = *impl_;
  Accum acc;
  copy.ForcePass(&acc, false);
  std::vector<GrainLoad> out(copy.body.size());
  for (int k = 0; k < copy.n(); ++k) {
    out[copy.id[k]] = {copy.load[k].fx, copy.load[k].fy, copy.load[k].tq};
  }
  return out;
}

base::Status World::PlaceGrain(std::uint32_t pid, const Particle& q) {
  Impl& m = *impl_;
  if (pid >= static_cast<std::uint32_t>(m.n()))
    return base::Status::InvalidArgument("grain " + std::to_string(pid) + " does not exist");
  if (!(std::isfinite(q.x) && std::isfinite(q.y) && std::isfinite(q.vx) && std::isfinite(q.vy) &&
        std::isfinite(q.omega)))
    return base::Status::InvalidArgument("grain " + std::to_string(pid) + ": a non-finite state");
  Impl::Body& b = m.body[m.slot_of_id[pid]];
  b.x = q.x;
  b.y = q.y;
  b.vx = q.vx;
  b.vy = q.vy;
  b.om = q.omega;
  m.needs_rebuild = true;
  return base::Status::Ok();
}

base::Status World::SetSpring(std::uint32_t i, std::uint32_t j, double delta_t) {
  Impl& m = *impl_;
  const auto n = static_cast<std::uint32_t>(m.n());
  const std::string which = "contact (" + std::to_string(i) + ", " + std::to_string(j) + ")";
  if (!std::isfinite(delta_t))
    return base::Status::InvalidArgument(which + ": a non-finite spring");
  if (i >= n || i == j) return base::Status::InvalidArgument(which + " names no grain i");
  if (m.needs_rebuild) m.Rebuild();
  if (j < n) {
    for (std::size_t k = 0; k < m.pairs.size(); ++k) {
      const std::uint32_t a = m.id[m.pairs.i[k]], b = m.id[m.pairs.j[k]];
      if ((a == i && b == j) || (a == j && b == i)) {
        m.pairs.delta_t[k] = delta_t;
        return base::Status::Ok();
      }
    }
    return base::Status::NotFound(which + " is not within the neighbour reach");
  }
  const std::uint32_t nw = static_cast<std::uint32_t>(std::max(m.p.wall_disks, 0));
  if (!m.has_walls() || j >= n + 2 * nw)
    return base::Status::InvalidArgument(which + " names no wall disk");
  const int side = j - n >= nw ? 1 : 0;
  const std::uint32_t disk = (j - n) % nw;
  const std::uint32_t slot = m.slot_of_id[i];
  const std::vector<std::uint32_t>& cand = m.wall_cand[side];
  for (std::size_t c = 0; c < cand.size(); ++c) {
    if (cand[c] != slot) continue;
    int free = -1;
    for (int q = kWallSlots - 1; q >= 0; --q) {
      const std::size_t k = c * kWallSlots + q;
      if (m.wall_disk[side][k] == disk) {
        m.wall_hist[side][k] = delta_t;
        return base::Status::Ok();
      }
      if (m.wall_disk[side][k] == kNoDisk) free = q;
    }
    if (free < 0) return base::Status::ResourceExhausted(which + ": no free wall history slot");
    m.wall_disk[side][c * kWallSlots + free] = disk;
    m.wall_hist[side][c * kWallSlots + free] = delta_t;
    return base::Status::Ok();
  }
  return base::Status::NotFound(which + " is not within the wall's reach");
}

void World::SetWall(int side, const WallState& state) {
  impl_->wall[side] = state;
  impl_->needs_rebuild = true;
}

Particle World::WallDisk(int side, int k) const {
  const Impl& m = *impl_;
  const WallState& w = m.wall[side];
  Particle out;
  out.x = w.x + (k + 0.5) * m.wall_spacing();
  out.y = w.y;
  out.vx = w.vx;
  out.vy = w.vy;
  out.radius = m.wall_radius();
  out.mass = m.p.wall_mass;
  return out;
}

base::Status World::CheckHealth(double max_speed) const {
  const Impl& m = *impl_;
  const double max2 = max_speed * max_speed;
  for (int k = 0; k < m.n(); ++k) {
    const Impl::Body& b = m.body[k];
    const double v2 = b.vx * b.vx + b.vy * b.vy;
    auto who = [&] { return "particle " + std::to_string(m.id[k]); };
    if (!std::isfinite(b.x) || !std::isfinite(b.y) || !std::isfinite(v2) || !std::isfinite(b.om)) {
      return base::Status::Internal(who() + " has a non-finite state at step " +
                                    std::to_string(m.step));
    }
    if (v2 > max2) {
      return base::Status::Internal(who() + " moves at " + std::to_string(std::sqrt(v2)) + " > " +
                                    std::to_string(max_speed) + " (blow-up) at step " +
                                    std::to_string(m.step));
    }
    // The rim speed |omega| r enters a contact's slip velocity c_t exactly as v does, so it gets
    // the same bound. It catches the collective spin mode of crystalline clusters at too large
    // a dt (DESIGN.md, integrator), which grows while the centres barely move.
    const double rim = std::abs(b.om) * b.rad;
    if (rim > max_speed) {
      return base::Status::Internal(who() + " spins at |omega| r = " + std::to_string(rim) + " > " +
                                    std::to_string(max_speed) +
                                    " (spin instability: dt too large?) at step " +
                                    std::to_string(m.step));
    }
  }
  for (int s = 0; s < 2; ++s) {
    if (!std::isfinite(m.wall[s].y) || !std::isfinite(m.wall[s].vy)) {
      return base::Status::Internal("wall has a non-finite state at step " +
                                    std::to_string(m.step));
    }
  }
  if (m.has_walls()) {
    for (int k = 0; k < m.n(); ++k) {
      if (m.body[k].y < m.wall[0].y || m.body[k].y > m.wall[1].y) {
        return base::Status::Internal("particle " + std::to_string(m.id[k]) +
                                      " escaped through a wall at step " + std::to_string(m.step));
      }
    }
  }
  return base::Status::Ok();
}

int World::size() const {
  return impl_->n();
}

Particle World::ParticleById(std::uint32_t pid) const {
  const Impl& m = *impl_;
  const std::uint32_t k = m.slot_of_id[pid];
  return {m.body[k].x,  m.body[k].y,   m.body[k].vx, m.body[k].vy,
          m.body[k].om, m.body[k].rad, m.mass[k],    m.inertia[k]};
}

std::vector<Particle> World::ParticlesById() const {
  std::vector<Particle> out;
  out.reserve(size());
  for (int k = 0; k < size(); ++k) out.push_back(ParticleById(static_cast<std::uint32_t>(k)));
  return out;
}

const WorldParams& World::params() const {
  return impl_->p;
}
WallState World::wall(int side) const {
  return impl_->wall[side];
}
void World::CountStartStep() {
  ++impl_->step;
  impl_->time += impl_->p.dt;
}

std::int64_t World::step_count() const {
  return impl_->step;
}
double World::time() const {
  return impl_->time;
}
double World::grain_area() const {
  return impl_->grain_area;
}
const Drive& World::drive() const {
  return impl_->drive;
}
std::int64_t World::neighbor_rebuilds() const {
  return impl_->rebuilds;
}
std::size_t World::neighbor_pairs() const {
  return impl_->pairs.size();
}

void World::SetFriction(double mu) {
  impl_->p.contact.mu = mu;
  // A frictionless stage leaves no tangential springs behind.
  if (mu == 0) {
    std::fill(impl_->pairs.delta_t.begin(), impl_->pairs.delta_t.end(), 0.0);
    for (int s = 0; s < 2; ++s) {
      std::fill(impl_->wall_hist[s].begin(), impl_->wall_hist[s].end(), 0.0);
      std::fill(impl_->wall_disk[s].begin(), impl_->wall_disk[s].end(), kNoDisk);
    }
  }
}
void World::SetLeverArm(LeverArm arm) {
  impl_->p.contact.lever_arm = arm;
}
void World::SetContactParams(const ContactParams& contact) {
  const double mu = contact.mu;
  impl_->p.contact = contact;
  SetFriction(mu);
}
void World::SetWallMode(WallMode mode) {
  if (mode != WallMode::kPressure) impl_->wall[0].vy = impl_->wall[1].vy = 0;
  impl_->p.walls = mode;
}
void World::SetPressure(double pressure) {
  impl_->p.pressure = pressure;
}
void World::SetDrive(const Drive& drive) {
  impl_->drive = drive;
  if (!drive.on) impl_->wall[0].vx = impl_->wall[1].vx = 0;
}
void World::SetDt(double dt) {
  impl_->p.dt = dt;
}
void World::GrowRadii(double delta) {
  Impl& m = *impl_;
  m.grain_area = 0;
  for (auto& b : m.body) {
    b.rad += delta;
    m.grain_area += std::numbers::pi * b.rad * b.rad;
  }
  m.needs_rebuild = true;
}
void World::SetRadii(std::span<const double> radius_by_id) {
  Impl& m = *impl_;
  m.grain_area = 0;
  for (int k = 0; k < m.n(); ++k) {
    m.body[k].rad = radius_by_id[m.id[k]];
    m.grain_area += std::numbers::pi * m.body[k].rad * m.body[k].rad;
  }
  m.needs_rebuild = true;
}
void World::SetWallY(double y_bottom, double y_top) {
  impl_->wall[0].y = y_bottom;
  impl_->wall[1].y = y_top;
  impl_->needs_rebuild = true;
}
void World::SetVelocitiesToZero() {
  Impl& m = *impl_;
  for (auto& b : m.body) b.vx = b.vy = b.om = 0.0;
  m.wall[0].vy = m.wall[1].vy = 0;
}

void World::Momentum(double* px, double* py, double* lz) const {
  const Impl& m = *impl_;
  double a = 0, b = 0, l = 0;
  for (int k = 0; k < m.n(); ++k) {
    a += m.mass[k] * m.body[k].vx;
    b += m.mass[k] * m.body[k].vy;
    l += m.mass[k] * (m.body[k].x * m.body[k].vy - m.body[k].y * m.body[k].vx) +
         m.inertia[k] * m.body[k].om;
  }
  *px = a;
  *py = b;
  *lz = l;
}

// --- persistence (the world image of dem/state_format.h) ------------------------------------

namespace {

// A new field in one of these structs: add it to VisitFields below (or to Save and Load), describe
// it in dem/state_format.h and bump kStateFormatVersion.
static_assert(sizeof(ContactParams) == 6 * 8);
static_assert(sizeof(WorldParams) == 120);
static_assert(sizeof(WallState) == 4 * 8);
static_assert(sizeof(Drive) == 32);

constexpr std::uint64_t kMaxGrains = std::uint64_t{1} << 30;
constexpr std::uint64_t kMaxPairs = 64 * kMaxGrains;
constexpr std::size_t kGrainBytes = 4 + 8 * 8;
constexpr std::size_t kReferenceBytes = 2 * 8;
constexpr std::size_t kPairBytes = 4 + 4 + 1 + 1 + 8;
constexpr std::size_t kCandidateBytes = 4 + kWallSlots * (4 + 8);

// The fields of PARM in their order; P is WorldParams or const WorldParams.
template <class P, class F>
void VisitFields(P& p, F&& f) {
  static_assert(std::is_same_v<std::remove_const_t<P>, WorldParams>);
  f(p.contact.kn, p.contact.eta_n, p.contact.kt, p.contact.eta_t, p.contact.mu, p.dt, p.skin, p.lx,
    p.ly, p.periodic_x, p.periodic_y, base::Enum8(p.walls, 2, "wall mode"), p.wall_disks,
    p.wall_diameter, p.wall_mass, p.wall_damping, p.pressure,
    base::Enum8(p.contact.lever_arm, 1, "lever arm"));
}

void PutParams(base::ByteWriter& w, const WorldParams& p) {
  VisitFields(p, base::FieldWriter(w));
}

void GetParams(base::ByteReader& r, WorldParams* p) {
  VisitFields(*p, base::FieldReader(r));
  if (r.ok()) {
    if (base::Status s = CheckParams(*p); !s.ok()) r.Fail(s.message());
  }
}

bool Finite(std::initializer_list<double> values) {
  for (double v : values) {
    if (!std::isfinite(v)) return false;
  }
  return true;
}

}  // namespace

std::string World::Save() const {
  const Impl& m = *impl_;
  // A new member of Impl: if it is state (not scratch), write it below, read it in Load,
  // describe it in dem/state_format.h and bump kStateFormatVersion.
  static_assert(sizeof(Impl::Body) == 6 * 8);
  static_assert(sizeof(Impl) == 1144);
  const std::size_t n = m.body.size();
  state::ImageWriter image(state::Kind::kWorld);
  image.Section("PARM", [&](base::ByteWriter& w) { PutParams(w, m.p); });
  image.Section("GRNS", [&](base::ByteWriter& w) {
    w.PutU64(n);
    for (std::size_t k = 0; k < n; ++k) {
      const Impl::Body& b = m.body[k];
      w.PutU32(m.id[k]);
      for (double v : {b.x, b.y, b.vx, b.vy, b.om, b.rad, m.mass[k], m.inertia[k]}) w.PutF64(v);
    }
  });
  image.Section("NBRS", [&](base::ByteWriter& w) {
    w.PutBool(m.needs_rebuild);
    w.PutI64(m.rebuilds);
    w.PutU64(m.x_ref.size());
    for (std::size_t k = 0; k < m.x_ref.size(); ++k) {
      w.PutF64(m.x_ref[k]);
      w.PutF64(m.y_ref[k]);
    }
    w.PutU64(m.pairs.size());
    for (std::size_t k = 0; k < m.pairs.size(); ++k) {
      w.PutU32(m.pairs.i[k]);
      w.PutU32(m.pairs.j[k]);
      w.PutU8(static_cast<std::uint8_t>(m.pairs.image_x[k]));
      w.PutU8(static_cast<std::uint8_t>(m.pairs.image_y[k]));
      w.PutF64(m.pairs.delta_t[k]);
    }
  });
  image.Section("WALL", [&](base::ByteWriter& w) {
    w.PutU32(kWallSlots);
    for (int s = 0; s < 2; ++s) {
      for (double v : {m.wall[s].y, m.wall[s].vy, m.wall[s].x, m.wall[s].vx, m.wall_y_ref[s]}) {
        w.PutF64(v);
      }
      w.PutU64(m.wall_cand[s].size());
      for (std::size_t c = 0; c < m.wall_cand[s].size(); ++c) {
        w.PutU32(m.wall_cand[s][c]);
        for (int q = 0; q < kWallSlots; ++q) {
          w.PutU32(m.wall_disk[s][c * kWallSlots + q]);
          w.PutF64(m.wall_hist[s][c * kWallSlots + q]);
        }
      }
    }
  });
  image.Section("CLCK", [&](base::ByteWriter& w) {
    w.PutBool(m.drive.on);
    w.PutF64(m.drive.amplitude);
    w.PutF64(m.drive.omega);
    w.PutI64(m.drive.start_step);
    w.PutI64(m.step);
    w.PutF64(m.time);
    w.PutF64(m.grain_area);
  });
  return std::move(image).Finish();
}

base::Result<World> World::Load(std::string_view bytes) {
  auto image = state::ImageReader::Open(bytes, state::Kind::kWorld);
  if (!image.ok()) return image.status();
  World w;
  Impl& m = *w.impl_;
  std::size_t n = 0;
  image->Section("PARM", [&](base::ByteReader& r) { GetParams(r, &m.p); });
  image->Section("GRNS", [&](base::ByteReader& r) {
    std::uint64_t count = 0;
    if (!r.GetCount(&count, kMaxGrains, kGrainBytes, "grains")) return;
    if (count == 0) {
      r.Fail("no grains");
      return;
    }
    n = count;
    m.body.resize(n);
    m.id.resize(n);
    m.mass.resize(n);
    m.inertia.resize(n);
    m.slot_of_id.assign(n, kNoDisk);
    for (std::size_t k = 0; k < n && r.ok(); ++k) {
      Impl::Body& b = m.body[k];
      r.GetU32(&m.id[k]);
      for (double* v : {&b.x, &b.y, &b.vx, &b.vy, &b.om, &b.rad, &m.mass[k], &m.inertia[k]}) {
        r.GetF64(v);
      }
      if (!r.ok()) return;
      const std::string which = "grain in slot " + std::to_string(k);
      if (m.id[k] >= n || m.slot_of_id[m.id[k]] != kNoDisk) {
        r.Fail(which + " has id " + std::to_string(m.id[k]) +
               ", not a unique id below the grain count " + std::to_string(n));
        return;
      }
      m.slot_of_id[m.id[k]] = static_cast<std::uint32_t>(k);
      if (!Finite({b.x, b.y, b.vx, b.vy, b.om}) || !(std::isfinite(b.rad) && b.rad > 0) ||
          !(std::isfinite(m.mass[k]) && m.mass[k] > 0) ||
          !(std::isfinite(m.inertia[k]) && m.inertia[k] > 0)) {
        r.Fail(which + ": a non-finite state or a radius, mass or inertia <= 0");
        return;
      }
    }
  });
  image->Section("NBRS", [&](base::ByteReader& r) {
    r.GetBool(&m.needs_rebuild);
    r.GetI64(&m.rebuilds);
    std::uint64_t count = 0;
    if (!r.GetCount(&count, n, kReferenceBytes, "reference positions")) return;
    if (count != 0 && count != n) {
      r.Fail(std::to_string(count) + " reference positions for " + std::to_string(n) + " grains");
      return;
    }
    if (count == 0 && !m.needs_rebuild) {
      r.Fail("no reference positions, yet no neighbour rebuild pending");
      return;
    }
    m.x_ref.resize(count);
    m.y_ref.resize(count);
    for (std::size_t k = 0; k < count; ++k) {
      r.GetF64(&m.x_ref[k]);
      r.GetF64(&m.y_ref[k]);
    }
    if (!r.GetCount(&count, kMaxPairs, kPairBytes, "pairs")) return;
    m.pairs.i.resize(count);
    m.pairs.j.resize(count);
    m.pairs.image_x.resize(count);
    m.pairs.image_y.resize(count);
    m.pairs.delta_t.resize(count);
    for (std::size_t k = 0; k < count && r.ok(); ++k) {
      std::uint8_t ix = 0, iy = 0;
      r.GetU32(&m.pairs.i[k]);
      r.GetU32(&m.pairs.j[k]);
      r.GetU8(&ix);
      r.GetU8(&iy);
      r.GetF64(&m.pairs.delta_t[k]);
      m.pairs.image_x[k] = static_cast<std::int8_t>(ix);
      m.pairs.image_y[k] = static_cast<std::int8_t>(iy);
      if (r.ok() && (m.pairs.i[k] >= n || m.pairs.j[k] >= n || m.pairs.i[k] == m.pairs.j[k] ||
                     !std::isfinite(m.pairs.delta_t[k]))) {
        r.Fail("pair " + std::to_string(k) + " (" + std::to_string(m.pairs.i[k]) + ", " +
               std::to_string(m.pairs.j[k]) + ") is not two distinct slots below " +
               std::to_string(n) + " with a finite spring");
      }
    }
  });
  image->Section("WALL", [&](base::ByteReader& r) {
    std::uint32_t slots = 0;
    if (r.GetU32(&slots) && slots != kWallSlots) {
      r.Fail(std::to_string(slots) + " history slots per wall candidate, this engine has " +
             std::to_string(kWallSlots));
    }
    for (int s = 0; s < 2 && r.ok(); ++s) {
      for (double* v :
           {&m.wall[s].y, &m.wall[s].vy, &m.wall[s].x, &m.wall[s].vx, &m.wall_y_ref[s]}) {
        r.GetF64(v);
      }
      if (r.ok() &&
          !Finite({m.wall[s].y, m.wall[s].vy, m.wall[s].x, m.wall[s].vx, m.wall_y_ref[s]})) {
        r.Fail("wall " + std::to_string(s) + " has a non-finite state");
      }
      std::uint64_t count = 0;
      if (!r.GetCount(&count, n, kCandidateBytes, "wall candidates")) return;
      m.wall_cand[s].resize(count);
      m.wall_disk[s].resize(count * kWallSlots);
      m.wall_hist[s].resize(count * kWallSlots);
      for (std::size_t c = 0; c < count && r.ok(); ++c) {
        r.GetU32(&m.wall_cand[s][c]);
        if (r.ok() && m.wall_cand[s][c] >= n) {
          r.Fail("wall candidate " + std::to_string(c) + " is slot " +
                 std::to_string(m.wall_cand[s][c]) + " >= " + std::to_string(n));
        }
        for (int q = 0; q < kWallSlots; ++q) {
          std::uint32_t& disk = m.wall_disk[s][c * kWallSlots + q];
          double& hist = m.wall_hist[s][c * kWallSlots + q];
          r.GetU32(&disk);
          r.GetF64(&hist);
          if (r.ok() && ((disk != kNoDisk && static_cast<std::int64_t>(disk) >= m.p.wall_disks) ||
                         !std::isfinite(hist))) {
            r.Fail("wall candidate " + std::to_string(c) + " has disk " + std::to_string(disk) +
                   " or a non-finite spring");
          }
        }
      }
    }
    if (r.ok() && m.p.walls != WallMode::kNone && !(m.wall[1].y > m.wall[0].y)) {
      r.Fail("the top wall is not above the bottom wall");
    }
  });
  image->Section("CLCK", [&](base::ByteReader& r) {
    r.GetBool(&m.drive.on);
    r.GetF64(&m.drive.amplitude);
    r.GetF64(&m.drive.omega);
    r.GetI64(&m.drive.start_step);
    r.GetI64(&m.step);
    r.GetF64(&m.time);
    r.GetF64(&m.grain_area);
    if (r.ok() && !Finite({m.drive.amplitude, m.drive.omega, m.time, m.grain_area})) {
      r.Fail("a non-finite drive, time or grain area");
    }
  });
  GS_RETURN_IF_ERROR(image->Finish());
  m.inv_mass.resize(n);
  m.inv_inertia.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    m.inv_mass[k] = 1.0 / m.mass[k];
    m.inv_inertia[k] = 1.0 / m.inertia[k];
  }
  m.load.assign(n, Impl::Load{0, 0, 0, 0});
  return w;
}

base::Status World::Restore(std::string_view bytes) {
  auto loaded = Load(bytes);
  if (!loaded.ok()) return loaded.status();
  *this = std::move(*loaded);
  return base::Status::Ok();
}

}  // namespace dem
