#include "dem/moduli.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <string>

#include "base/numbers.h"

namespace dem {
namespace {

using base::kNaN;

// The phase 2 pi m / S with m reduced mod S first, so that n k stays exact for high harmonics.
double SamplePhase(std::size_t m, std::size_t samples) {
  return 2.0 * std::numbers::pi * static_cast<double>(m % samples) / static_cast<double>(samples);
}

double Mean(std::span<const double> values) {
  double sum = 0;
  for (double v : values) sum += v;
  return sum / static_cast<double>(values.size());
}

// (-1)^((n-1)/2) for odd n: the value of sin(n pi / 2).
double OddHarmonicSign(int n) {
  return ((n - 1) / 2) % 2 == 0 ? 1.0 : -1.0;
}

double RelativeDifference(double large, double small) {
  return large == 0 ? 0.0 : (large - small) / large;
}

struct Harmonic {
  double storage = 0;  // G'_n, the sin n Omega t coefficient over gamma0
  double loss = 0;     // G''_n, the cos n Omega t coefficient over gamma0
};

// The DFT projection of the fluctuation; valid for 0 < n < S/2, where sin and cos are orthogonal
// with norm S/2 over the samples.
Harmonic ProjectHarmonic(std::span<const double> fluctuation, int n, double gamma0) {
  const std::size_t samples = fluctuation.size();
  double sin_sum = 0, cos_sum = 0;
  for (std::size_t k = 0; k < samples; ++k) {
    const double phase = SamplePhase(static_cast<std::size_t>(n) * k, samples);
    sin_sum += fluctuation[k] * std::sin(phase);
    cos_sum += fluctuation[k] * std::cos(phase);
  }
  const double scale = 2.0 / (static_cast<double>(samples) * gamma0);
  return {sin_sum * scale, cos_sum * scale};
}

CycleModuli InvalidModuli() {
  CycleModuli m;
  for (double* field : {&m.mean_stress, &m.storage_modulus, &m.loss_modulus, &m.storage_modulus_h1,
                        &m.loss_modulus_h1, &m.storage_modulus_m, &m.storage_modulus_l,
                        &m.viscosity_m, &m.viscosity_l, &m.stiffening_ratio, &m.thickening_ratio}) {
    *field = kNaN;
  }
  return m;
}

void FillHarmonics(std::span<const double> fluctuation, double gamma0, int max_harmonic,
                   CycleModuli& m) {
  const int highest = std::min(static_cast<int>(fluctuation.size() / 2) - 1, max_harmonic);
  for (int n = 1; n <= highest; n += 2) {
    const Harmonic h = ProjectHarmonic(fluctuation, n, gamma0);
    m.storage_harmonics.push_back(h.storage);
    m.loss_harmonics.push_back(h.loss);
  }
}

// Ewoldt's minimum-strain and minimum-rate measures: derivatives of the Fourier series at
// gamma = 0 and at gammadot = 0.
void FillEwoldtTangents(double omega, CycleModuli& m) {
  double g_m = 0, eta_m = 0;
  for (std::size_t i = 0; i < m.storage_harmonics.size(); ++i) {
    const int n = static_cast<int>(2 * i + 1);
    g_m += n * m.storage_harmonics[i];
    eta_m += n * m.loss_harmonics[i] * OddHarmonicSign(n);
  }
  m.storage_modulus_m = g_m;
  m.viscosity_m = eta_m / omega;
}

}  // namespace

base::Status ValidateCycle(std::size_t samples, double gamma0, double omega) {
  if (samples < 8 || samples % 4 != 0) {
    return base::Status::InvalidArgument(
        "cycle: samples per cycle must be a multiple of 4 and >= 8, got " +
        std::to_string(samples));
  }
  if (!std::isfinite(gamma0) || gamma0 <= 0) {
    return base::Status::InvalidArgument("cycle: gamma0 must be finite and > 0, got " +
                                         std::to_string(gamma0));
  }
  if (!std::isfinite(omega) || omega <= 0) {
    return base::Status::InvalidArgument("cycle: omega must be finite and > 0, got " +
                                         std::to_string(omega));
  }
  return base::Status::Ok();
}

CycleModuli AnalyzeCycle(std::span<const double> sigma, double gamma0, double omega,
                         int max_harmonic) {
  if (!ValidateCycle(sigma.size(), gamma0, omega).ok()) return InvalidModuli();
  const std::size_t samples = sigma.size();

  CycleModuli m;
  m.mean_stress = Mean(sigma);
  // Projecting the fluctuation rather than sigma keeps a large offset out of the round-off.
  std::vector<double> fluctuation(sigma.begin(), sigma.end());
  for (double& s : fluctuation) s -= m.mean_stress;

  m.storage_modulus = fluctuation[samples / 4] / gamma0;
  m.loss_modulus = std::max(fluctuation[0], fluctuation[samples / 2]) / gamma0;

  FillHarmonics(fluctuation, gamma0, max_harmonic, m);
  if (!m.storage_harmonics.empty()) {
    m.storage_modulus_h1 = m.storage_harmonics[0];
    m.loss_modulus_h1 = m.loss_harmonics[0];
  }
  FillEwoldtTangents(omega, m);
  m.storage_modulus_l = m.storage_modulus;
  m.viscosity_l = fluctuation[0] / (gamma0 * omega);
  m.stiffening_ratio = RelativeDifference(m.storage_modulus_l, m.storage_modulus_m);
  m.thickening_ratio = RelativeDifference(m.viscosity_l, m.viscosity_m);
  return m;
}

MeanError MeanAndStandardError(std::span<const double> values) {
  if (values.empty()) return {kNaN, kNaN};
  const double mean = Mean(values);
  if (values.size() == 1) return {mean, 0.0};
  double squares = 0;
  for (double v : values) squares += (v - mean) * (v - mean);
  const double n = static_cast<double>(values.size());
  const double sample_variance = squares / (n - 1);
  return {mean, std::sqrt(sample_variance / n)};
}

}  // namespace dem
