// Everything that defines one job of the seed paper's protocol: the physical point
// (N, seed, mu, pressure_hat, gamma0_eff, omega_hat_over_2pi) and the protocol settings.
//
// Every field here changes the result, so every field enters the job's content key; runtime
// policy (checkpoint cadence, progress reporting) lives elsewhere. Reduced units m0 = kn = d0 = 1.
#pragma once

#include <cstdint>

#include "dem/lever_arm.h"

namespace dem {

// The preparation (growth at fixed walls, then compression by the walls under P). Depends on
// (N, seed, pressure_hat, these settings) and on mu only through mu_growth / mu_compression.
struct PreparationParams {
  double phi_ini = 0.24;           // area fraction of the initial random placement
  double growth_increment = 0.02;  // diameter increment per growth step, units of d0
  double growth_vn_tol = 2e-7;     // relax until Vn / (N kn d0^2) < this after every increment
  std::int64_t growth_relax_cap = 2'000'000;  // steps allowed for one relaxation
  double compress_vn_rel_tol = 1e-4;          // |Vn(w) - Vn(w-1)| / Vn(w) below this ...
  std::int64_t compress_window = 10'000;      // ... between successive windows of this many steps
  double compress_wall_speed_tol = 1e-6;      // ... and both walls slower than this
  std::int64_t compress_step_cap = 4'000'000;
  double mu_growth = 0.0;       // friction during growth (the seed does not say; 0 works)
  double mu_compression = 0.0;  // friction during compression (0: see DESIGN §1 / README)
  double dt = 0.05;
};

// cycles_discard "auto": discard until the per-cycle G' and G'' are steady (dem/steady_state.h),
// at least min and at most max cycles; cycles_discard is then unused.
struct SteadyDiscard {
  bool on = false;
  int min = 4;
  int max = 10;
};

// The oscillatory shear. t = 0 at the end of the discarded cycles.
struct ShearParams {
  int cycles_discard = 10;      // N_ini
  int cycles_average = 10;      // N_T
  int samples_per_cycle = 200;  // stress samples per period; a multiple of 4 (exact phases)
  double dt = 0.05;             // nominal: adjusted down so a period is a whole number of
                                // samples_per_cycle-step blocks
  int angular_bins = 36;        // bins of the contact-angle histograms over [0, 2pi)
  int snapshots = 4;            // force-chain snapshots at phases 0, pi/2, pi, 3pi/2 of the
                                // last cycle (0 disables)
  SteadyDiscard steady;         // off: cycles_discard is the number discarded
};

// Whether the lever arm can change the preparation (it acts only through friction).
inline bool PreparationHasFriction(const PreparationParams& p) {
  return p.mu_growth > 0 || p.mu_compression > 0;
}

struct JobParams {
  int N = 512;
  std::uint64_t seed = 1;
  double mu = 1.0;
  double pressure_hat = 2e-3;
  double gamma0_eff = 1e-3;
  double omega_hat_over_2pi = 1e-3;
  LeverArm lever_arm = LeverArm::kRadius;  // the job spec's contact.lever_arm
  PreparationParams prep;
  ShearParams shear;
};

}  // namespace dem
