#include "dem/steady_state.h"

#include <algorithm>
#include <cmath>

namespace dem {

Trend TrendOf(std::span<const double> values, double relative_tolerance) {
  Trend out;
  const std::size_t n = values.size();
  if (n < 3) return out;
  const double count = static_cast<double>(n);
  const double x_mean = (count - 1) / 2;
  double y_sum = 0;
  for (double v : values) y_sum += v;
  const double y_mean = y_sum / count;
  double sxx = 0, sxy = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double dx = static_cast<double>(i) - x_mean;
    sxx += dx * dx;
    sxy += dx * (values[i] - y_mean);
  }
  out.slope = sxy / sxx;
  double residuals = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double r = values[i] - y_mean - out.slope * (static_cast<double>(i) - x_mean);
    residuals += r * r;
  }
  out.standard_error = std::sqrt(residuals / (count - 2) / sxx);
  const double floor = relative_tolerance * std::abs(y_mean);
  const double scale = std::sqrt(out.standard_error * out.standard_error + floor * floor);
  out.t = scale > 0 ? out.slope / scale : 0.0;
  return out;
}

SteadyVerdict TestSteady(std::span<const double> storage, std::span<const double> loss) {
  SteadyVerdict v;
  const std::size_t w = kSteadyWindow;
  if (storage.size() < w || loss.size() < w) return v;
  v.t_storage = TrendOf(storage.last(w)).t;
  v.t_loss = TrendOf(loss.last(w)).t;
  // NaN compares false: a non-finite modulus is never steady.
  v.steady = std::abs(v.t_storage) < kSteadyTCritical && std::abs(v.t_loss) < kSteadyTCritical;
  return v;
}

WaveformModuli WaveformModuliOf(std::span<const double> sigma, double gamma0) {
  const std::size_t s = sigma.size();
  double sum = 0;
  for (double v : sigma) sum += v;
  const double mean = sum / static_cast<double>(s);
  return {(sigma[s / 4] - mean) / gamma0, std::max(sigma[0] - mean, sigma[s / 2] - mean) / gamma0};
}

}  // namespace dem
