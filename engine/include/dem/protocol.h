// The seed paper's protocol as resumable stages: preparation (growth, compression) and the
// oscillatory shear with its measurements.
//
// Each stage advances in chunks (Advance), so a caller can checkpoint, report progress and
// honour a cancel between chunks; Save()/Load() capture the whole stage state, and a loaded
// stage continues bit-identically. Nothing here does I/O.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "base/status.h"
#include "dem/angular.h"
#include "dem/moduli.h"
#include "dem/protocol_params.h"
#include "dem/steady_state.h"
#include "dem/world.h"

namespace dem {

// Box of the seed: L0 such that the full-size grains fill 0.82 of L0 x L0.
double BoxLengthForN(int n, double phi_full = 0.82);
double FullDiameter(std::uint32_t id);  // 1.0, 0.9, 0.8, 0.7 by id % 4
// Steps of one shear period: the nominal dt shortened so that a period is a whole number of
// samples_per_cycle-step blocks (what Shear::Start uses); 0 when the job's shear is invalid.
std::int64_t ShearStepsPerCycle(const JobParams& job);

// Growth at fixed walls, then compression by the walls under P. Frictionless by default.
class Preparation {
 public:
  enum class Stage : std::uint8_t { kGrowth = 0, kCompression = 1, kDone = 2 };

  static base::Result<Preparation> Start(const JobParams& job);
  // Runs at most max_steps steps; returns a non-ok Status when a relaxation hits its cap or
  // the state blows up. done is set once the packing is ready.
  base::Status Advance(std::int64_t max_steps, bool* done);

  Stage stage() const { return stage_; }
  const char* stage_name() const;
  double progress() const;  // 0..1, rough
  const World& world() const { return world_; }
  World& world() { return world_; }
  double box_length() const { return l0_; }
  std::int64_t growth_steps() const { return growth_steps_; }
  std::int64_t compression_steps() const { return compression_steps_; }
  int increments_done() const { return increments_done_; }
  int increments_total() const { return increments_total_; }

  std::string Save() const;
  static base::Result<Preparation> Load(std::string_view bytes);

 private:
  base::Status AdvanceGrowth(std::int64_t max_steps, std::int64_t* used);
  base::Status AdvanceCompression(std::int64_t max_steps, std::int64_t* used);

  JobParams job_;
  World world_;
  Stage stage_ = Stage::kGrowth;
  double l0_ = 0;
  int increments_total_ = 0;
  int increments_done_ = 0;
  std::int64_t relax_steps_ = 0;  // steps in the current relaxation
  std::int64_t growth_steps_ = 0;
  std::int64_t compression_steps_ = 0;
  std::int64_t window_steps_ = 0;
  double last_window_vn_ = -1;
  bool radii_set_ = false;  // the current increment's radii are in place
};

// One time sample of the shear stage.
struct ShearSample {
  double t, gamma, sigma_xy, sigma_xx, sigma_yy, coupled_stress, ly, phi, z, vn, pw_top, pw_bottom,
      wall_shear_top, wall_shear_bottom;
};

struct SnapshotFrame {
  double phase;                        // Omega t of the frame within the last cycle
  std::vector<double> x, y, diameter;  // by grain id
  std::vector<ContactRecord> contacts;
};

struct ShearResult {
  int steps_per_cycle = 0;
  double dt = 0;  // the dt actually used (a period is whole steps)
  double box_length = 0;
  double amplitude = 0;              // A = gamma0_eff L0 / 2
  std::vector<ShearSample> samples;  // every cycle; t < 0 in the discarded ones
  std::vector<CycleModuli> cycles;   // the averaged cycles
  // Per averaged cycle:
  std::vector<double> mu_macro, coupled_stress_ratio_max, phi_mean, phi_amplitude, ly_mean,
      ly_amplitude, z_mean, z_amplitude, minus_sigma_yy_mean, wall_shear_deviation;
  AngularDistribution angular_strain_zero;  // at Omega t = 2 n pi, averaged over cycles
  AngularDistribution angular_strain_max;   // at Omega t = (2 n + 1/2) pi
  std::vector<double> b_strain_zero, c_strain_zero, b_strain_max, c_strain_max;  // per cycle
  std::vector<SnapshotFrame> snapshots;
  // The cycles discarded before the averaged ones: cycles_discard, or with steady.on the
  // number the steady-state test chose; then steady_reached says whether it passed (false:
  // steady.max was reached first) and steady_t_* are its statistics at the last test.
  int cycles_discarded = 0;
  bool steady_reached = false;
  double steady_t_storage = 0, steady_t_loss = 0;
};

class Shear {
 public:
  // Takes the prepared world, switches the job's friction on and starts the drive.
  static base::Result<Shear> Start(const JobParams& job, World prepared, double box_length);
  base::Status Advance(std::int64_t max_steps, bool* done);
  double progress() const;
  int cycle() const;  // 1-based cycle being run
  // While a steady.on job still discards, cycles_total() and steps_total() assume steady.max.
  int cycles_total() const;
  int cycles_discarded() const { return discarded_; }  // -1 while the test has not passed
  std::int64_t steps_done() const;
  std::int64_t steps_total() const;
  const World& world() const { return world_; }

  // The measurements; valid once Advance reported done.
  ShearResult Measurements() const;

  std::string Save() const;
  static base::Result<Shear> Load(std::string_view bytes);

 private:
  void TakeSample(std::int64_t k, const Observables& o);
  void TakeAngular(bool strain_max);
  void TakeSnapshot(double phase);
  // At the end of completed cycle n of a steady.on job that is still discarding.
  void TestSteadyAfter(int n);

  JobParams job_;
  World world_;
  double l0_ = 0;
  int steps_per_cycle_ = 0;
  int stride_ = 1;
  std::int64_t start_step_ = 0;  // world step at which the shear began
  std::int64_t done_ = 0;        // shear steps done
  std::vector<ShearSample> samples_;
  std::vector<double> zeta_sum_[4];  // zero: n, t; max: n, t
  std::vector<double> bc_[4];        // per cycle b0, c0, bmax, cmax
  int angular_count_[2] = {0, 0};
  std::vector<SnapshotFrame> snapshots_;
  int discarded_ = -1;  // cycles discarded; -1 while a steady.on job is still discarding
  SteadyVerdict verdict_;
};

}  // namespace dem
