// The DEM world: N frictional disks, optional walls, one deterministic time step at a time.
//
// Model (seed paper Sec. II, DESIGN.md §1), reduced units m0 = kn = d0 = 1:
//  - Normal force   f_n = kn delta - eta_n v_n   (delta = r_i + r_j - r_ij > 0, not clipped at 0)
//  - Tangential     f_t = -kt delta_t - eta_t c_t, with delta_t the integral of c_t over the
//                   contact's life (a signed scalar along t = n rotated by +90 degrees); if
//                   |f_t| > mu |f_n| then f_t = mu |f_n| sign(f_t) and delta_t is reset so the
//                   formula gives that value. mu = 0: no tangential force at all.
//  - c_t = (v_i - v_j) . t - (r_i omega_i + r_j omega_j); torques -a_i f_t and -a_j f_t with the
//    lever arm a_i = r_i (the seed's, the default) or r_i - delta/2 (ContactParams::lever_arm).
//  - Walls: two rigid rows of disks (diameter wall_diameter) at y_bottom and y_top, periodic
//    in x; x prescribed (a sinusoidal drive), y either fixed or obeying
//    m_w dv/dt = +-(P_w - P) Lx - xi_d v.
//  - Symplectic Euler: v += F/m dt, omega += T/I dt, then x += v dt.
//
// Determinism: a step is a pure function of the state; Save() captures the whole state
// (particle order, neighbour list, contact history, walls, clock) so that Load() continues
// bit-identically.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "base/status.h"
#include "dem/lever_arm.h"

namespace dem {

enum class WallMode : std::uint8_t {
  kNone = 0,      // no walls; y periodic or open (see WorldParams::periodic_y)
  kFixed = 1,     // walls held at their y positions (growth stage)
  kPressure = 2,  // walls move in y under the confining pressure
};

struct ContactParams {
  double kn = 1.0;
  double eta_n = 1.0;  // the seed's xi_n = sqrt(m0 kn)
  double kt = 0.5;
  double eta_t = 1.0;
  double mu = 0.0;
  LeverArm lever_arm = LeverArm::kRadius;
};

struct WorldParams {
  ContactParams contact;
  double dt = 0.05;
  double skin = 0.3;  // Verlet skin, units of d0
  double lx = 0;      // box length in x (period when periodic_x)
  double ly = 0;      // box length in y when periodic_y
  bool periodic_x = true;
  bool periodic_y = false;  // only without walls
  WallMode walls = WallMode::kNone;
  int wall_disks = 0;  // per wall, spaced lx / wall_disks
  double wall_diameter = 1.0;
  double wall_mass = 0;       // per wall; the seed's m_w = N_w m0
  double wall_damping = 1.0;  // the seed's xi_d
  double pressure = 0;        // P, the confining pressure (kPressure)
};

struct Particle {
  double x = 0, y = 0, vx = 0, vy = 0, omega = 0;
  double radius = 0.5;
  double mass = 1.0;   // inertia = mass * (2 radius)^2 / 8 unless set
  double inertia = 0;  // 0: the disk's own m d^2 / 8
};

// Instantaneous observables, measured on request in the force pass of a step.
struct Observables {
  double sigma_xx = 0, sigma_xy = 0, sigma_yy = 0;  // symmetric contact stress, tension > 0
  double coupled_stress = 0;                        // R
  double vn = 0;       // V_n = (kn/2) sum_{i != j} delta^2, wall contacts included
  double vt = 0;       // (kt/2) sum_contacts delta_t^2
  double kinetic = 0;  // translational + rotational
  std::int64_t grain_contacts = 0;
  std::int64_t wall_contacts = 0;
  double z = 0;                                // (2 grain_contacts + wall_contacts) / N
  double pw_bottom = 0, pw_top = 0;            // grains' outward push on each wall / Lx
  double wall_fx_bottom = 0, wall_fx_top = 0;  // x force of the grains on each wall
  double ly = 0;                               // wall centre-line distance (or box ly)
  double phi = 0;                              // grain area / (Lx (Ly - wall_diameter))
};

struct WallState {
  double y = 0, vy = 0;  // centre line and velocity
  double x = 0, vx = 0;  // drive offset of the row and its velocity
};

// The x drive of the walls: x_top = +A sin(Omega (t - t_start)), x_bottom = -x_top, with
// time counted in steps from start_step so that no error accumulates.
struct Drive {
  bool on = false;
  double amplitude = 0;
  double omega = 0;
  std::int64_t start_step = 0;
};

struct ContactRecord {  // one touching pair, for snapshots and angular distributions
  std::uint32_t i, j;   // stable ids; j >= N marks a wall disk: N + side * Nw + k
  double nx, ny;        // n_ij = (r_i - r_j) / r_ij
  double f_n;           // normal force (incl. dashpot)
  double f_t;           // tangential force along t = (-ny, nx)
};

struct GrainLoad {  // the force and torque on one grain from its contacts
  double fx = 0, fy = 0, torque = 0;
};

struct SpringRecord {  // one tangential spring (contact history) of the current state
  std::uint32_t i, j;  // stable ids, i < j; j >= N marks a wall disk, as in ContactRecord
  double delta_t;      // the spring along t, units of d0
};

class World {
 public:
  // Checks the parameters and the particles (finite, positive sizes, a box that holds them).
  static base::Result<World> Create(const WorldParams& params, std::span<const Particle> particles,
                                    double wall_y_bottom = 0, double wall_y_top = 0);
  World();
  World(World&&) noexcept;
  World& operator=(World&&) noexcept;
  World(const World&);
  World& operator=(const World&);
  ~World();

