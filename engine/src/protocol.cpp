#include "dem/protocol.h"

#include <algorithm>
#include <cmath>
#include <initializer_list>
#include <limits>
#include <numbers>
#include <type_traits>

#include "base/bytes.h"
#include "base/rng.h"
#include "state_image.h"

namespace dem {
namespace {

constexpr double kWallDiameter = 1.0;
constexpr std::int64_t kGrowthCheckEvery = 50;
constexpr int kPlacementTries = 100000;
// Growth starts from diameters shrunk by m increments; the smallest species (0.7 d0) must keep a
// positive diameter, at least 0.01 d0, whatever the increment.
constexpr double kLargestShrink = 0.69;
// progress(): growth's increments fill the first 70 % of a preparation's progress, compression
// the rest. Compression's length is not known ahead: it is guessed as a twentieth of its step
// cap, and progress stops short of 1 until the stage is done.
constexpr double kGrowthShareOfProgress = 0.7;
constexpr std::int64_t kCapPerTypicalCompression = 20;
constexpr double kProgressBeforeDone = 0.99;

double SpeciesArea(int n, double shrink) {
  double a = 0;
  for (int k = 0; k < n; ++k) {
    const double d = FullDiameter(static_cast<std::uint32_t>(k)) - shrink;
    a += std::numbers::pi * d * d / 4;
  }
  return a;
}

// Random sequential placement without overlap in the grains' own region L0 x L0.
base::Result<std::vector<Particle>> PlaceRandomly(int n, double l0, double shrink,
                                                  std::uint64_t seed) {
  base::Rng rng(seed);
  const double cell = 1.0;
  const int nc = std::max(1, static_cast<int>(std::floor(l0 / cell)));
  const double cw = l0 / nc;
  std::vector<std::vector<int>> grid(static_cast<std::size_t>(nc) * nc);
  std::vector<Particle> out;
  out.reserve(n);
  for (int k = 0; k < n; ++k) {
    const double d_full = FullDiameter(static_cast<std::uint32_t>(k));
    const double r = 0.5 * (d_full - shrink);
    bool placed = false;
    for (int attempt = 0; attempt < kPlacementTries && !placed; ++attempt) {
      const double x = rng.Uniform(0, l0);
      const double y = rng.Uniform(-0.5 * l0 + r, 0.5 * l0 - r);
      const int cx = std::min(nc - 1, static_cast<int>(x / cw));
      const int cy = std::min(nc - 1, static_cast<int>((y + 0.5 * l0) / cw));
      bool clear = true;
      for (int oy = -1; oy <= 1 && clear; ++oy) {
        const int gy = cy + oy;
        if (gy < 0 || gy >= nc) continue;
        for (int ox = -1; ox <= 1 && clear; ++ox) {
          const int gx = (cx + ox + nc) % nc;
          for (int q : grid[static_cast<std::size_t>(gy) * nc + gx]) {
            double dx = x - out[q].x;
            dx -= l0 * std::round(dx / l0);
            const double dy = y - out[q].y;
            const double sr = r + out[q].radius;
            if (dx * dx + dy * dy < sr * sr) {
              clear = false;
              break;
            }
          }
        }
      }
      if (!clear) continue;
      Particle p;
      p.x = x;
      p.y = y;
      p.radius = r;
      p.mass = d_full * d_full;                  // m = d^2 of the full-size grain
      p.inertia = p.mass * d_full * d_full / 8;  // I = m d^2 / 8
      grid[static_cast<std::size_t>(cy) * nc + cx].push_back(k);
      out.push_back(p);
      placed = true;
    }
    if (!placed) {
      return base::Status::ResourceExhausted("random placement: no room for grain " +
                                             std::to_string(k) + " after " +
                                             std::to_string(kPlacementTries) + " tries");
    }
  }
  return out;
}

int IncrementsFor(int n, double l0, double phi_ini, double increment) {
  int best = 0;
  double best_err = HUGE_VAL;
  for (int m = 0; m * increment < kLargestShrink; ++m) {
    const double err = std::abs(SpeciesArea(n, m * increment) / (l0 * l0) - phi_ini);
    if (err < best_err) {
      best_err = err;
      best = m;
    }
  }
  return best;
}

// The preparation's stepping: `n` steps (or one observed step), added to every counter.
void StepCounted(World& world, std::int64_t n, std::initializer_list<std::int64_t*> counters) {
  world.Step(n);
  for (std::int64_t* c : counters) *c += n;
}
Observables StepObservedCounted(World& world, std::initializer_list<std::int64_t*> counters) {
  const Observables o = world.StepObserved();
  for (std::int64_t* c : counters) ++*c;
  return o;
}

}  // namespace

double FullDiameter(std::uint32_t id) {
  return 1.0 - 0.1 * static_cast<double>(id % 4);
}

double BoxLengthForN(int n, double phi_full) {
  return std::sqrt(SpeciesArea(n, 0) / phi_full);
}

// --- Preparation -----------------------------------------------------------------------------

base::Result<Preparation> Preparation::Start(const JobParams& job) {
  if (job.N < 4 || job.N % 4 != 0)
    return base::Status::InvalidArgument("N must be a multiple of 4");
  Preparation p;
  p.job_ = job;
  p.l0_ = BoxLengthForN(job.N);
  p.increments_total_ = IncrementsFor(job.N, p.l0_, job.prep.phi_ini, job.prep.growth_increment);
  auto placed =
      PlaceRandomly(job.N, p.l0_, p.increments_total_ * job.prep.growth_increment, job.seed);
  if (!placed.ok()) return placed.status();
  WorldParams wp;
  wp.contact.mu = job.prep.mu_growth;
  // A frictionless preparation is shared by both lever arms, so it keeps the default.
  if (PreparationHasFriction(job.prep)) wp.contact.lever_arm = job.lever_arm;
  wp.dt = job.prep.dt;
  wp.lx = p.l0_;
  wp.periodic_x = true;
  wp.walls = WallMode::kFixed;
  wp.wall_disks = std::max(1, static_cast<int>(std::lround(p.l0_ / kWallDiameter)));
  wp.wall_diameter = kWallDiameter;
  wp.wall_mass = wp.wall_disks * 1.0;
  wp.wall_damping = 1.0;
  wp.pressure = job.pressure_hat;
  const double yw = 0.5 * (p.l0_ + kWallDiameter);
  auto world = World::Create(wp, *placed, -yw, yw);
  if (!world.ok()) return world.status();
  p.world_ = std::move(*world);
  if (p.increments_total_ == 0) p.stage_ = Stage::kCompression;
  return p;
}

const char* Preparation::stage_name() const {
  switch (stage_) {
    case Stage::kGrowth:
      return "growth";
    case Stage::kCompression:
      return "compression";
    case Stage::kDone:
      return "prepared";
  }
  return "?";
}

double Preparation::progress() const {
  if (stage_ == Stage::kDone) return 1.0;
  if (stage_ == Stage::kGrowth) {
    return kGrowthShareOfProgress * increments_done_ / std::max(1, increments_total_);
  }
  const std::int64_t typical_steps = job_.prep.compress_step_cap / kCapPerTypicalCompression + 1;
  return kGrowthShareOfProgress +
         (1 - kGrowthShareOfProgress) *
             std::min(kProgressBeforeDone,
                      static_cast<double>(compression_steps_) / static_cast<double>(typical_steps));
}

base::Status Preparation::AdvanceGrowth(std::int64_t max_steps, std::int64_t* used) {
  const PreparationParams& pp = job_.prep;
  while (*used < max_steps && stage_ == Stage::kGrowth) {
    if (relax_steps_ == 0 && !radii_set_) {
      radii_set_ = true;
      // Start of an increment: set every radius exactly, so no rounding accumulates.
      const double shrink = (increments_total_ - increments_done_ - 1) * pp.growth_increment;
      std::vector<double> radius(job_.N);
      for (int k = 0; k < job_.N; ++k) {
        radius[k] = 0.5 * (FullDiameter(static_cast<std::uint32_t>(k)) - shrink);
      }
      world_.SetRadii(radius);
    }
    // Checks sit at fixed step counts within a relaxation, so that chunking (checkpoints,
    // progress) never changes the trajectory.
    const std::int64_t to_check = kGrowthCheckEvery - 1 - relax_steps_ % kGrowthCheckEvery;
    const std::int64_t chunk = std::min(to_check, max_steps - *used);
    if (chunk > 0) {
      StepCounted(world_, chunk, {used, &relax_steps_, &growth_steps_});
      continue;
    }
    const Observables o = StepObservedCounted(world_, {used, &relax_steps_, &growth_steps_});
    if (o.vn / job_.N < pp.growth_vn_tol) {
      ++increments_done_;
      relax_steps_ = 0;
      radii_set_ = false;
      if (increments_done_ == increments_total_) {
        stage_ = Stage::kCompression;
        world_.SetFriction(pp.mu_compression);
        world_.SetWallMode(WallMode::kPressure);
        world_.SetPressure(job_.pressure_hat);
      }
    } else if (relax_steps_ >= pp.growth_relax_cap) {
      return base::Status::ResourceExhausted(
          "growth relaxation " + std::to_string(increments_done_ + 1) + "/" +
          std::to_string(increments_total_) + " did not reach Vn/N < " +
          std::to_string(pp.growth_vn_tol) +
          " within growth_relax_cap = " + std::to_string(pp.growth_relax_cap) +
          " steps (Vn/N = " + std::to_string(o.vn / job_.N) + ")");
    }
  }
  return base::Status::Ok();
}

base::Status Preparation::AdvanceCompression(std::int64_t max_steps, std::int64_t* used) {
  const PreparationParams& pp = job_.prep;
  while (*used < max_steps && stage_ == Stage::kCompression) {
    const std::int64_t left = pp.compress_window - window_steps_;
    const std::int64_t chunk = std::min(left - 1, max_steps - *used);
    if (chunk > 0) {
      StepCounted(world_, chunk, {used, &window_steps_, &compression_steps_});
      continue;
    }
    const Observables o = StepObservedCounted(world_, {used, &compression_steps_});
    window_steps_ = 0;
    const double v0 = std::abs(world_.wall(0).vy), v1 = std::abs(world_.wall(1).vy);
    const bool settled = last_window_vn_ > 0 && o.vn > 0 &&
                         std::abs(o.vn - last_window_vn_) / o.vn < pp.compress_vn_rel_tol &&
                         v0 < pp.compress_wall_speed_tol && v1 < pp.compress_wall_speed_tol;
    last_window_vn_ = o.vn;
    if (settled) {
      stage_ = Stage::kDone;
    } else if (compression_steps_ >= pp.compress_step_cap) {
      return base::Status::ResourceExhausted(
          "compression did not converge within compress_step_cap = " +
          std::to_string(pp.compress_step_cap) + " steps (last Vn = " + std::to_string(o.vn) +
          ", wall speeds " + std::to_string(v0) + ", " + std::to_string(v1) + ")");
    }
  }
  return base::Status::Ok();
}

base::Status Preparation::Advance(std::int64_t max_steps, bool* done) {
  std::int64_t used = 0;
  if (stage_ == Stage::kGrowth) GS_RETURN_IF_ERROR(AdvanceGrowth(max_steps, &used));
  if (stage_ == Stage::kCompression) GS_RETURN_IF_ERROR(AdvanceCompression(max_steps, &used));
  GS_RETURN_IF_ERROR(world_.CheckHealth());
  *done = stage_ == Stage::kDone;
  return base::Status::Ok();
}

// --- persistence (the preparation and shear images of dem/state_format.h) ----------------

namespace {

// A new field in one of these structs: add it to VisitFields below, describe it in
// dem/state_format.h and bump kStateFormatVersion. (ShearParams::steady is an optional tail of
// JOB_, written only when on, so that images of every other job stay format 2 byte for byte.)
static_assert(sizeof(PreparationParams) == 11 * 8);
static_assert(sizeof(ShearParams) == 48);
static_assert(sizeof(JobParams) == 192);
static_assert(sizeof(ShearSample) == 14 * 8);
static_assert(sizeof(ContactRecord) == 40);

constexpr std::uint64_t kMaxSnapshots = 64;
constexpr std::uint64_t kMaxSeries = std::uint64_t{1} << 40;

// The fields of JOB_ in their order, but for the optional tail; J is JobParams or const
// JobParams.
template <class J, class F>
void VisitFields(J& job, F&& f) {
  static_assert(std::is_same_v<std::remove_const_t<J>, JobParams>);
  auto& p = job.prep;
  auto& s = job.shear;
  f(job.N, job.seed, job.mu, job.pressure_hat, job.gamma0_eff, job.omega_hat_over_2pi);
  f(p.phi_ini, p.growth_increment, p.growth_vn_tol, p.growth_relax_cap, p.compress_vn_rel_tol,
    p.compress_window, p.compress_wall_speed_tol, p.compress_step_cap, p.mu_growth,
    p.mu_compression, p.dt);
  f(s.cycles_discard, s.cycles_average, s.samples_per_cycle, s.dt, s.angular_bins, s.snapshots,
    base::Enum8(job.lever_arm, 1, "lever arm"));
}

void PutJob(base::ByteWriter& w, const JobParams& job) {
  VisitFields(job, base::FieldWriter(w));
  // Only with cycles_discard "auto", so that every other job's image is as before.
  const ShearParams& s = job.shear;
  if (s.steady.on) {
    w.PutI32(s.steady.min);
    w.PutI32(s.steady.max);
  }
}

void GetJob(base::ByteReader& r, JobParams* job) {
  VisitFields(*job, base::FieldReader(r));
  ShearParams& s = job->shear;
  if (r.ok() && r.remaining() > 0) {
    s.steady.on = true;
    r.GetI32(&s.steady.min);
    r.GetI32(&s.steady.max);
    if (r.ok() && (s.steady.min < kSteadyMinCycles || s.steady.max < s.steady.min)) {
      r.Fail("steady-state cycles " + std::to_string(s.steady.min) + ".." +
             std::to_string(s.steady.max) + " out of range");
    }
  }
  if (r.ok() && (job->N < 4 || job->N % 4 != 0)) {
    r.Fail("N = " + std::to_string(job->N) + " is not a multiple of 4 >= 4");
  }
}

// The world of a stage: section WRLD holds a whole world image.
void PutWorld(base::ByteWriter& w, const World& world) {
  w.PutBytes(world.Save());
}
void GetWorld(base::ByteReader& r, const JobParams& job, World* world) {
  std::string_view image;
  r.GetBytes(r.remaining(), &image);
  auto loaded = World::Load(image);
  if (!loaded.ok()) {
    r.Fail(loaded.status().message());
    return;
  }
  if (loaded->size() != job.N) {
    r.Fail("the world has " + std::to_string(loaded->size()) +
           " grains, the job N = " + std::to_string(job.N));
    return;
  }
  *world = std::move(*loaded);
}

}  // namespace

std::string Preparation::Save() const {
  // A new member of Preparation: write it below, read it back, describe it in
  // dem/state_format.h and bump kStateFormatVersion.
  static_assert(sizeof(Preparation) == 272);
  state::ImageWriter image(state::Kind::kPreparation);
  image.Section("JOB_", [&](base::ByteWriter& w) { PutJob(w, job_); });
  image.Section("PREP", [&](base::ByteWriter& w) {
    w.PutU8(static_cast<std::uint8_t>(stage_));
    w.PutF64(l0_);
    w.PutI32(increments_total_);
    w.PutI32(increments_done_);
    w.PutI64(relax_steps_);
    w.PutI64(growth_steps_);
    w.PutI64(compression_steps_);
    w.PutI64(window_steps_);
    w.PutF64(last_window_vn_);
    w.PutBool(radii_set_);
  });
  image.Section("WRLD", [&](base::ByteWriter& w) { PutWorld(w, world_); });
  return std::move(image).Finish();
}

base::Result<Preparation> Preparation::Load(std::string_view bytes) {
  auto image = state::ImageReader::Open(bytes, state::Kind::kPreparation);
  if (!image.ok()) return image.status();
  Preparation p;
  image->Section("JOB_", [&](base::ByteReader& r) { GetJob(r, &p.job_); });
  image->Section("PREP", [&](base::ByteReader& r) {
    std::uint8_t stage = 0;
    if (r.GetU8(&stage) && stage > 2) r.Fail("stage " + std::to_string(stage) + " is not 0, 1, 2");
    p.stage_ = static_cast<Stage>(stage);
    r.GetF64(&p.l0_);
    r.GetI32(&p.increments_total_);
    r.GetI32(&p.increments_done_);
    r.GetI64(&p.relax_steps_);
    r.GetI64(&p.growth_steps_);
    r.GetI64(&p.compression_steps_);
    r.GetI64(&p.window_steps_);
    r.GetF64(&p.last_window_vn_);
    r.GetBool(&p.radii_set_);
    if (r.ok() && !(std::isfinite(p.l0_) && p.l0_ > 0 && std::isfinite(p.last_window_vn_) &&
                    p.increments_done_ >= 0 && p.increments_done_ <= p.increments_total_ &&
                    p.relax_steps_ >= 0 && p.window_steps_ >= 0)) {
      r.Fail("box length, increments or step counts out of range");
    }
  });
  image->Section("WRLD", [&](base::ByteReader& r) { GetWorld(r, p.job_, &p.world_); });
  GS_RETURN_IF_ERROR(image->Finish());
  return p;
}

// --- Shear -----------------------------------------------------------------------------------

base::Result<Shear> Shear::Start(const JobParams& job, World prepared, double box_length) {
  const ShearParams& sp = job.shear;
  if (sp.samples_per_cycle < 8 || sp.samples_per_cycle % 4 != 0) {
    return base::Status::InvalidArgument(
        "protocol.samples_per_cycle must be a multiple of 4, >= 8");
  }
  if (!(job.omega_hat_over_2pi > 0))
    return base::Status::InvalidArgument("omega_hat_over_2pi <= 0");
  if (sp.steady.on && (sp.steady.min < kSteadyMinCycles || sp.steady.max < sp.steady.min)) {
    return base::Status::InvalidArgument("protocol.cycles_discard_min/max out of range");
  }
  Shear s;
  s.job_ = job;
  s.l0_ = box_length;
  const double period = 1.0 / job.omega_hat_over_2pi;
  const std::int64_t spc = ShearStepsPerCycle(job);
  if (spc > 2'000'000'000) {
    return base::Status::InvalidArgument("a period needs more than 2e9 steps");
  }
  s.steps_per_cycle_ = static_cast<int>(spc);
  s.discarded_ = sp.steady.on ? -1 : sp.cycles_discard;
  s.stride_ = s.steps_per_cycle_ / sp.samples_per_cycle;
  s.world_ = std::move(prepared);
  s.world_.SetDt(period / s.steps_per_cycle_);
  s.world_.SetFriction(job.mu);
  // A packing prepared without friction is shared by both lever arms; the job's applies here.
  s.world_.SetLeverArm(job.lever_arm);
  s.world_.SetWallMode(WallMode::kPressure);
  s.world_.SetPressure(job.pressure_hat);
  Drive d;
  d.on = true;
  d.amplitude = 0.5 * job.gamma0_eff * box_length;
  d.omega = 2 * std::numbers::pi * job.omega_hat_over_2pi;
  d.start_step = s.world_.step_count();
  s.world_.SetDrive(d);
  s.start_step_ = d.start_step;
  for (auto& z : s.zeta_sum_) z.assign(sp.angular_bins, 0.0);
  return s;
}

std::int64_t ShearStepsPerCycle(const JobParams& job) {
  const ShearParams& sp = job.shear;
  if (sp.samples_per_cycle < 8 || !(job.omega_hat_over_2pi > 0) || !(sp.dt > 0)) return 0;
  const double period = 1.0 / job.omega_hat_over_2pi;
  const double blocks = std::ceil(period / (sp.dt * sp.samples_per_cycle) - 1e-9);
  const double spc = blocks * sp.samples_per_cycle;
  return spc > 1e15 ? std::int64_t{1'000'000'000'000'000} : static_cast<std::int64_t>(spc);
}

int Shear::cycles_total() const {
  return (discarded_ >= 0 ? discarded_ : job_.shear.steady.max) + job_.shear.cycles_average;
}
std::int64_t Shear::steps_total() const {
  return static_cast<std::int64_t>(cycles_total()) * steps_per_cycle_;
}
std::int64_t Shear::steps_done() const {
  return done_;
}
double Shear::progress() const {
  return steps_total() > 0 ? static_cast<double>(done_) / static_cast<double>(steps_total()) : 1;
}
int Shear::cycle() const {
  return static_cast<int>(std::min<std::int64_t>(done_ / steps_per_cycle_ + 1, cycles_total()));
}

void Shear::TakeSample(std::int64_t k, const Observables& o) {
  const double dt = world_.params().dt;
  // While a steady.on job discards, t counts from the start; TestSteadyAfter shifts it.
  const double t = static_cast<double>(k - static_cast<std::int64_t>(std::max(discarded_, 0)) *
                                               steps_per_cycle_) *
                   dt;
  const double phase =
      2 * std::numbers::pi * static_cast<double>(k % steps_per_cycle_) / steps_per_cycle_;
  const double lx = world_.params().lx;
  samples_.push_back({t, job_.gamma0_eff * std::sin(phase), o.sigma_xy, o.sigma_xx, o.sigma_yy,
                      o.coupled_stress, o.ly, o.phi, o.z, o.vn, o.pw_top, o.pw_bottom,
                      -o.wall_fx_top / lx, o.wall_fx_bottom / lx});
}

void Shear::TakeAngular(bool strain_max) {
  const std::vector<ContactRecord> contacts = world_.Contacts();
  std::vector<ContactForceSample> cs;
  cs.reserve(contacts.size());
  const auto n = static_cast<std::uint32_t>(world_.size());
  for (const ContactRecord& c : contacts) {
    if (c.j >= n) continue;  // grain-grain contacts only, as the seed's distributions
    cs.push_back({std::atan2(c.ny, c.nx), c.f_n, -c.f_t});
  }
  const AngularDistribution a = ComputeAngularDistribution(cs, job_.shear.angular_bins);
  const int base = strain_max ? 2 : 0;
  for (std::size_t k = 0; k < a.zeta_n.size() && k < zeta_sum_[base].size(); ++k) {
    zeta_sum_[base][k] += a.zeta_n[k];
    zeta_sum_[base + 1][k] += a.zeta_t[k];
  }
  bc_[base].push_back(a.b);
  bc_[base + 1].push_back(a.c);
  ++angular_count_[strain_max ? 1 : 0];
}

void Shear::TakeSnapshot(double phase) {
  SnapshotFrame f;
  f.phase = phase;
  for (const Particle& p : world_.ParticlesById()) {
    f.x.push_back(p.x);
    f.y.push_back(p.y);
    f.diameter.push_back(2 * p.radius);
  }
  f.contacts = world_.Contacts();
  snapshots_.push_back(std::move(f));
}

void Shear::TestSteadyAfter(int n) {
  const SteadyDiscard& sd = job_.shear.steady;
  if (n < sd.min) return;
  const int s = job_.shear.samples_per_cycle;
  std::vector<double> storage, loss, sigma(static_cast<std::size_t>(s));
  for (int c = n - kSteadyWindow; c < n; ++c) {
    const std::size_t b = static_cast<std::size_t>(c) * static_cast<std::size_t>(s);
    for (int k = 0; k < s; ++k) sigma[k] = samples_[b + k].sigma_xy;
    const WaveformModuli m = WaveformModuliOf(sigma, job_.gamma0_eff);
    storage.push_back(m.storage);
    loss.push_back(m.loss);
  }
  verdict_ = TestSteady(storage, loss);
  if (!verdict_.steady && n < sd.max) return;
  discarded_ = n;
  const double dt = world_.params().dt;
  const std::int64_t shift = static_cast<std::int64_t>(n) * steps_per_cycle_;
  for (std::size_t i = 0; i < samples_.size(); ++i) {
    samples_[i].t = static_cast<double>(static_cast<std::int64_t>(i) * stride_ - shift) * dt;
  }
}

base::Status Shear::Advance(std::int64_t max_steps, bool* done) {
  const int snaps = job_.shear.snapshots;
  std::int64_t budget = max_steps;
  while (budget > 0 && done_ < steps_total()) {
    const std::int64_t within = done_ % steps_per_cycle_;
    if (discarded_ < 0 && within == 0 && done_ > 0) {
      TestSteadyAfter(static_cast<int>(done_ / steps_per_cycle_));
    }
    // Undecided: no step is past the discarded cycles, none in the last cycle.
    const std::int64_t discard = discarded_ < 0 ? std::numeric_limits<std::int64_t>::max()
                                                : std::int64_t{discarded_} * steps_per_cycle_;
    const std::int64_t last_cycle = steps_total() - steps_per_cycle_;
    if (within % stride_ == 0) {
      if (done_ >= discard && (within == 0 || within == steps_per_cycle_ / 4)) {
        TakeAngular(within != 0);
      }
      if (done_ >= last_cycle && snaps > 0 && within % (steps_per_cycle_ / 4) == 0 &&
          within / (steps_per_cycle_ / 4) < snaps) {
        TakeSnapshot(2 * std::numbers::pi * static_cast<double>(within) / steps_per_cycle_);
      }
      TakeSample(done_, world_.StepObserved());
      ++done_;
      --budget;
      continue;
    }
    // Plain steps up to the next sample.
    const std::int64_t run = std::min(budget, stride_ - within % stride_);
    world_.Step(run);
    done_ += run;
    budget -= run;
  }
  GS_RETURN_IF_ERROR(world_.CheckHealth());
  *done = discarded_ >= 0 && done_ >= steps_total();
  return base::Status::Ok();
}

ShearResult Shear::Measurements() const {
  ShearResult r;
  const int s = job_.shear.samples_per_cycle;
  r.steps_per_cycle = steps_per_cycle_;
  r.dt = world_.params().dt;
  r.box_length = l0_;
  r.amplitude = 0.5 * job_.gamma0_eff * l0_;
  r.samples = samples_;
  const double omega = 2 * std::numbers::pi * job_.omega_hat_over_2pi;
  r.cycles_discarded = std::max(discarded_, 0);
  r.steady_reached = job_.shear.steady.on && verdict_.steady;
  r.steady_t_storage = verdict_.t_storage;
  r.steady_t_loss = verdict_.t_loss;
  const std::size_t first = static_cast<std::size_t>(r.cycles_discarded) * s;
  for (int c = 0; c < job_.shear.cycles_average; ++c) {
    const std::size_t b = first + static_cast<std::size_t>(c) * s;
    if (b + s > samples_.size()) break;
    std::vector<double> sigma(s), rr(s), phi(s), ly(s), z(s), syy(s), tw(s);
    for (int k = 0; k < s; ++k) {
      const ShearSample& q = samples_[b + k];
      sigma[k] = q.sigma_xy;
      rr[k] = q.coupled_stress;
      phi[k] = q.phi;
      ly[k] = q.ly;
      z[k] = q.z;
      syy[k] = -q.sigma_yy;
      tw[k] = 0.5 * (q.wall_shear_top + q.wall_shear_bottom);
    }
    r.cycles.push_back(AnalyzeCycle(sigma, job_.gamma0_eff, omega));
    auto mean = [](const std::vector<double>& v) {
      double a = 0;
      for (double q : v) a += q;
      return a / static_cast<double>(v.size());
    };
    auto amplitude = [](const std::vector<double>& v) {
      const auto [lo, hi] = std::minmax_element(v.begin(), v.end());
      return 0.5 * (*hi - *lo);
    };
    const double sbar = mean(sigma), rbar = mean(rr), twbar = mean(tw);
    r.mu_macro.push_back(amplitude(sigma) / job_.pressure_hat);
    // sigma~ at Omega t = pi/4, interpolated when S is not a multiple of 8.
    const double pos = s / 8.0;
    const int k0 = static_cast<int>(std::floor(pos));
    const double frac = pos - k0;
    const double s45 = (1 - frac) * sigma[k0] + frac * sigma[(k0 + 1) % s] - sbar;
    double rmax = 0, dev = 0;
    for (int k = 0; k < s; ++k) {
      rmax = std::max(rmax, std::abs(rr[k] - rbar));
      dev = std::max(dev, std::abs((tw[k] - twbar) - (sigma[k] - sbar)));
    }
    r.coupled_stress_ratio_max.push_back(s45 != 0 ? rmax / std::abs(s45) : 0.0);
    const double samp = amplitude(sigma);
    r.wall_shear_deviation.push_back(samp > 0 ? dev / samp : 0.0);
    r.phi_mean.push_back(mean(phi));
    r.phi_amplitude.push_back(amplitude(phi));
    r.ly_mean.push_back(mean(ly));
    r.ly_amplitude.push_back(amplitude(ly));
    r.z_mean.push_back(mean(z));
    r.z_amplitude.push_back(amplitude(z));
    r.minus_sigma_yy_mean.push_back(mean(syy));
  }
  const int bins = job_.shear.angular_bins;
  auto finish = [&](int base, int count, AngularDistribution* a, std::vector<double>* bs,
                    std::vector<double>* cs) {
    a->theta.resize(bins);
    a->zeta_n.resize(bins);
    a->zeta_t.resize(bins);
    for (int k = 0; k < bins; ++k) {
      a->theta[k] = 2 * std::numbers::pi * (k + 0.5) / bins;
      a->zeta_n[k] = count ? zeta_sum_[base][k] / count : 0;
      a->zeta_t[k] = count ? zeta_sum_[base + 1][k] / count : 0;
    }
    *bs = bc_[base];
    *cs = bc_[base + 1];
    a->a0 = 1.0 / (2 * std::numbers::pi);
    a->b = MeanAndStandardError(*bs).mean;
    a->c = MeanAndStandardError(*cs).mean;
  };
  finish(0, angular_count_[0], &r.angular_strain_zero, &r.b_strain_zero, &r.c_strain_zero);
  finish(2, angular_count_[1], &r.angular_strain_max, &r.b_strain_max, &r.c_strain_max);
  r.snapshots = snapshots_;
  return r;
}

std::string Shear::Save() const {
  // A new member of Shear or SnapshotFrame: write it below, read it back, describe it in
  // dem/state_format.h and bump kStateFormatVersion.
  static_assert(sizeof(Shear) == 512);
  static_assert(sizeof(SnapshotFrame) == 8 + 4 * 24);
  state::ImageWriter image(state::Kind::kShear);
  image.Section("JOB_", [&](base::ByteWriter& w) { PutJob(w, job_); });
  image.Section("SHR_", [&](base::ByteWriter& w) {
    w.PutF64(l0_);
    w.PutI32(steps_per_cycle_);
    w.PutI32(stride_);
    w.PutI64(start_step_);
    w.PutI64(done_);
    w.PutI32(angular_count_[0]);
    w.PutI32(angular_count_[1]);
    if (job_.shear.steady.on) {  // only then, so that every other job's image is as before
      w.PutI32(discarded_);
      w.PutBool(verdict_.steady);
      w.PutF64(verdict_.t_storage);
      w.PutF64(verdict_.t_loss);
    }
  });
  image.Section("SMPL", [&](base::ByteWriter& w) {
    w.PutU64(samples_.size());
    for (const ShearSample& q : samples_) {
      for (double v :
           {q.t, q.gamma, q.sigma_xy, q.sigma_xx, q.sigma_yy, q.coupled_stress, q.ly, q.phi, q.z,
            q.vn, q.pw_top, q.pw_bottom, q.wall_shear_top, q.wall_shear_bottom}) {
        w.PutF64(v);
      }
    }
  });
  image.Section("ANGL", [&](base::ByteWriter& w) {
    for (const auto& z : zeta_sum_) w.PutVector(z);
    for (const auto& b : bc_) w.PutVector(b);
  });
  image.Section("SNAP", [&](base::ByteWriter& w) {
    w.PutU64(snapshots_.size());
    for (const SnapshotFrame& f : snapshots_) {
      w.PutF64(f.phase);
      w.PutVector(f.x);
      w.PutVector(f.y);
      w.PutVector(f.diameter);
      w.PutU64(f.contacts.size());
      for (const ContactRecord& c : f.contacts) {
        w.PutU32(c.i);
        w.PutU32(c.j);
        for (double v : {c.nx, c.ny, c.f_n, c.f_t}) w.PutF64(v);
      }
    }
  });
  image.Section("WRLD", [&](base::ByteWriter& w) { PutWorld(w, world_); });
  return std::move(image).Finish();
}

base::Result<Shear> Shear::Load(std::string_view bytes) {
  auto image = state::ImageReader::Open(bytes, state::Kind::kShear);
  if (!image.ok()) return image.status();
  Shear s;
  image->Section("JOB_", [&](base::ByteReader& r) {
    GetJob(r, &s.job_);
    const ShearParams& sp = s.job_.shear;
    if (r.ok() &&
        (sp.samples_per_cycle < 8 || sp.samples_per_cycle % 4 != 0 || sp.angular_bins < 0 ||
         sp.cycles_discard < 0 || sp.cycles_average < 0 ||
         static_cast<std::int64_t>(std::max(sp.cycles_discard, sp.steady.max)) + sp.cycles_average >
             std::numeric_limits<int>::max())) {
      r.Fail("shear settings out of range (samples_per_cycle, angular_bins or cycle counts)");
    }
  });
  image->Section("SHR_", [&](base::ByteReader& r) {
    r.GetF64(&s.l0_);
    r.GetI32(&s.steps_per_cycle_);
    r.GetI32(&s.stride_);
    r.GetI64(&s.start_step_);
    r.GetI64(&s.done_);
    r.GetI32(&s.angular_count_[0]);
    r.GetI32(&s.angular_count_[1]);
    const SteadyDiscard& sd = s.job_.shear.steady;
    s.discarded_ = s.job_.shear.cycles_discard;
    if (sd.on) {
      r.GetI32(&s.discarded_);
      r.GetBool(&s.verdict_.steady);
      r.GetF64(&s.verdict_.t_storage);
      r.GetF64(&s.verdict_.t_loss);
      if (r.ok() && s.discarded_ != -1 && (s.discarded_ < sd.min || s.discarded_ > sd.max)) {
        r.Fail("cycles discarded " + std::to_string(s.discarded_) + " outside " +
               std::to_string(sd.min) + ".." + std::to_string(sd.max));
      }
    }
    if (!r.ok()) return;
    if (s.steps_per_cycle_ <= 0 || s.stride_ <= 0 ||
        s.steps_per_cycle_ !=
            static_cast<std::int64_t>(s.stride_) * s.job_.shear.samples_per_cycle) {
      r.Fail("steps_per_cycle " + std::to_string(s.steps_per_cycle_) + " is not stride " +
             std::to_string(s.stride_) + " x samples_per_cycle");
    } else if (!(std::isfinite(s.l0_) && s.l0_ > 0) || s.done_ < 0 || s.done_ > s.steps_total() ||
               s.angular_count_[0] < 0 || s.angular_count_[1] < 0) {
      r.Fail("box length, steps done or angular counts out of range");
    }
  });
  image->Section("SMPL", [&](base::ByteReader& r) {
    std::uint64_t count = 0;
    if (!r.GetCount(&count, kMaxSeries, sizeof(ShearSample), "samples")) return;
    s.samples_.resize(count);
    for (ShearSample& q : s.samples_) {
      for (double* v :
           {&q.t, &q.gamma, &q.sigma_xy, &q.sigma_xx, &q.sigma_yy, &q.coupled_stress, &q.ly, &q.phi,
            &q.z, &q.vn, &q.pw_top, &q.pw_bottom, &q.wall_shear_top, &q.wall_shear_bottom}) {
        r.GetF64(v);
      }
    }
  });
  image->Section("ANGL", [&](base::ByteReader& r) {
    const auto bins = static_cast<std::uint64_t>(s.job_.shear.angular_bins);
    for (auto& z : s.zeta_sum_) {
      if (r.GetVector(&z, bins, "angular bins") && z.size() != bins) {
        r.Fail(std::to_string(z.size()) + " angular sums for " + std::to_string(bins) + " bins");
      }
    }
    for (auto& b : s.bc_) r.GetVector(&b, kMaxSeries, "angular fits");
  });
  image->Section("SNAP", [&](base::ByteReader& r) {
    std::uint64_t count = 0;
    if (!r.GetCount(&count, kMaxSnapshots, 8 + 4 * 8, "snapshots")) return;
    s.snapshots_.resize(count);
    for (SnapshotFrame& f : s.snapshots_) {
      r.GetF64(&f.phase);
      r.GetVector(&f.x, kMaxSeries, "snapshot x");
      r.GetVector(&f.y, kMaxSeries, "snapshot y");
      r.GetVector(&f.diameter, kMaxSeries, "snapshot diameters");
      std::uint64_t contacts = 0;
      if (!r.GetCount(&contacts, kMaxSeries, sizeof(ContactRecord), "snapshot contacts")) return;
      f.contacts.resize(contacts);
      for (ContactRecord& c : f.contacts) {
        r.GetU32(&c.i);
        r.GetU32(&c.j);
        for (double* v : {&c.nx, &c.ny, &c.f_n, &c.f_t}) r.GetF64(v);
      }
    }
  });
  image->Section("WRLD", [&](base::ByteReader& r) { GetWorld(r, s.job_, &s.world_); });
  GS_RETURN_IF_ERROR(image->Finish());
  return s;
}

}  // namespace dem
