#include "fit/collapse.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>

#include "base/numbers.h"
#include "fit/least_squares.h"

namespace gs::fit::detail {
namespace {

using base::kNaN;

struct Interpolant {
  bool covered = false;
  double log_y = 0, var = 0;
};

// Curve q at ln gamma0 = target (p's point moved onto q's axis), linear in ln x.
Interpolant Interpolate(const CollapseCurve& q, double target) {
  const std::vector<double>& g = q.log_gamma0;
  if (g.size() < 2 || target < g.front() || target > g.back()) return {};
  std::size_t k =
      static_cast<std::size_t>(std::upper_bound(g.begin(), g.end(), target) - g.begin());
  k = std::clamp<std::size_t>(k, 1, g.size() - 1) - 1;
  const double width = g[k + 1] - g[k];
  const double t = width > 0 ? (target - g[k]) / width : 0.0;
  Interpolant out;
  out.covered = true;
  out.log_y = (1 - t) * q.log_y[k] + t * q.log_y[k + 1];
  out.var = (1 - t) * (1 - t) * q.var_log_y[k] + t * t * q.var_log_y[k + 1];
  return out;
}

// The best-overlap rule: beta values with less than half the best term count are not compared,
// so that S cannot improve merely because the curves slid apart.
std::vector<bool> Admissible(const std::vector<Quality>& q) {
  int best = 0;
  for (const Quality& v : q) best = std::max(best, v.terms);
  std::vector<bool> ok(q.size());
  for (std::size_t i = 0; i < q.size(); ++i) {
    ok[i] = std::isfinite(q[i].s) && q[i].terms >= 2 && 2 * q[i].terms >= best;
  }
  return ok;
}

std::vector<Quality> Scan(std::span<const CollapseCurve> curves, double lo, double hi, int steps) {
  std::vector<Quality> q(static_cast<std::size_t>(steps) + 1);
  for (int i = 0; i <= steps; ++i) {
    q[static_cast<std::size_t>(i)] = CollapseQuality(curves, lo + (hi - lo) * i / steps);
  }
  return q;
}

std::ptrdiff_t ArgMin(const std::vector<Quality>& q, const std::vector<bool>& ok) {
  std::ptrdiff_t best = -1;
  for (std::size_t i = 0; i < q.size(); ++i) {
    if (ok[i] && (best < 0 || q[i].s < q[static_cast<std::size_t>(best)].s)) {
      best = static_cast<std::ptrdiff_t>(i);
    }
  }
  return best;
}

struct Parabola {
  bool convex = false;
  double vertex = 0, c2 = 0;
};

// Least squares S = c0 + c1 u + c2 u^2 in u = beta - centre (centred for conditioning).
Parabola FitParabola(const std::vector<double>& beta, const std::vector<double>& s, double centre) {
  std::vector<std::vector<double>> rows;
  for (double b : beta) {
    const double u = b - centre;
    rows.push_back({1, u, u * u});
  }
  const LinearFit f = WeightedLeastSquares(rows, s, std::vector<double>(s.size(), 1.0));
  if (!f.ok || !(f.coeffs[2] > 0)) return {};
  return {true, centre - f.coeffs[1] / (2 * f.coeffs[2]), f.coeffs[2]};
}

}  // namespace

Quality CollapseQuality(std::span<const CollapseCurve> curves, double beta) {
  double sum = 0;
  int terms = 0;
  for (std::size_t p = 0; p < curves.size(); ++p) {
    const CollapseCurve& cp = curves[p];
    for (std::size_t j = 0; j < cp.log_gamma0.size(); ++j) {
      double weight = 0, weighted = 0;
      for (std::size_t q = 0; q < curves.size(); ++q) {
        if (q == p) continue;
        const double target = cp.log_gamma0[j] - beta * (cp.log_p - curves[q].log_p);
        const Interpolant in = Interpolate(curves[q], target);
        if (!in.covered || !(in.var > 0)) continue;
        weight += 1 / in.var;
        weighted += in.log_y / in.var;
      }
      if (weight == 0) continue;
      const double r = cp.log_y[j] - weighted / weight;
      sum += r * r / (cp.var_log_y[j] + 1 / weight);
      ++terms;
    }
  }
  return {terms > 0 ? sum / terms : kNaN, terms};
}

std::vector<QualitySample> QualityCurve(std::span<const CollapseCurve> curves, double lo, double hi,
                                        int samples) {
  std::vector<QualitySample> out;
  if (samples < 2 || !(hi > lo)) return out;
  const std::vector<Quality> q = Scan(curves, lo, hi, samples - 1);
  const std::vector<bool> ok = Admissible(q);
  for (std::size_t i = 0; i < q.size(); ++i) {
    const double beta = lo + (hi - lo) * static_cast<double>(i) / (samples - 1);
    out.push_back({beta, ok[i] ? q[i].s : kNaN, q[i].terms});
  }
  return out;
}

CollapseMinimum MinimiseQuality(std::span<const CollapseCurve> curves, double lo, double hi,
                                int steps) {
  CollapseMinimum out;
  if (!(hi > lo) || steps < 4) {
    out.problem = "empty beta range";
    return out;
  }
  const std::vector<Quality> coarse = Scan(curves, lo, hi, steps);
  const std::vector<bool> ok = Admissible(coarse);
  const std::ptrdiff_t best = ArgMin(coarse, ok);
  if (best < 0) {
    out.problem = "the curves of different pressures do not overlap for any beta in range";
    return out;
  }
  const std::size_t ib = static_cast<std::size_t>(best);
  out.at_edge = ib == 0 || ib + 1 == coarse.size();
  double s_max = coarse[ib].s;
  for (std::size_t i = 0; i < coarse.size(); ++i) {
    if (ok[i]) s_max = std::max(s_max, coarse[i].s);
  }
  // Noise alone moves S by ~sqrt(2/N) as the curves slide past each other; a collapse that
  // constrains beta makes S at least double somewhere in the range.
  out.flat = s_max - coarse[ib].s < std::max(1.0, coarse[ib].s);
  out.scan_min = coarse[ib].s;
  out.scan_max = s_max;
  // Window: where S stays within ~3 sigma (delta chi2 = 9, widened like the error) of the grid
  // minimum, and at least two grid steps either side.
  const double s_min = coarse[ib].s;
  const double delta = 9.0 * std::max(1.0, s_min) / coarse[ib].terms;
  std::size_t left = ib, right = ib;
  while (left > 0 && ok[left - 1] && coarse[left - 1].s <= s_min + delta) --left;
  while (right + 1 < coarse.size() && ok[right + 1] && coarse[right + 1].s <= s_min + delta) {
    ++right;
  }
  left = ib - std::min(ib, std::max<std::size_t>(ib - left + 1, 2));
  right = std::min(coarse.size() - 1, ib + std::max<std::size_t>(right - ib + 1, 2));
  const double step = (hi - lo) / steps;
  const double fine_lo = lo + step * static_cast<double>(left);
  const double fine_hi = lo + step * static_cast<double>(right);
  const int fine_steps = 80;
  const std::vector<Quality> fine = Scan(curves, fine_lo, fine_hi, fine_steps);
  std::vector<bool> fine_ok(fine.size());
  for (std::size_t i = 0; i < fine.size(); ++i) {
    fine_ok[i] = std::isfinite(fine[i].s) && 2 * fine[i].terms >= coarse[ib].terms;
  }
  const std::ptrdiff_t fbest = ArgMin(fine, fine_ok);
  if (fbest < 0) {
    out.problem = "no admissible beta near the scan minimum";
    return out;
  }
  const Quality at = fine[static_cast<std::size_t>(fbest)];
  const double beta_best = fine_lo + (fine_hi - fine_lo) * static_cast<double>(fbest) / fine_steps;
  const double fdelta = 9.0 * std::max(1.0, at.s) / at.terms;
  std::vector<double> bs, ss;
  for (std::size_t i = 0; i < fine.size(); ++i) {
    if (fine_ok[i] && fine[i].s <= at.s + fdelta) {
      bs.push_back(fine_lo + (fine_hi - fine_lo) * static_cast<double>(i) / fine_steps);
      ss.push_back(fine[i].s);
    }
  }
  if (bs.size() < 5) {  // too sharp for the window: use every admissible fine point
    bs.clear();
    ss.clear();
    for (std::size_t i = 0; i < fine.size(); ++i) {
      if (!fine_ok[i]) continue;
      bs.push_back(fine_lo + (fine_hi - fine_lo) * static_cast<double>(i) / fine_steps);
      ss.push_back(fine[i].s);
    }
  }
  const Parabola par = FitParabola(bs, ss, beta_best);
  out.ok = true;
  out.beta = beta_best;
  out.quality = at.s;
  out.terms = at.terms;
  out.curvature_error = kNaN;
  if (par.convex) {
    out.curvature_error = 1 / std::sqrt(at.terms * par.c2);
    if (par.vertex >= fine_lo && par.vertex <= fine_hi) {
      const Quality v = CollapseQuality(curves, par.vertex);
      if (std::isfinite(v.s) && 2 * v.terms >= coarse[ib].terms) {
        out.beta = par.vertex;
        out.quality = v.s;
        out.terms = v.terms;
      }
    }
  }
  return out;
}

}  // namespace gs::fit::detail
