// Synthetic moduli tables from known master curves, for the fit tests.
//
// G'  = G'_res(P) g1(x),  g1(x) = (1 + (x/1.5)^2)^(-1/2): a plateau bending into x^-1 at x = 1.5;
// G'' = G'_res(P) g2(x),  g2(x) = (g0 + c x) / (1 + (x/4)^2): a plateau g0, a linear rise c x
//       (crossover at x = g0/c), a peak at x ~ 4 and an x^-1 tail;
// x = gamma0 / P^beta, G'_res = G'_mu + a sqrt(P). Every pressure shares one gamma0 grid, so the
// scaled grids interleave as in a real sweep. Noise is multiplicative, log-normal.
// A packing term (`packing` > 0) stands for the packing-to-packing variation of a real sweep:
// each packing, one (seed, pressure), scales its moduli by exp(packing n1) and moves its bending
// point and its G'' peak by exp(packing n2), exp(packing n3), n drawn once per packing; the
// points' errors stay the cycles' (`noise`), which know nothing of it.
#pragma once

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <numbers>
#include <string>
#include <vector>

#include "base/rng.h"
#include "fit/fit.h"

namespace gs::fit::testing {

struct Synthetic {
  double beta = 1.0;
  double g_mu = 0.26, a = 1.49;  // G'_res = g_mu + a sqrt(P)
  double bend = 1.5, peak = 4.0;
  double g0 = 0.002, rise = 0.1;  // G'' plateau and linear-rise coefficient (over G'_res)
  std::vector<double> pressures = {1e-4, 2.5e-4, 6e-4, 1.5e-3, 3.2e-3};
  double gamma0_from = 1e-6, gamma0_to = 1e-1;
  int amplitudes = 16;
  double noise = 0.03;  // relative
  bool with_errors = true;
  double mu = 1, omega_hat_over_2pi = 1e-4;
  int N = 512;
  std::vector<std::uint64_t> seeds = {1};
  double packing = 0;  // relative size of the packing term; 0: none
};

// The curve of one packing: the master curves' shape moved by the packing term.
struct Packing {
  double scale = 1, bend = 1.5, peak = 4.0;
};

inline Packing DrawPacking(const Synthetic& s, base::Normal& gauss) {
  if (s.packing <= 0) return {1, s.bend, s.peak};
  const double scale = std::exp(s.packing * gauss());
  const double bend = s.bend * std::exp(s.packing * gauss());
  return {scale, bend, s.peak * std::exp(s.packing * gauss())};
}

inline double StorageMaster(double bend, double x) {
  return 1 / std::sqrt(1 + (x / bend) * (x / bend));
}
inline double StorageMaster(const Synthetic& s, double x) {
  return StorageMaster(s.bend, x);
}

inline double LossMaster(const Synthetic& s, double peak, double x) {
  return (s.g0 + s.rise * x) / (1 + (x / peak) * (x / peak));
}
inline double LossMaster(const Synthetic& s, double x) {
  return LossMaster(s, s.peak, x);
}

inline std::vector<ModulusPoint> Generate(const Synthetic& s, std::uint64_t rng_seed) {
  base::Normal gauss(rng_seed);
  base::Normal packings(rng_seed ^ 0x9e3779b97f4a7c15ULL);  // apart, so noise draws stay put
  std::vector<ModulusPoint> out;
  for (std::uint64_t seed : s.seeds) {
    for (double p : s.pressures) {
      const Packing k = DrawPacking(s, packings);
      const double g_res = (s.g_mu + s.a * std::sqrt(p)) * k.scale;
      for (int i = 0; i < s.amplitudes; ++i) {
        const double gamma0 = s.gamma0_from * std::pow(s.gamma0_to / s.gamma0_from,
                                                       static_cast<double>(i) / (s.amplitudes - 1));
        const double x = gamma0 / std::pow(p, s.beta);
        ModulusPoint m;
        m.mu = s.mu;
        m.omega_hat_over_2pi = s.omega_hat_over_2pi;
        m.N = s.N;
        m.seed = seed;
        m.pressure_hat = p;
        m.gamma0_eff = gamma0;
        m.storage_modulus = g_res * StorageMaster(k.bend, x) * std::exp(s.noise * gauss());
        m.loss_modulus = g_res * LossMaster(s, k.peak, x) * std::exp(s.noise * gauss());
        if (s.with_errors) {
          m.storage_modulus_err = s.noise * m.storage_modulus;
          m.loss_modulus_err = s.noise * m.loss_modulus;
        }
        char id[64];
        std::snprintf(id, sizeof id, "p%g-g%02d-s%llu", p, i,
                      static_cast<unsigned long long>(seed));
        m.job_id = std::string(id);
        out.push_back(m);
      }
    }
  }
  return out;
}

}  // namespace gs::fit::testing
