// World::StartLikeLammps (dem/world.h): LAMMPS's set-up force pass and the first half of its
// step 1, so that the engine's symplectic Euler continues a LAMMPS run from a packed state.
//
// LAMMPS's velocity Verlet (verlet.cpp, fix_nve_sphere.cpp): setup() computes F0 at (x0, v0);
// each step then kicks half (v += F dt / 2m), drifts (x += v dt), computes F at the new x with
// the half-kicked v, and kicks half again. In the half-step velocities u_n that its force pass
// reads this is u_{n+1} = u_n + F_n dt / m, x_{n+1} = x_n + u_{n+1} dt: the engine's own step.
// Only the start differs, and only in the set-up pass (pair_granular.cpp: history is not
// updated while update->setupflag is set, and the Coulomb rescale of a contact with a zero
// history zeroes its tangential force), so that pass is written here, contact by contact.
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "contact_law.h"
#include "dem/world.h"

namespace dem {
namespace {

double Wrap(double d, double period, bool periodic) {
  return periodic ? d - period * std::round(d / period) : d;
}

base::Status CheckStartable(const World& w) {
  if (w.step_count() != 0) {
    return base::Status::FailedPrecondition("StartLikeLammps: the world is at step " +
                                            std::to_string(w.step_count()) + ", not 0");
  }
  if (!w.Springs().empty()) {
    return base::Status::FailedPrecondition(
        "StartLikeLammps: the world has contact history; LAMMPS's read_data starts without");
  }
  if (w.params().walls == WallMode::kPressure) {
    return base::Status::FailedPrecondition(
        "StartLikeLammps: pressure-controlled walls have no LAMMPS counterpart (fix move rows)");
  }
  if (w.drive().on && w.drive().start_step != 0) {
    return base::Status::FailedPrecondition(
        "StartLikeLammps: the drive must count from step 0, as fix move does from the run's start");
  }
  return base::Status::Ok();
}

Particle WallDisk(const World& w, std::uint32_t wall_id) {
  const int per_row = w.params().wall_disks;
  return w.WallDisk(static_cast<int>(wall_id) / per_row, static_cast<int>(wall_id) % per_row);
}

// F0: the loads of LAMMPS's set-up pass, by grain id.
std::vector<GrainLoad> SetupLoads(const World& w) {
  const WorldParams& p = w.params();
  const ContactLaw law(p.contact, p.dt);
  const auto n = static_cast<std::uint32_t>(w.size());
  const std::vector<Particle> grains = w.ParticlesById();
  std::vector<GrainLoad> load(n);
  for (const ContactRecord& c : w.Contacts()) {
    const Particle& a = grains[c.i];
    const bool wall = c.j >= n;
    // The wall rows as they stand: LAMMPS's set-up sees the wall atoms as read_data left them.
    const Particle b = wall ? WallDisk(w, c.j - n) : grains[c.j];
    const double dx = Wrap(a.x - b.x, p.lx, p.periodic_x || wall);
    const double dy = Wrap(a.y - b.y, p.ly, p.periodic_y && !wall);
    const double r = std::sqrt(dx * dx + dy * dy);
    const double nx = dx / r, ny = dy / r;
    const double delta = (a.radius + b.radius) - r;
    const double dvx = a.vx - b.vx, dvy = a.vy - b.vy;
    const double fn = law.Normal(delta, dvx * nx + dvy * ny);
    double ft = 0;
    if (p.contact.mu > 0) {
      const double spin_j = wall ? 0.0 : b.radius * b.omega;
      ft = law.SetupTangential(fn, dvy * nx - dvx * ny - (a.radius * a.omega + spin_j));
    }
    const double fx = fn * nx - ft * ny, fy = fn * ny + ft * nx;
    load[c.i].fx += fx;
    load[c.i].fy += fy;
    load[c.i].torque -= law.Arm(a.radius, delta) * ft;
    if (!wall) {
      load[c.j].fx -= fx;
      load[c.j].fy -= fy;
      load[c.j].torque -= law.Arm(b.radius, delta) * ft;
    }
  }
  return load;
}

}  // namespace

base::Status World::StartLikeLammps() {
  GS_RETURN_IF_ERROR(CheckStartable(*this));
  const double dt = params().dt;
  const std::vector<GrainLoad> f0 = SetupLoads(*this);
  for (std::uint32_t k = 0; k < static_cast<std::uint32_t>(size()); ++k) {
    Particle q = ParticleById(k);
    q.vx += f0[k].fx * (0.5 * dt) / q.mass;
    q.vy += f0[k].fy * (0.5 * dt) / q.mass;
    q.omega += f0[k].torque * (0.5 * dt) / q.inertia;
    q.x += q.vx * dt;
    q.y += q.vy * dt;
    GS_RETURN_IF_ERROR(PlaceGrain(k, q));
  }
  if (drive().on) {  // fix move sets the rows' velocities from step 1 on: vy = 0
    for (int side = 0; side < 2; ++side) {
      WallState row = wall(side);
      row.vy = 0;
      SetWall(side, row);
    }
  }
  CountStartStep();
  return base::Status::Ok();
}

}  // namespace dem
