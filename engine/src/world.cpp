#include "dem/world.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <utility>

#include "world_impl.h"

namespace dem {

namespace {

template <class T>
void ApplyOrder(std::vector<T>& v, const std::vector<std::uint32_t>& order,
                std::vector<T>& scratch) {
  scratch.resize(v.size());
  for (std::size_t k = 0; k < order.size(); ++k) scratch[k] = v[order[k]];
  v.swap(scratch);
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
  // Two passes per block of pairs. About 40% of listed pairs do not touch, in no pattern a
  // branch predictor can hold beyond a few thousand grains (and the pattern changes under
  // shear and at every rebuild), so the touch test is done without branches first, listing the
  // touching pairs; the contact law (pair_kernel.h) then computes their forces and adds them
  // into the loads in list order, so the bits are those of a plain loop.
  double* spring = pairs.delta_t.data();
  const kernel::PairView pair_view{pairs.i.data(),
                                   pairs.j.data(),
                                   pairs.image_x.data(),
                                   pairs.image_y.data(),
                                   spring,
                                   body.data(),
                                   p.lx,
                                   p.ly};
  const kernel::LawView law_view{body.data(), body.data(), load.data(), load.data(), spring};
  const ForceKernel build = kernel::ActiveKernel();
  kernel::TouchBlock tb;
  for (std::size_t k0 = 0; k0 < pairs.size(); k0 += kernel::kBlock) {
    const std::size_t k1 = std::min(pairs.size(), k0 + kernel::kBlock);
    kernel::Touch<kFriction>(build, pair_view, k0, k1, &tb);
    kernel::LawAdd<kFriction, kObserve, kernel::Normal::kTimesReciprocal>(build, p.contact, p.dt,
                                                                          law_view, &tb);
    if constexpr (kObserve) {
      for (std::size_t c = 0; c < tb.n; ++c) {
        const kernel::PairLoad& pl = tb.load[c];
        acc->AddContact(tb.dx[c], tb.dy[c], pl.fx, pl.fy, tb.delta[c]);
        if constexpr (kFriction) acc->vt += spring[tb.k[c]] * spring[tb.k[c]];
        ++acc->grain_contacts;
      }
    }
  }
}

template <bool kFriction, bool kObserve>
void World::Impl::WallForces(int side, Accum* acc) {
  const double spacing = wall_spacing(), rw = wall_radius();
  const WallState& w = wall[side];
  const auto nw = static_cast<std::int64_t>(p.wall_disks);
  const std::vector<std::uint32_t>& cand = wall_cand[side];
  std::uint32_t* disks = wall_disk[side].data();
  double* hists = wall_hist[side].data();
  // The grain-wall contacts go through the grains' law with the wall disk as the partner j: its
  // spin -0.0 makes r_i om_i + r_w om_w exactly r_i om_i (x + -0.0 is x, signed zeros included),
  // the seed's c_t at a wall, and its load is the grains' force on the wall. A contact's spring
  // is its history slot: the candidate's old slots are read, then refilled with its touching
  // disks in order.
  const Body disk_body{0, 0, w.vx, w.vy, -0.0, rw};
  Load wall_load{0, 0, 0, 0};
  const kernel::LawView law_view{body.data(), &disk_body, load.data(), &wall_load, hists};
  const ForceKernel build = kernel::ActiveKernel();
  kernel::TouchBlock tb;
  tb.n = 0;
  auto apply_law = [&] {
    tb.Pad();
    kernel::LawAdd<kFriction, kObserve, kernel::Normal::kDivided>(build, p.contact, p.dt, law_view,
                                                                  &tb);
    if constexpr (kObserve) {
      for (std::size_t c = 0; c < tb.n; ++c) {
        acc->AddContact(tb.dx[c], tb.dy[c], tb.load[c].fx, tb.load[c].fy, tb.delta[c]);
        if constexpr (kFriction) acc->vt += hists[tb.k[c]] * hists[tb.k[c]];
        ++acc->wall_contacts;
      }
    }
    tb.n = 0;
  };
  for (std::size_t ci = 0; ci < cand.size(); ++ci) {
    if (tb.n + kWallSlots > kernel::kBlock) apply_law();
    const std::uint32_t i = cand[ci];
    const Body& bi = body[i];
    const double u = bi.x - w.x;
    const double dy = bi.y - w.y;
    const auto q = static_cast<std::int64_t>(std::floor(u / spacing));
    std::uint32_t old_disk[kWallSlots];
    double old_hist[kWallSlots];
    if constexpr (kFriction) {
      for (int m = 0; m < kWallSlots; ++m) {
        old_disk[m] = std::exchange(disks[ci * kWallSlots + m], kNoDisk);
        old_hist[m] = std::exchange(hists[ci * kWallSlots + m], 0.0);
      }
    }
    std::size_t slot = ci * kWallSlots;
    for (std::int64_t kd = q - 1; kd <= q + 1; ++kd) {
      const double dx = u - (static_cast<double>(kd) + 0.5) * spacing;
      const double r2 = dx * dx + dy * dy;
      const double sr = bi.rad + rw;
      if (r2 >= sr * sr) continue;
      if constexpr (kFriction) {
        const auto disk = static_cast<std::uint32_t>(((kd % nw) + nw) % nw);
        double ht = 0;
        for (int m = 0; m < kWallSlots; ++m) {
          if (old_disk[m] == disk) ht = old_hist[m];
        }
        disks[slot] = disk;
        hists[slot] = ht;
      }
      tb.Append(static_cast<std::uint32_t>(slot), i, 0, dx, dy, r2);
      ++slot;
    }
  }
  if (tb.n > 0) apply_law();
  wall_f[side][0] = wall_load.fx;
  wall_f[side][1] = wall_load.fy;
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
  const kernel::Grains grains{inv_mass.data(),
                              inv_inertia.data(),
                              x_ref.data(),
                              y_ref.data(),
                              load.data(),
                              body.data(),
                              nn};
  const double max_d2 = kernel::Integrate(kernel::ActiveKernel(), dt, grains);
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

}  // namespace dem
