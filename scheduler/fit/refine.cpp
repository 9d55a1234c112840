#include "fit/refine.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>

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
};

struct Curve {
  double pressure_hat = 0;
  std::vector<Sample> samples;  // ascending gamma0
};

double RelativeError(double value, double err) {
  return std::isfinite(err) && err > 0 && value > 0 ? err / value : 0.05;
}

std::vector<Curve> Curves(std::span<const ModulusPoint> points, const json& group) {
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
      double ls = 0, ll = 0, es = 0, el = 0;
      while (j < mine.size() && SameValue(mine[j]->gamma0_eff, mine[i]->gamma0_eff)) {
        ls += std::log(mine[j]->storage_modulus);
        ll += std::log(mine[j]->loss_modulus);
        es += RelativeError(mine[j]->storage_modulus, mine[j]->storage_modulus_err);
        el += RelativeError(mine[j]->loss_modulus, mine[j]->loss_modulus_err);
        ++j;
      }
      const double n = static_cast<double>(j - i);
      c.samples.push_back({mine[i]->gamma0_eff, std::exp(ls / n) / plateau,
                           std::exp(ll / n) / plateau, es / n / std::sqrt(n),
                           el / n / std::sqrt(n)});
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

// Mean collapse residual of sample j of curve p against the other curves at beta.
double Residual(const std::vector<Curve>& curves, std::size_t p, std::size_t j, double beta,
                bool loss) {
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
      const double var = Rel(s, loss) * Rel(s, loss) + (1 - w) * Rel(o[k], loss) * Rel(o[k], loss) +
                         w * Rel(o[k + 1], loss) * Rel(o[k + 1], loss);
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
  const std::vector<Curve> curves = Curves(points, group);
  // (pressure index, gap index) -> best candidate over the exponents that want it.
  std::map<std::pair<std::size_t, std::size_t>, ProposedAmplitude> best;
  for (const Need& need : needs) {
    for (std::size_t p = 0; p < curves.size(); ++p) {
      const Curve& c = curves[p];
      for (std::size_t k = 0; k + 1 < c.samples.size(); ++k) {
        const double width = std::log(c.samples[k + 1].gamma0 / c.samples[k].gamma0);
        if (width < options.min_gap_ln || !InWindow(c, k, need.loss)) continue;
        const double resid = 0.5 * (Residual(curves, p, k, need.beta, need.loss) +
                                    Residual(curves, p, k + 1, need.beta, need.loss));
        ProposedAmplitude a;
        a.pressure_hat = c.pressure_hat;
        a.gamma0_eff = std::sqrt(c.samples[k].gamma0 * c.samples[k + 1].gamma0);
        a.exponent = need.key;
        a.score = width;
        a.residual = resid;
        a.reason = Reason(need, c, k, width, resid);
        auto [it, fresh] = best.try_emplace({p, k}, a);
        if (!fresh && a.score > it->second.score) it->second = a;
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
                     return a.gamma0_eff < b.gamma0_eff;
                   });
  if (all.empty()) {
    plan.done = true;
    plan.why_done = "no gap left to split";
    return plan;
  }
  const int batch = options.batch > 0 ? options.batch : static_cast<int>(curves.size());
  const std::size_t take = static_cast<std::size_t>(std::min(batch, budget));
  if (all.size() > take) all.resize(take);
  plan.add = std::move(all);
  return plan;
}

}  // namespace gs::fit
