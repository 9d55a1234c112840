#include "fit/analysis.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstddef>

namespace gs::fit::detail {
namespace {

// The paper's crossover window of d ln G''/d ln gamma0 (Appendix "Angular frequency dependence").
constexpr double kCrossoverLow = 0.4, kCrossoverHigh = 0.8;

double X(const PressureCurve& c, std::size_t i) {
  return c.amps[i].gamma0 / c.pressure_hat;
}

std::size_t LossPeakIndex(const PressureCurve& c) {
  std::size_t k = 0;
  for (std::size_t i = 1; i < c.amps.size(); ++i) {
    if (c.amps[i].loss > c.amps[k].loss) k = i;
  }
  return k;
}

// G' = C P/gamma0 on the tail points (slope fixed to -1): where it meets the plateau, x = C.
Estimate BendingPoint(const PressureCurve& c, const Estimate& g_res, double tail_level) {
  std::vector<double> v, e;
  for (std::size_t i = 0; i < c.amps.size(); ++i) {
    const Amplitude& a = c.amps[i];
    if (a.storage > tail_level * g_res.value) continue;
    v.push_back(std::log(a.storage / g_res.value * X(c, i)));
    e.push_back(a.storage_err / a.storage);
  }
  if (v.empty()) return {};
  Estimate log_c = WeightedMean(v, e);
  const double rel_res = g_res.error / g_res.value;
  const double err = std::sqrt(log_c.error * log_c.error + rel_res * rel_res);
  return {std::exp(log_c.value), std::exp(log_c.value) * err};
}

Estimate TailSlope(const PressureCurve& c, bool loss, double threshold, std::size_t from) {
  std::vector<std::vector<double>> rows;
  std::vector<double> y, s;
  for (std::size_t i = from; i < c.amps.size(); ++i) {
    const Amplitude& a = c.amps[i];
    const double g = loss ? a.loss : a.storage;
    if (g > threshold) continue;
    rows.push_back({1.0, std::log(a.gamma0)});
    y.push_back(std::log(g));
    s.push_back((loss ? a.loss_err : a.storage_err) / g);
  }
  if (rows.size() < 2) return {};
  const LinearFit f = WeightedLeastSquares(rows, y, s);
  if (!f.ok) return {};
  return {f.coeffs[1], f.errors[1]};
}

// Parabola in ln-ln through the largest interior G'' and its neighbours.
void LossPeak(const PressureCurve& c, CurveFeatures& out) {
  const std::size_t k = LossPeakIndex(c);
  if (k == 0 || k + 1 >= c.amps.size()) return;
  const double x0 = std::log(X(c, k - 1)), x1 = std::log(X(c, k)), x2 = std::log(X(c, k + 1));
  const double y0 = std::log(c.amps[k - 1].loss), y1 = std::log(c.amps[k].loss),
               y2 = std::log(c.amps[k + 1].loss);
  const double d01 = (y1 - y0) / (x1 - x0), d12 = (y2 - y1) / (x2 - x1);
  const double c2 = (d12 - d01) / (x2 - x0);
  if (!(c2 < 0)) {
    out.peak_x = std::exp(x1);
    out.peak_height = std::exp(y1);
    return;
  }
  const double c1 = d01 - c2 * (x0 + x1);  // y = c0 + c1 x + c2 x^2
  const double xv = std::clamp(-c1 / (2 * c2), x0, x2);
  out.peak_x = std::exp(xv);
  out.peak_height = std::exp(y1 + d01 * (xv - x1) + c2 * (xv - x1) * (xv - x0));
}

// Regimes (i) + (ii) below the crossover: G'' = G''_0 + b gamma0, fitted on gamma0/P <= 2 x_c.
Estimate LossPlateau(const PressureCurve& c, double x_c) {
  if (!std::isfinite(x_c)) return {};
  std::vector<std::vector<double>> rows;
  std::vector<double> y, s;
  for (std::size_t i = 0; i < c.amps.size() && X(c, i) <= 2 * x_c; ++i) {
    rows.push_back({1.0, c.amps[i].gamma0});
    y.push_back(c.amps[i].loss);
    s.push_back(c.amps[i].loss_err);
  }
  if (rows.size() < 2) return {};
  const LinearFit f = WeightedLeastSquares(rows, y, s);
  if (!f.ok || !(f.coeffs[0] > 0)) return {};
  return {f.coeffs[0], f.errors[0]};
}

}  // namespace

bool Estimate::ok() const {
  return std::isfinite(value) && std::isfinite(error);
}

Estimate WeightedMean(const std::vector<double>& values, const std::vector<double>& errors) {
  double sw = 0, swv = 0;
  for (std::size_t i = 0; i < values.size(); ++i) {
    const double w = 1 / (errors[i] * errors[i]);
    sw += w;
    swv += w * values[i];
  }
  if (!(sw > 0) || !std::isfinite(sw)) return {};
  const double mean = swv / sw;
  double chi2 = 0;
  for (std::size_t i = 0; i < values.size(); ++i) {
    const double r = (values[i] - mean) / errors[i];
    chi2 += r * r;
  }
  const double dof = static_cast<double>(values.size()) - 1;
  const double widen = dof > 0 ? std::max(1.0, chi2 / dof) : 1.0;
  return {mean, std::sqrt(widen / sw)};
}

Plateau StoragePlateau(const PressureCurve& curve, double x_max) {
  Plateau out;
  std::vector<double> v, e;
  for (std::size_t i = 0; i < curve.amps.size() && X(curve, i) <= x_max; ++i) {
    v.push_back(curve.amps[i].storage);
    e.push_back(curve.amps[i].storage_err);
  }
  if (!v.empty()) {
    out.estimate = WeightedMean(v, e);
    out.rule = "mean_below_x_max";
    out.points = static_cast<int>(v.size());
  } else if (!curve.amps.empty() && X(curve, 0) <= 1.0) {
    out.estimate = {curve.amps[0].storage, curve.amps[0].storage_err};
    out.rule = "smallest_amplitude";
    out.points = 1;
  }
  return out;
}

LinearFit FitResidualModulus(const std::vector<double>& pressure_hat,
                             const std::vector<Estimate>& plateaus) {
  std::vector<std::vector<double>> rows;
  std::vector<double> y, s;
  for (std::size_t i = 0; i < pressure_hat.size(); ++i) {
    rows.push_back({1.0, std::sqrt(pressure_hat[i])});
    y.push_back(plateaus[i].value);
    s.push_back(plateaus[i].error);
  }
  return WeightedLeastSquares(rows, y, s);
}

double LossCrossover(const PressureCurve& c) {
  const std::size_t peak = LossPeakIndex(c);
  std::vector<double> mid, slope;  // ln x at the midpoints, d ln G''/d ln gamma0
  for (std::size_t i = 0; i < peak; ++i) {
    const double dx = std::log(c.amps[i + 1].gamma0 / c.amps[i].gamma0);
    mid.push_back(0.5 * (std::log(X(c, i)) + std::log(X(c, i + 1))));
    slope.push_back(std::log(c.amps[i + 1].loss / c.amps[i].loss) / dx);
  }
  auto crossing = [&](double level, std::size_t from) -> std::ptrdiff_t {
    for (std::size_t i = std::max<std::size_t>(from, 1); i < slope.size(); ++i) {
      if (slope[i - 1] < level && slope[i] >= level) return static_cast<std::ptrdiff_t>(i);
    }
    return -1;
  };
  auto at = [&](double level, std::size_t i) {
    const double t = (level - slope[i - 1]) / (slope[i] - slope[i - 1]);
    return mid[i - 1] + t * (mid[i] - mid[i - 1]);
  };
  const std::ptrdiff_t i_low = crossing(kCrossoverLow, 1);
  if (i_low < 0) return kNaN;
  const std::size_t il = static_cast<std::size_t>(i_low);
  std::size_t ih = il;
  if (slope[il] < kCrossoverHigh) {
    const std::ptrdiff_t i_high = crossing(kCrossoverHigh, il + 1);
    if (i_high < 0) return kNaN;
    ih = static_cast<std::size_t>(i_high);
  }
  return std::exp(0.5 * (at(kCrossoverLow, il) + at(kCrossoverHigh, ih)));
}

CurveFeatures AnalyseCurve(const PressureCurve& curve, const Estimate& g_res, double tail_level) {
  CurveFeatures out;
  if (curve.amps.empty()) return out;
  out.bending_point = BendingPoint(curve, g_res, tail_level);
  LossPeak(curve, out);
  out.storage_tail_slope = TailSlope(curve, false, tail_level * g_res.value, 0);
  const std::size_t peak = LossPeakIndex(curve);
  out.loss_tail_slope = TailSlope(curve, true, tail_level * curve.amps[peak].loss, peak + 1);
  out.x_c = LossCrossover(curve);
  out.loss_plateau = LossPlateau(curve, out.x_c);
  return out;
}

}  // namespace gs::fit::detail
