// beta' and beta'' of one group: the collapse minimum and its statistical and systematic errors.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <numbers>

#include "base/rng.h"
#include "fit/analysis.h"

namespace gs::fit::detail {
namespace {

struct Window {
  std::string name;
  CollapseWindow cw;
};

std::vector<double> Plateaus(const std::vector<PressureCurve>& curves, double x_max) {
  std::vector<double> g_res;
  for (const PressureCurve& c : curves) g_res.push_back(StoragePlateau(c, x_max).estimate.value);
  return g_res;
}

// The collapse of the windowed curves, normalised by the plateaus of the full curves.
std::vector<CollapseCurve> WindowData(const std::vector<PressureCurve>& curves,
                                      const CollapseWindow& w, bool loss) {
  return CollapseData(curves, Plateaus(curves, w.plateau_x_max), loss, w);
}

std::vector<WindowSpan> Spans(const std::vector<CollapseCurve>& curves) {
  std::vector<WindowSpan> spans;
  for (const CollapseCurve& c : curves) {
    spans.push_back({c.pressure_hat, std::exp(c.log_gamma0.front()), std::exp(c.log_gamma0.back()),
                     static_cast<int>(c.log_gamma0.size())});
  }
  return spans;
}

double StdDev(const std::vector<double>& v) {
  if (v.size() < 2) return kNaN;
  double mean = 0;
  for (double x : v) mean += x;
  mean /= static_cast<double>(v.size());
  double ss = 0;
  for (double x : v) ss += (x - mean) * (x - mean);
  return std::sqrt(ss / static_cast<double>(v.size() - 1));
}

double Widening(const CollapseMinimum& m) {
  return std::sqrt(std::max(1.0, m.quality));
}

// Replicas with every modulus redrawn log-normally within its error and the plateaus
// re-estimated, each minimised in a window around the main minimum.
void Bootstrap(const std::vector<PressureCurve>& curves, const ExponentOptions& o, Exponents& e) {
  if (o.bootstrap_replicas < 2) return;
  base::Normal normal(o.seed);
  auto window = [&](const CollapseMinimum& m) {
    const double step = (o.beta_max - o.beta_min) / o.steps;
    const double sigma = std::isfinite(m.curvature_error) ? m.curvature_error : step;
    const double half =
        std::clamp(12 * sigma * Widening(m), 6 * step, 0.25 * (o.beta_max - o.beta_min));
    return std::pair{std::max(o.beta_min, m.beta - half), std::min(o.beta_max, m.beta + half)};
  };
  const auto [s_lo, s_hi] = window(e.storage.minimum);
  const auto [l_lo, l_hi] = window(e.loss.minimum);
  std::vector<double> storage, loss;
  for (int r = 0; r < o.bootstrap_replicas; ++r) {
    // Each modulus redrawn within its relative error, which the replica keeps.
    std::vector<PressureCurve> replica = curves;
    for (PressureCurve& c : replica) {
      for (Amplitude& a : c.amps) {
        const double rs = a.storage_err / a.storage, rl = a.loss_err / a.loss;
        a.storage *= std::exp(rs * normal());
        a.loss *= std::exp(rl * normal());
        a.storage_err = rs * a.storage;
        a.loss_err = rl * a.loss;
      }
    }
    const CollapseMinimum ms =
        MinimiseQuality(WindowData(replica, o.window, false), s_lo, s_hi, 40);
    const CollapseMinimum ml = MinimiseQuality(WindowData(replica, o.window, true), l_lo, l_hi, 40);
    if (ms.ok) storage.push_back(ms.beta);
    if (ml.ok) loss.push_back(ml.beta);
  }
  e.storage.bootstrap_error = StdDev(storage);
  e.loss.bootstrap_error = StdDev(loss);
}

// Leave one pressure out (needs at least three pressures, so two remain to collapse).
void Jackknife(const std::vector<PressureCurve>& curves, const ExponentOptions& o, Exponents& e) {
  const std::size_t n = curves.size();
  if (n < 3) return;
  std::vector<double> storage, loss;
  for (std::size_t drop = 0; drop < n; ++drop) {
    std::vector<PressureCurve> rest;
    for (std::size_t p = 0; p < n; ++p) {
      if (p != drop) rest.push_back(curves[p]);
    }
    const CollapseMinimum ms =
        MinimiseQuality(WindowData(rest, o.window, false), o.beta_min, o.beta_max, o.steps);
    const CollapseMinimum ml =
        MinimiseQuality(WindowData(rest, o.window, true), o.beta_min, o.beta_max, o.steps);
    if (ms.ok && !ms.at_edge) storage.push_back(ms.beta);
    if (ml.ok && !ml.at_edge) loss.push_back(ml.beta);
  }
  auto spread = [n](const std::vector<double>& b) {
    if (b.size() != n) return kNaN;  // a failed leave-out: no honest jackknife
    double mean = 0;
    for (double x : b) mean += x;
    mean /= static_cast<double>(n);
    double ss = 0;
    for (double x : b) ss += (x - mean) * (x - mean);
    return std::sqrt(ss * static_cast<double>(n - 1) / static_cast<double>(n));
  };
  e.storage.jackknife_error = spread(storage);
  e.loss.jackknife_error = spread(loss);
}

std::vector<Window> Variants(const std::vector<PressureCurve>& curves, const CollapseWindow& w) {
  double lo = INFINITY, hi = -INFINITY;
  for (const PressureCurve& c : curves) {
    for (const Amplitude& a : c.amps) {
      const double lx = std::log(a.gamma0 / c.pressure_hat);
      lo = std::min(lo, lx);
      hi = std::max(hi, lx);
    }
  }
  const double quarter = 0.25 * (hi - lo);
  std::vector<Window> out(8, Window{"", w});
  out[0].name = "without the lowest quarter of ln(gamma0/P)";
  out[0].cw.log_x_lo = lo + quarter;
  out[1].name = "without the highest quarter of ln(gamma0/P)";
  out[1].cw.log_x_hi = hi - quarter;
  out[2].name = "plateau_x_max / 3";
  out[2].cw.plateau_x_max /= 3;
  out[3].name = "plateau_x_max * 3";
  out[3].cw.plateau_x_max *= 3;
  out[4].name = "storage_window_level 0.8";
  out[4].cw.storage_level = 0.8;
  out[5].name = "storage_window_level 0.95";
  out[5].cw.storage_level = 0.95;
  out[6].name = "loss_window_factor 2";
  out[6].cw.loss_factor = 2;
  out[7].name = "loss_window_factor 5";
  out[7].cw.loss_factor = 5;
  return out;
}

void Systematics(const std::vector<PressureCurve>& curves, const ExponentOptions& o, Exponents& e) {
  for (Exponent* x : {&e.storage, &e.loss}) x->systematic_error = 0;
  for (const Window& w : Variants(curves, o.window)) {
    for (bool loss : {false, true}) {
      Exponent& x = loss ? e.loss : e.storage;
      const std::vector<CollapseCurve> data = WindowData(curves, w.cw, loss);
      Variant v{w.name, kNaN};
      if (data.size() >= 2) {
        const CollapseMinimum m = MinimiseQuality(data, o.beta_min, o.beta_max, o.steps);
        if (m.ok && !m.at_edge) v.beta = m.beta;
      }
      if (std::isfinite(v.beta)) {
        x.systematic_error = std::max(x.systematic_error, std::abs(v.beta - x.minimum.beta));
      }
      x.variants.push_back(v);
    }
  }
}

// The jackknife of n pressures is itself uncertain by about 1/sqrt(2(n-1)); it replaces the
// (widened) statistical error only when larger beyond twice that, i.e. when the pressures
// disagree more than the point errors allow.
void CombineErrors(Exponent& x, std::size_t pressures) {
  const CollapseMinimum& m = x.minimum;
  double stat = m.curvature_error;
  if (std::isfinite(x.bootstrap_error)) {
    stat = std::isfinite(stat) ? std::max(stat, x.bootstrap_error) : x.bootstrap_error;
  }
  stat *= Widening(m);
  if (std::isfinite(x.jackknife_error) && pressures >= 3) {
    const double noise = 1 / std::sqrt(2.0 * static_cast<double>(pressures - 1));
    if (!std::isfinite(stat) || x.jackknife_error > (1 + 2 * noise) * stat) {
      stat = x.jackknife_error;
    }
  }
  x.error = stat;
}

}  // namespace

double LossPlateauLevel(const PressureCurve& curve, double x_max) {
  std::vector<double> low;
  for (const Amplitude& a : curve.amps) {
    if (a.gamma0 / curve.pressure_hat <= x_max) low.push_back(a.loss);
  }
  if (low.empty()) return curve.amps.empty() ? kNaN : curve.amps.front().loss;
  std::sort(low.begin(), low.end());
  const std::size_t n = low.size();
  return n % 2 ? low[n / 2] : 0.5 * (low[n / 2 - 1] + low[n / 2]);
}

std::vector<CollapseCurve> CollapseData(const std::vector<PressureCurve>& curves,
                                        const std::vector<double>& g_res, bool loss,
                                        const CollapseWindow& w) {
  std::vector<CollapseCurve> out;
  for (std::size_t p = 0; p < curves.size(); ++p) {
    const PressureCurve& curve = curves[p];
    const double loss_level = w.loss_factor * LossPlateauLevel(curve, w.plateau_x_max);
    CollapseCurve c;
    c.log_p = std::log(curve.pressure_hat);
    c.pressure_hat = curve.pressure_hat;
    bool inside = false;  // once an amplitude enters the window, all larger ones follow
    for (const Amplitude& a : curve.amps) {
      const double g = loss ? a.loss : a.storage;
      inside = inside || (loss ? g >= loss_level : g <= w.storage_level * g_res[p]);
      const double lx = std::log(a.gamma0 / curve.pressure_hat);
      if (!inside || lx < w.log_x_lo || lx > w.log_x_hi) continue;
      const double rel = (loss ? a.loss_err : a.storage_err) / g;
      c.log_gamma0.push_back(std::log(a.gamma0));
      c.log_y.push_back(std::log(g / g_res[p]));
      c.var_log_y.push_back(rel * rel);
    }
    if (c.log_gamma0.size() >= 2) out.push_back(std::move(c));
  }
  return out;
}

Exponents FitExponents(const std::vector<PressureCurve>& curves, const ExponentOptions& o) {
  Exponents e;
  const std::vector<CollapseCurve> storage = WindowData(curves, o.window, false);
  const std::vector<CollapseCurve> loss = WindowData(curves, o.window, true);
  e.storage.minimum = MinimiseQuality(storage, o.beta_min, o.beta_max, o.steps);
  e.loss.minimum = MinimiseQuality(loss, o.beta_min, o.beta_max, o.steps);
  e.storage.window = Spans(storage);
  e.loss.window = Spans(loss);
  // Without two pressures past the plateau there is nothing to collapse: not an overlap problem.
  if (storage.size() < 2) {
    e.storage.minimum.ok = false;
    e.storage.minimum.problem =
        "fewer than two pressures have two amplitudes with G'/G'_res <= storage_window_level, so "
        "the data do not determine the exponent (no amplitude past the bending point?)";
  }
  if (loss.size() < 2) {
    e.loss.minimum.ok = false;
    e.loss.minimum.problem =
        "fewer than two pressures have two amplitudes past the first with G'' >= "
        "loss_window_factor times their G'' plateau, so the data do not determine the exponent "
        "(no amplitude past the Omega-set plateau?)";
  }
  if (!e.storage.minimum.ok || !e.loss.minimum.ok) return e;
  Bootstrap(curves, o, e);
  Jackknife(curves, o, e);
  Systematics(curves, o, e);
  CombineErrors(e.storage, curves.size());
  CombineErrors(e.loss, curves.size());
  return e;
}

}  // namespace gs::fit::detail
