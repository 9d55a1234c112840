#include "fit/refine.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <optional>
#include <set>
#include <tuple>

namespace gs::fit {
namespace {

using nlohmann::json;

bool SameValue(double a, double b) {
  return std::abs(a - b) <= 1e-9 * std::max(std::abs(a), std::abs(b));
}

// One amplitude of one pressure, seeds averaged (geometric mean, errors relative).
struct Sample {
  double gamma0 = 0;
  double storage = 0, loss = 0;          // modulus / G'_res(P)
  double storage_rel = 0, loss_rel = 0;  // relative errors
  std::set<std::uint64_t> seeds;         // the packings measured here
};

struct Curve {
  double pressure_hat = 0;
  std::vector<Sample> samples;  // ascending gamma0
};

double RelativeError(double value, double err) {
  return std::isfinite(err) && err > 0 && value > 0 ? err / value : 0.05;
}

// The relative error of a seed average as the fit takes it (fit.h "Seeds", "Error floor"): the
// larger of the packings' standard error and their own errors over sqrt(n), at least the floor.
double AveragedError(const std::vector<double>& logs, double own_rel_sum, double floor) {
  const double n = static_cast<double>(logs.size());
  double mean = 0, ss = 0;
  for (double l : logs) mean += l / n;
  for (double l : logs) ss += (l - mean) * (l - mean);
  const double spread = logs.size() >= 2 ? std::sqrt(ss / (n - 1) / n) : 0;
  return std::max({own_rel_sum / n / std::sqrt(n), spread, floor});
}

std::vector<Curve> Curves(std::span<const ModulusPoint> points, const json& group, double floor) {
  std::vector<std::pair<double, double>> plateaus;
  if (group.contains("g_res") && group["g_res"].contains("plateaus")) {
    for (const json& p : group["g_res"]["plateaus"]) {
      if (p.value("pressure_hat", json()).is_number() && p.value("value", json()).is_number()) {
        plateaus.emplace_back(p["pressure_hat"].get<double>(), p["value"].get<double>());
      }
    }
  }
  std::vector<Curve> curves;
  for (const auto& [pressure, plateau] : plateaus) {
    if (!(plateau > 0)) continue;
    std::vector<const ModulusPoint*> mine;
    for (const ModulusPoint& m : points) {
      if (SameValue(m.pressure_hat, pressure) && m.storage_modulus > 0 && m.loss_modulus > 0 &&
          m.gamma0_eff > 0) {
        mine.push_back(&m);
      }
    }
    std::stable_sort(mine.begin(), mine.end(), [](const ModulusPoint* a, const ModulusPoint* b) {
      return a->gamma0_eff < b->gamma0_eff;
    });
    Curve c{pressure, {}};
    for (std::size_t i = 0; i < mine.size();) {
      std::size_t j = i;
      std::vector<double> ls, ll;
      double es = 0, el = 0;
      Sample sample;
      while (j < mine.size() && SameValue(mine[j]->gamma0_eff, mine[i]->gamma0_eff)) {
        ls.push_back(std::log(mine[j]->storage_modulus));
        ll.push_back(std::log(mine[j]->loss_modulus));
        es += RelativeError(mine[j]->storage_modulus, mine[j]->storage_modulus_err);
        el += RelativeError(mine[j]->loss_modulus, mine[j]->loss_modulus_err);
        sample.seeds.insert(mine[j]->seed);
        ++j;
      }
      const double n = static_cast<double>(j - i);
      double mean_s = 0, mean_l = 0;
      for (std::size_t k = 0; k < ls.size(); ++k) {
        mean_s += ls[k] / n;
        mean_l += ll[k] / n;
      }
      sample.gamma0 = mine[i]->gamma0_eff;
      sample.storage = std::exp(mean_s) / plateau;
      sample.loss = std::exp(mean_l) / plateau;
      sample.storage_rel = AveragedError(ls, es, floor);
      sample.loss_rel = AveragedError(ll, el, floor);
      c.samples.push_back(std::move(sample));
      i = j;
    }
    if (c.samples.size() >= 2) curves.push_back(std::move(c));
  }
  return curves;
}

double Value(const Sample& s, bool loss) {
  return loss ? s.loss : s.storage;
}
double Rel(const Sample& s, bool loss) {
  return loss ? s.loss_rel : s.storage_rel;
}

// How far the straight line through samples k, k+1 of `o` (ln y against x) may be from the curve
// at x: the larger difference from the parabolas through it and either neighbour.
double InterpolationError(const std::vector<Sample>& o, std::size_t k, double shift, double x,
                          bool loss) {
  auto at = [&](std::size_t i) {
    return std::pair{std::log(o[i].gamma0) - shift, std::log(Value(o[i], loss))};
  };
  auto parabola = [&](std::size_t a, std::size_t b, std::size_t c) {
    const auto [xa, ya] = at(a);
    const auto [xb, yb] = at(b);
    const auto [xc, yc] = at(c);
    return ya * (x - xb) * (x - xc) / ((xa - xb) * (xa - xc)) +
           yb * (x - xa) * (x - xc) / ((xb - xa) * (xb - xc)) +
           yc * (x - xa) * (x - xb) / ((xc - xa) * (xc - xb));
  };
  const auto [x0, y0] = at(k);
  const auto [x1, y1] = at(k + 1);
  const double line = y0 + (y1 - y0) * (x - x0) / (x1 - x0);
  double worst = 0;
  if (k > 0) worst = std::max(worst, std::abs(parabola(k - 1, k, k + 1) - line));
  if (k + 2 < o.size()) worst = std::max(worst, std::abs(parabola(k, k + 1, k + 2) - line));
  return worst;
}

// Mean collapse residual of sample j of curve p against the other curves at beta. With
// `interpolation`, the interpolants' own error (InterpolationError) counts as error too: what
// the packing rule asks is whether the points' errors explain the disagreement, and between
// widely spaced amplitudes the straight line is part of it.
double Residual(const std::vector<Curve>& curves, std::size_t p, std::size_t j, double beta,
                bool loss, bool interpolation = false) {
  const Sample& s = curves[p].samples[j];
  const double lx = std::log(s.gamma0) - beta * std::log(curves[p].pressure_hat);
  double sum = 0;
  int n = 0;
  for (std::size_t q = 0; q < curves.size(); ++q) {
    if (q == p) continue;
    const auto& o = curves[q].samples;
    const double shift = beta * std::log(curves[q].pressure_hat);
    for (std::size_t k = 0; k + 1 < o.size(); ++k) {
      const double x0 = std::log(o[k].gamma0) - shift, x1 = std::log(o[k + 1].gamma0) - shift;
      if (lx < x0 || lx > x1) continue;
      const double w = (lx - x0) / (x1 - x0);
      const double y = (1 - w) * std::log(Value(o[k], loss)) + w * std::log(Value(o[k + 1], loss));
      double var = Rel(s, loss) * Rel(s, loss) + (1 - w) * Rel(o[k], loss) * Rel(o[k], loss) +
                   w * Rel(o[k + 1], loss) * Rel(o[k + 1], loss);
      if (interpolation) {
        const double e = InterpolationError(o, k, shift, lx, loss);
        var += e * e;
      }
      const double d = std::log(Value(s, loss)) - y;
      sum += d * d / std::max(var, 1e-12);
      ++n;
      break;
    }
  }
  return n == 0 ? 0 : sum / n;
}

bool InWindow(const Curve& c, std::size_t k, bool loss) {
  const Sample& a = c.samples[k];
  const Sample& b = c.samples[k + 1];
  if (!loss) return b.storage <= 0.95;
  const double base = 3 * c.samples.front().loss;
  return a.loss >= base || b.loss >= base;
}

struct Need {
  const char* key;
  bool loss;
  double beta;
  std::string state;  // "error 0.12 > target 0.02" or "cannot be fitted"
};

std::vector<Need> Needs(const json& group, const RefineOptions& options) {
  std::vector<Need> needs;
  for (const auto& [key, loss] : {std::pair{"beta_prime", false}, {"beta_double_prime", true}}) {
    const double target = loss ? options.target_beta_double_prime : options.target_beta_prime;
    const json e = group.value(key, json::object());
    const json value = e.value("value", json()), error = e.value("error", json());
    char line[96];
    if (!value.is_number() || !error.is_number()) {
      needs.push_back({key, loss, 1.0, "cannot be fitted yet"});
    } else if (error.get<double>() > target) {
      std::snprintf(line, sizeof line, "error %.3g > target %.3g", error.get<double>(), target);
      needs.push_back({key, loss, value.get<double>(), line});
    }
  }
  return needs;
}

std::string Reason(const Need& need, const Curve& c, std::size_t k, double width, double resid) {
  char line[256];
  std::snprintf(line, sizeof line,
                "%s %s: P = %.3g, between gamma0/P = %.3g and %.3g (gap %.2f in ln gamma0, "
                "collapse residual %.2f)",
                need.key, need.state.c_str(), c.pressure_hat, c.samples[k].gamma0 / c.pressure_hat,
                c.samples[k + 1].gamma0 / c.pressure_hat, width, resid);
  return line;
}

std::string PackingReason(const Need& need, const Curve& c, std::size_t j, double resid,
                          std::uint64_t seed, const RefineOptions& options) {
  char line[320];
  std::snprintf(line, sizeof line,
                "%s %s: P = %.3g, gamma0/P = %.3g: a packing (seed %llu, the point's %zu%s): the "
                "pressures disagree beyond the points' errors there (collapse residual %.2f > "
                "%.2f)",
                need.key, need.state.c_str(), c.pressure_hat, c.samples[j].gamma0 / c.pressure_hat,
                static_cast<unsigned long long>(seed), c.samples[j].seeds.size() + 1,
                c.samples[j].seeds.size() + 1 == 2   ? "nd"
                : c.samples[j].seeds.size() + 1 == 3 ? "rd"
                                                     : "th",
                resid, options.packing_residual);
  return line;
}

std::uint64_t NewSeed(const Sample& s) {
  std::uint64_t seed = 1;
  while (s.seeds.count(seed) != 0) ++seed;
  return seed;
}

// The packing a gap asks for, at the end that disagrees most, or nullopt when both have
// max_packings (or the gap's residual is within its errors).
std::optional<ProposedAmplitude> PackingAt(const std::vector<Curve>& curves, std::size_t p,
                                           std::size_t k, const Need& need, double width,
                                           const RefineOptions& options) {
  double resid = 0;
  const double lo = Residual(curves, p, k, need.beta, need.loss, true);
  const double hi = Residual(curves, p, k + 1, need.beta, need.loss, true);
  resid = 0.5 * (lo + hi);
  if (!(resid > options.packing_residual)) return std::nullopt;
  const Curve& c = curves[p];
  std::size_t end = hi > lo ? k + 1 : k;
  if (static_cast<int>(c.samples[end].seeds.size()) >= options.max_packings) {
    end = end == k ? k + 1 : k;
    if (static_cast<int>(c.samples[end].seeds.size()) >= options.max_packings) {
      return std::nullopt;
    }
  }
  ProposedAmplitude a;
  a.pressure_hat = c.pressure_hat;
  a.gamma0_eff = c.samples[end].gamma0;
  a.packing = true;
  a.seed = NewSeed(c.samples[end]);
  a.exponent = need.key;
  a.score = width;
  a.residual = resid;
  a.reason = PackingReason(need, c, end, resid, a.seed, options);
  return a;
}

}  // namespace

RefinePlan ProposeAmplitudes(std::span<const ModulusPoint> points, const json& group,
                             const RefineOptions& options, int budget) {
  RefinePlan plan;
  const std::vector<Need> needs = Needs(group, options);
  if (needs.empty()) {
    plan.done = true;
    plan.why_done = "target reached";
    return plan;
  }
  if (budget <= 0) {
    plan.done = true;
    plan.why_done = "budget spent";
    return plan;
  }
  const std::vector<Curve> curves = Curves(points, group, options.min_relative_error);
  // (pressure index, gap index or point index, packing) -> best candidate over the exponents
  // that want it.
  std::map<std::tuple<std::size_t, std::size_t, bool>, ProposedAmplitude> best;
  auto keep = [&best](std::size_t p, std::size_t at, ProposedAmplitude a) {
    auto [it, fresh] = best.try_emplace({p, at, a.packing}, a);
    if (!fresh && a.score > it->second.score) it->second = std::move(a);
  };
  for (const Need& need : needs) {
    for (std::size_t p = 0; p < curves.size(); ++p) {
      const Curve& c = curves[p];
      for (std::size_t k = 0; k + 1 < c.samples.size(); ++k) {
        const double width = std::log(c.samples[k + 1].gamma0 / c.samples[k].gamma0);
        if (!InWindow(c, k, need.loss)) continue;
        const double resid = 0.5 * (Residual(curves, p, k, need.beta, need.loss) +
                                    Residual(curves, p, k + 1, need.beta, need.loss));
        if (auto packing = PackingAt(curves, p, k, need, width, options)) {
          const std::size_t at = packing->gamma0_eff == c.samples[k].gamma0 ? k : k + 1;
          keep(p, at, std::move(*packing));
          continue;
        }
        if (width < options.min_gap_ln) continue;
        ProposedAmplitude a;
        a.pressure_hat = c.pressure_hat;
        a.gamma0_eff = std::sqrt(c.samples[k].gamma0 * c.samples[k + 1].gamma0);
        a.exponent = need.key;
        a.score = width;
        a.residual = resid;
        a.reason = Reason(need, c, k, width, resid);
        keep(p, k, std::move(a));
      }
    }
  }
  std::vector<ProposedAmplitude> all;
  for (auto& [where, a] : best) all.push_back(std::move(a));
  std::stable_sort(all.begin(), all.end(),
                   [](const ProposedAmplitude& a, const ProposedAmplitude& b) {
                     if (a.score != b.score) return a.score > b.score;
                     if (a.residual != b.residual) return a.residual > b.residual;
                     if (a.pressure_hat != b.pressure_hat) return a.pressure_hat < b.pressure_hat;
                     if (a.gamma0_eff != b.gamma0_eff) return a.gamma0_eff < b.gamma0_eff;
                     return a.packing < b.packing;
                   });
  if (all.empty()) {
    plan.done = true;
    plan.why_done = "no gap left to split";
    return plan;
  }
  const int batch = options.batch > 0 ? options.batch : static_cast<int>(curves.size());
  const int per_amplitude = std::max(1, options.jobs_per_amplitude);
  int left = budget;
  for (ProposedAmplitude& a : all) {
    if (static_cast<int>(plan.add.size()) >= batch) break;
    const int cost = a.packing ? 1 : per_amplitude;
    if (cost > left) continue;
    left -= cost;
    plan.add.push_back(std::move(a));
  }
  if (plan.add.empty()) {
    plan.done = true;
    plan.why_done = "budget spent";
  }
  return plan;
}

}  // namespace gs::fit
