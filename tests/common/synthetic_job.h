// A job.h5 with known numbers, written by WriteJobH5 from a synthetic result: 3 grains in a box
// of length 10, 8 samples per cycle, 1 discarded and 2 averaged cycles with G′ = 0.5, 0.6 and
// G″ = 0.1, 0.15 (σ_xy = cycle mean + G′γ₀ sin Ωt + G″γ₀ cos Ωt), and two snapshots: the first
// with a contact across x = 0, one with a wall disk and one inside the box, the second empty.
#pragma once

#include <cmath>
#include <numbers>
#include <string>

#include "runner/job_output.h"

namespace gs::testing {

inline constexpr int kSamples = 8;
inline constexpr double kGamma0 = 0.01, kBox = 10.0;

inline dem::JobParams SyntheticJob() {
  dem::JobParams j;
  j.N = 3;
  j.seed = 1;
  j.mu = 1.0;
  j.pressure_hat = 1e-3;
  j.gamma0_eff = kGamma0;
  j.omega_hat_over_2pi = 1e-2;
  j.shear.cycles_discard = 1;
  j.shear.cycles_average = 2;
  j.shear.samples_per_cycle = kSamples;
  return j;
}

// σ_xy = mean_c + G′γ₀ sin + G″γ₀ cos in cycle c (c = 0 discarded), with its own mean per cycle.
inline dem::ShearResult SyntheticResult() {
  dem::ShearResult r;
  r.steps_per_cycle = 80;
  r.dt = 0.05;
  r.box_length = kBox;
  r.amplitude = 0.5 * kGamma0 * kBox;
  const double g1[3] = {0.9, 0.5, 0.6}, g2[3] = {0.2, 0.1, 0.15}, mean[3] = {7, 3, -2};
  for (int c = 0; c < 3; ++c) {
    for (int k = 0; k < kSamples; ++k) {
      const double ph = 2 * std::numbers::pi * k / kSamples;
      dem::ShearSample s{};
      s.t = (c - 1) * 100.0 + k;
      s.gamma = kGamma0 * std::sin(ph);
      s.sigma_xy = mean[c] + kGamma0 * (g1[c] * std::sin(ph) + g2[c] * std::cos(ph));
      r.samples.push_back(s);
    }
    if (c == 0) continue;
    dem::CycleModuli m;
    m.storage_modulus = g1[c];
    m.loss_modulus = g2[c];
    r.cycles.push_back(m);
    for (auto* v : {&r.mu_macro, &r.coupled_stress_ratio_max, &r.phi_mean, &r.phi_amplitude,
                    &r.ly_mean, &r.ly_amplitude, &r.z_mean, &r.z_amplitude, &r.minus_sigma_yy_mean,
                    &r.wall_shear_deviation, &r.b_strain_zero, &r.c_strain_zero, &r.b_strain_max,
                    &r.c_strain_max}) {
      v->push_back(1.0);
    }
  }
  // Grain 0 near x = 0 touches grain 1 near x = L (across the periodic boundary) and the
  // bottom wall's disk 4 (id N + 4) below it; grain 2 touches grain 1 directly.
  dem::SnapshotFrame f;
  f.phase = std::numbers::pi / 2;
  f.x = {0.3, 9.4, 8.6};
  f.y = {-2.0, -1.8, -1.0};
  f.diameter = {1.0, 0.6, 1.2};
  f.contacts = {{0, 1, 1, 0, 0.004, 0.0}, {0, 3 + 4, 0, 1, -0.002, 0.0}, {2, 1, 0, 1, 0.001, 0.0}};
  r.snapshots = {f, f};
  r.snapshots[1].contacts.clear();
  return r;
}

// Writes the synthetic job's job.h5 at `path`.
inline base::Status WriteSyntheticJobH5(const std::string& path) {
  const dem::JobParams job = SyntheticJob();
  const dem::ShearResult r = SyntheticResult();
  const PreparationInfo prep{"prep-key", 10, 20};
  return WriteJobH5(path, job, "job-key", prep, r, ResultJson(job, "job-key", prep, r));
}

}  // namespace gs::testing