  // Advances n steps (StepObserved: one step that also measures Observables).
  void Step(std::int64_t n = 1);
  Observables StepObserved();   // one step; observables of its force pass (state x_n, v_n)
  Observables Measure() const;  // observables of the current state, without stepping

  // Contacts of the current state with their forces (allocates; not for the hot loop).
  std::vector<ContactRecord> Contacts() const;

  // The non-zero tangential springs, sorted by (i, j) (allocates; for tests and diagnostics).
  std::vector<SpringRecord> Springs() const;

  // The force and torque on every grain (by id) that the next step would apply: a force pass
  // of the current state on a copy, so the state (springs included) is left as it is.
  std::vector<GrainLoad> Loads() const;

  // Checks for NaN/Inf, runaway velocities (|v| > max_speed) and runaway spins (rim speed
  // |omega| r > max_speed); a non-ok Status names the particle and what ran away.
  base::Status CheckHealth(double max_speed = 10.0) const;

  // --- state access (by stable id order via ParticleById, or in slot order) ---
  int size() const;
  Particle ParticleById(std::uint32_t id) const;
  std::vector<Particle> ParticlesById() const;
  const WorldParams& params() const;
  WallState wall(int side) const;  // 0 bottom, 1 top
  std::int64_t step_count() const;
  double time() const;
  double grain_area() const;

  // --- protocol controls ---
  void SetFriction(double mu);
  void SetLeverArm(LeverArm arm);
  void SetContactParams(const ContactParams& contact);
  void SetWallMode(WallMode mode);
  void SetPressure(double pressure);
  void SetDrive(const Drive& drive);
  const Drive& drive() const;
  void SetDt(double dt);
  // Adds `delta` to every radius (growth); mass and inertia are left as they are.
  void GrowRadii(double delta);
  void SetRadii(std::span<const double> radius_by_id);
  void SetWallY(double y_bottom, double y_top);
  void SetVelocitiesToZero();

  // --- validation surface: set a state by hand, without the protocol ---
  // Puts grain `id` at (x, y) with velocity (vx, vy) and spin omega; its radius, mass and
  // inertia stay. The neighbour list is rebuilt before the next force pass.
  base::Status PlaceGrain(std::uint32_t id, const Particle& state);
  // Sets the tangential spring (along t of n = (r_i - r_j)/r_ij; the same scalar for (j, i)) of
  // the contact between grain i and j, or wall disk j >= N (numbered as in ContactRecord). The
  // pair must be within the neighbour reach; a pair that does not touch at the next force
  // pass drops its spring there, as any contact does.
  base::Status SetSpring(std::uint32_t i, std::uint32_t j, double delta_t);
  // Sets a wall row's centre line y, its velocity vy, and its x offset and velocity vx. While
  // the drive is on, x and vx are the drive's at every force pass.
  void SetWall(int side, const WallState& state);
  // Centre and velocity of disk k (0..wall_disks-1) of a wall row: x = x_offset + (k + 1/2)
  // lx / wall_disks.
  Particle WallDisk(int side, int k) const;

  // --- LAMMPS's start of a run (engine/src/lammps_start.cpp) ---
  // From positions x0 and velocities v0 at step 0 and no contact history, does what LAMMPS's
  // `run` does (pair_style granular hooke + linear_history, fix nve/sphere disc, as
  // tests/lammps/in.scene): its set-up force pass F0 (springs not advanced; a contact whose
  // tangential dashpot exceeds mu |F_n| gets no tangential force, not the cap), then step 1's
  // half kick and drift. Leaves the world as Step() holds it after one step: step_count() 1,
  // time() dt, positions x1, and velocities (and spins) the half-step u1 = v0 + F0 dt / 2m that
  // step 1's force pass reads. From then on Step() continues LAMMPS's trajectory: after k
  // Steps the world holds LAMMPS's step n = k + 1 as (x_n, u_n), where LAMMPS's full-step
  // v_n = u_n + F_n dt / 2m with F_n = Loads() (and omega likewise with the torque / I).
  // Walls are LAMMPS's wall rows: the set-up pass sees them as they stand (x, vx and vy too, as
  // read_data has the wall atoms); a drive is fix move, which must count from step 0
  // (start_step 0) and holds the rows at vy = 0 from step 1 on. Fails with FailedPrecondition,
  // the world untouched, after a step, with springs, with pressure-controlled walls, or with a
  // drive counted from another step.
  base::Status StartLikeLammps();

  // --- persistence: the whole state, bit for bit, as the world image of dem/state_format.h ---
  std::string Save() const;
  // A damaged image, or one of another format version, gives a non-ok Status naming the reason.
  static base::Result<World> Load(std::string_view bytes);
  // Load into this world; on failure the world is left exactly as it was.
  base::Status Restore(std::string_view bytes);

  // Total momentum (sum m v) and angular momentum about the origin (orbital + spin), for tests.
  void Momentum(double* px, double* py, double* lz) const;

  std::int64_t neighbor_rebuilds() const;
  std::size_t neighbor_pairs() const;  // pairs in the Verlet list

 private:
  // Counts one step (step_count() + 1, time() + dt) without moving anything: the drift of
  // StartLikeLammps is step 1's.
  void CountStartStep();

  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace dem
