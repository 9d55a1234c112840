#include "fit/fit.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <iomanip>
#include <map>
#include <numbers>
#include <set>
#include <sstream>
#include <tuple>

#include "fit/analysis.h"

namespace gs::fit {
namespace {

using detail::Amplitude;
using detail::Estimate;
using detail::PressureCurve;
using nlohmann::json;

// A flat collapse whose smallest S exceeds this is called disagreeing rather than slope-less:
// the points' errors would have to be twice as large for the pressures to agree.
constexpr double kDisagreeingQuality = 4;

json Num(double v) {
  return std::isfinite(v) ? json(v) : json(nullptr);
}
json Est(const Estimate& e) {
  return {{"value", Num(e.value)}, {"error", Num(e.error)}};
}

bool Same(double a, double b) {
  return a == b || std::abs(a - b) <= 1e-9 * std::max(std::abs(a), std::abs(b));
}

// Values equal within rounding map to the first (smallest) of their run, so that sorting and
// grouping can then compare exactly.
class Canonical {
 public:
  explicit Canonical(std::vector<double> values) : sorted_(std::move(values)) {
    std::sort(sorted_.begin(), sorted_.end());
    for (double v : sorted_) {
      rep_.push_back(!rep_.empty() && Same(v, rep_.back()) ? rep_.back() : v);
    }
  }
  double operator()(double v) const {
    const auto it = std::lower_bound(sorted_.begin(), sorted_.end(), v);
    return rep_[static_cast<std::size_t>(it - sorted_.begin())];
  }

 private:
  std::vector<double> sorted_, rep_;
};

// Job ids in numeric order ("3" before "10"); ids that are not numbers after them, as text.
struct JobIdOrder {
  static bool Numeric(const std::string& s) {
    return !s.empty() &&
           std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; });
  }
  bool operator()(const std::string& a, const std::string& b) const {
    const bool na = Numeric(a), nb = Numeric(b);
    if (na != nb) return na;
    if (na && a.size() != b.size()) return a.size() < b.size();
    return a < b;
  }
};

std::string Describe(const ModulusPoint& p) {
  std::ostringstream s;
  s << "point";
  if (!p.job_id.empty()) s << " " << p.job_id;
  s << " (pressure_hat=" << p.pressure_hat << ", gamma0_eff=" << p.gamma0_eff << ", seed=" << p.seed
    << ")";
  return s.str();
}

// "" when the point can enter a fit, else why not.
std::string Problem(const ModulusPoint& p) {
  auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  // NaN or 0 (one averaged cycle has no spread): unknown, the assumed relative error applies.
  auto error_ok = [&](double e) { return std::isnan(e) || e == 0 || positive(e); };
  const std::pair<bool, const char*> checks[] = {
      {positive(p.pressure_hat), "pressure_hat is not a positive number"},
      {positive(p.gamma0_eff), "gamma0_eff is not a positive number"},
      {std::isfinite(p.storage_modulus), "storage_modulus is not finite (NaN)"},
      {std::isfinite(p.loss_modulus), "loss_modulus is not finite (NaN)"},
      {error_ok(p.storage_modulus_err), "storage_modulus_err is not positive"},
      {error_ok(p.loss_modulus_err), "loss_modulus_err is not positive"},
  };
  for (const auto& [ok, what] : checks) {
    if (!ok) return Describe(p) + ": " + what;
  }
  return "";
}

struct ErrorBook {
  int assumed = 0, seed_averaged = 0, max_seeds = 1, at_floor = 0;
  std::set<double> assumed_levels;
  double min_relative_error = 0;
};

// Seed average of the storage (or loss) modulus at one (P, gamma0) (fit.h, "Seeds").
void Average(const std::vector<const ModulusPoint*>& pts, double default_rel, bool loss,
             double& mean, double& err, ErrorBook& book) {
  const double n = static_cast<double>(pts.size());
  double sum = 0, own2 = 0;
  bool measured = true;
  for (const ModulusPoint* p : pts) {
    const double v = loss ? p->loss_modulus : p->storage_modulus;
    double e = loss ? p->loss_modulus_err : p->storage_modulus_err;
    if (e == 0) e = std::numeric_limits<double>::quiet_NaN();
    const bool given = !std::isnan(e) && std::isnan(p->assumed_relative_error);
    if (std::isnan(e)) e = default_rel * v;
    if (!given) {
      measured = false;
      book.assumed_levels.insert(std::isnan(p->assumed_relative_error) ? default_rel
                                                                       : p->assumed_relative_error);
    }
    sum += v;
    own2 += e * e;
  }
  mean = sum / n;
  const double own = std::sqrt(own2) / n;
  double sem = 0;
  if (pts.size() >= 2) {
    double ss = 0;
    for (const ModulusPoint* p : pts) {
      const double v = loss ? p->loss_modulus : p->storage_modulus;
      ss += (v - mean) * (v - mean);
    }
    sem = std::sqrt(ss / (n - 1) / n);
  }
  if (pts.size() >= 2 && !measured && sem > 0) {
    err = sem;  // the seed-to-seed spread replaces an assumed error
  } else {
    err = std::max(sem, own);
    if (!measured && !loss) ++book.assumed;
  }
}

// Points by (pressure, gamma0), pressures equal within rounding filed under one value.
std::vector<std::pair<double, const ModulusPoint*>> ByPressure(
    const std::vector<const ModulusPoint*>& pts) {
  std::vector<double> pressures;
  for (const ModulusPoint* p : pts) pressures.push_back(p->pressure_hat);
  const Canonical canonical(pressures);
  std::vector<std::pair<double, const ModulusPoint*>> filed;
  for (const ModulusPoint* p : pts) filed.emplace_back(canonical(p->pressure_hat), p);
  std::stable_sort(filed.begin(), filed.end(), [](const auto& a, const auto& b) {
    return a.first != b.first ? a.first < b.first : a.second->gamma0_eff < b.second->gamma0_eff;
  });
  return filed;
}

// Raises an error below min_relative_error * value to that floor (fit.h, "Error floor").
void Floor(double value, double min_rel, double& err, bool& raised) {
  if (err < min_rel * value) {
    err = min_rel * value;
    raised = true;
  }
}

std::vector<PressureCurve> Curves(const std::vector<const ModulusPoint*>& pts, const FitOptions& o,
                                  ErrorBook& book) {
  const double default_rel = o.default_relative_error;
  const std::vector<std::pair<double, const ModulusPoint*>> filed = ByPressure(pts);
  std::vector<PressureCurve> curves;
  for (std::size_t i = 0; i < filed.size();) {
    std::size_t j = i;
    std::vector<const ModulusPoint*> same;  // the seeds of one (P, gamma0)
    while (j < filed.size() && filed[j].first == filed[i].first &&
           Same(filed[j].second->gamma0_eff, filed[i].second->gamma0_eff)) {
      same.push_back(filed[j++].second);
    }
    if (curves.empty() || curves.back().pressure_hat != filed[i].first) {
      curves.push_back({filed[i].first, {}});
    }
    Amplitude a;
    a.gamma0 = filed[i].second->gamma0_eff;
    a.seeds = static_cast<int>(same.size());
    Average(same, default_rel, false, a.storage, a.storage_err, book);
    Average(same, default_rel, true, a.loss, a.loss_err, book);
    bool raised = false;
    Floor(a.storage, o.min_relative_error, a.storage_err, raised);
    Floor(a.loss, o.min_relative_error, a.loss_err, raised);
    book.at_floor += raised;
    if (a.seeds > 1) ++book.seed_averaged;
    book.max_seeds = std::max(book.max_seeds, a.seeds);
    curves.back().amps.push_back(a);
    i = j;
  }
  return curves;
}

json ExponentJson(const detail::Exponent& x) {
  const detail::CollapseMinimum& m = x.minimum;
  json variants = json::array();
  for (const detail::Variant& v : x.variants) {
    variants.push_back({{"window", v.window}, {"value", Num(v.beta)}});
  }
  json window = json::array();
  for (const detail::WindowSpan& w : x.window) {
    window.push_back({{"pressure_hat", w.pressure_hat},
                      {"gamma0_from", w.gamma0_from},
                      {"gamma0_to", w.gamma0_to},
                      {"points", w.points}});
  }
  return {{"value", Num(m.beta)},
          {"error", Num(x.error)},
          {"quality", Num(m.quality)},
          {"curvature_error", Num(m.curvature_error)},
          {"bootstrap_error", Num(x.bootstrap_error)},
          {"jackknife_error", Num(x.jackknife_error)},
          {"systematic_error", Num(x.systematic_error)},
          {"terms", m.terms},
          {"variants", variants},
          {"window", window}};
}

// Inverse-variance mean of per-pressure estimates, in ln when `log` (positive quantities).
Estimate Combine(const std::vector<Estimate>& per_pressure, bool log) {
  std::vector<double> v, e;
  for (const Estimate& x : per_pressure) {
    if (!x.ok() || !(x.error > 0) || (log && !(x.value > 0))) continue;
    v.push_back(log ? std::log(x.value) : x.value);
    e.push_back(log ? x.error / x.value : x.error);
  }
  if (v.empty()) return {};
  const Estimate m = detail::WeightedMean(v, e);
  if (!log) return m;
  return {std::exp(m.value), std::exp(m.value) * m.error};
}

// Geometric mean and its standard error (from the spread) of positive values.
Estimate GeometricMean(const std::vector<double>& values) {
  std::vector<double> l;
  for (double v : values) {
    if (std::isfinite(v) && v > 0) l.push_back(std::log(v));
  }
  if (l.empty()) return {};
  double mean = 0;
  for (double x : l) mean += x;
  mean /= static_cast<double>(l.size());
  double ss = 0;
  for (double x : l) ss += (x - mean) * (x - mean);
  const double n = static_cast<double>(l.size());
  const double se = l.size() >= 2 ? std::sqrt(ss / (n - 1) / n) : detail::kNaN;
  return {std::exp(mean), std::exp(mean) * se};
}

struct GroupResult {
  json doc;
  // Per pressure, for the across-Omega fits: (pressure_hat, G''_0, x_c).
  std::vector<std::array<double, 3>> loss_points;
};

// Derived quantities (fit.h): per pressure in gamma0/P, and moved onto the collapse variable
// gamma0/P^beta (x P^(1 - beta)) where they describe the master curve.
void Derived(const std::vector<PressureCurve>& curves, const std::vector<Estimate>& g_res,
             const detail::Exponents& ex, const FitOptions& o, GroupResult& r) {
  std::vector<Estimate> bend, bend_master, s_slope, l_slope, g0;
  std::vector<double> peak_x, peak_master, peak_h, peak_rel, x_c;
  json bend_pp = json::array(), peak_pp = json::array(), g0_pp = json::array(),
       xc_pp = json::array();
  for (std::size_t p = 0; p < curves.size(); ++p) {
    const double ph = curves[p].pressure_hat;
    const detail::CurveFeatures f = detail::AnalyseCurve(curves[p], g_res[p], o.tail_level);
    bend.push_back(f.bending_point);
    const double to_master = std::pow(ph, 1 - ex.storage.minimum.beta);
    bend_master.push_back({f.bending_point.value * to_master, f.bending_point.error * to_master});
    peak_master.push_back(f.peak_x * std::pow(ph, 1 - ex.loss.minimum.beta));
    s_slope.push_back(f.storage_tail_slope);
    l_slope.push_back(f.loss_tail_slope);
    g0.push_back(f.loss_plateau);
    peak_x.push_back(f.peak_x);
    peak_h.push_back(f.peak_height);
    peak_rel.push_back(f.peak_height / g_res[p].value);
    x_c.push_back(f.x_c);
    bend_pp.push_back({{"pressure_hat", ph},
                       {"value", Num(f.bending_point.value)},
                       {"error", Num(f.bending_point.error)}});
    peak_pp.push_back({{"pressure_hat", ph}, {"x", Num(f.peak_x)}, {"height", Num(f.peak_height)}});
    g0_pp.push_back({{"pressure_hat", ph},
                     {"value", Num(f.loss_plateau.value)},
                     {"error", Num(f.loss_plateau.error)}});
    xc_pp.push_back({{"pressure_hat", ph}, {"value", Num(f.x_c)}});
    r.loss_points.push_back({ph, f.loss_plateau.value, f.x_c});
  }
  json bending = Est(Combine(bend, true));
  bending["units"] = "gamma0_eff/pressure_hat";
  bending["collapsed"] = Est(Combine(bend_master, true));
  bending["collapsed"]["units"] = "gamma0_eff/pressure_hat^beta_prime";
  bending["per_pressure"] = bend_pp;
  r.doc["bending_point"] = bending;
  const Estimate px = GeometricMean(peak_x), hx = GeometricMean(peak_h),
                 rx = GeometricMean(peak_rel);
  r.doc["loss_peak"] = {{"x", Num(px.value)},
                        {"x_error", Num(px.error)},
                        {"height", Num(hx.value)},
                        {"height_error", Num(hx.error)},
                        {"height_over_g_res", Est(rx)},
                        {"units", "gamma0_eff/pressure_hat"},
                        {"collapsed_x", Est(GeometricMean(peak_master))},
                        {"per_pressure", peak_pp}};
  r.doc["large_amplitude_slopes"] = {{"storage", Est(Combine(s_slope, false))},
                                     {"loss", Est(Combine(l_slope, false))}};
  json plateau = Est(Combine(g0, false));
  plateau["per_pressure"] = g0_pp;
  r.doc["g_loss_plateau"] = plateau;
  json xc = Est(GeometricMean(x_c));
  xc["units"] = "gamma0_eff/pressure_hat";
  xc["per_pressure"] = xc_pp;
  r.doc["x_c"] = xc;
}

// The group cannot be fitted whole; every quantity not fitted yet says so with the reason.
void CannotFit(GroupResult& r, const std::string& reason) {
  r.doc["status"] = "cannot_fit";
  r.doc["reason"] = reason;
  for (const char* key : {"beta_prime", "beta_double_prime"}) {
    if (r.doc[key].is_null()) {
      r.doc[key] = {
          {"value", nullptr}, {"error", nullptr}, {"status", "cannot_fit"}, {"reason", reason}};
    }
  }
  json& g_res = r.doc["g_res"];
  if (!g_res.contains("status")) {
    g_res["status"] = "cannot_fit";
    g_res["reason"] = reason;
  }
}

std::string Pressures(const std::vector<PressureCurve>& curves) {
  std::ostringstream s;
  for (std::size_t i = 0; i < curves.size(); ++i) s << (i ? ", " : "") << curves[i].pressure_hat;
  return s.str();
}

// Keeps the pressures that can be normalised; the others are listed with the reason.
std::vector<PressureCurve> Usable(const std::vector<PressureCurve>& curves, const FitOptions& o,
                                  std::vector<Estimate>& g_res, json& doc) {
  std::vector<PressureCurve> kept;
  json skipped = json::array(), plateaus = json::array();
  for (const PressureCurve& c : curves) {
    std::string why;
    const detail::Plateau pl = detail::StoragePlateau(c, o.plateau_x_max);
    if (static_cast<int>(c.amps.size()) < o.min_amplitudes_per_pressure) {
      why = "only " + std::to_string(c.amps.size()) + " amplitude(s), fewer than " +
            std::to_string(o.min_amplitudes_per_pressure);
    } else if (!pl.estimate.ok()) {
      why = "no amplitude with gamma0_eff/pressure_hat <= 1 for the G'_res plateau";
    }
    if (!why.empty()) {
      skipped.push_back({{"pressure_hat", c.pressure_hat}, {"reason", why}});
      continue;
    }
    kept.push_back(c);
    g_res.push_back(pl.estimate);
    plateaus.push_back({{"pressure_hat", c.pressure_hat},
                        {"value", Num(pl.estimate.value)},
                        {"error", Num(pl.estimate.error)},
                        {"rule", pl.rule},
                        {"points", pl.points}});
  }
  doc["skipped_pressures"] = skipped;
  doc["g_res"]["plateaus"] = plateaus;
  doc["g_res"]["plateau_x_max"] = o.plateau_x_max;
  return kept;
}

std::string ExponentProblem(const char* name, const detail::CollapseMinimum& m,
                            const FitOptions& o) {
  std::ostringstream s;
  if (!m.ok) {
    s << name << ": " << m.problem;
  } else if (m.flat) {
    s << name << ": the collapse quality hardly changes over beta_range [" << o.beta_min << ", "
      << o.beta_max << "] (S from " << std::setprecision(3) << m.scan_min << " to " << m.scan_max
      << "), so the data do not determine the exponent";
    // Curves that disagree everywhere by more than their errors (different G'' peak heights over
    // G'_res, packings that differ more than their cycles do) keep S high whatever beta is;
    // curves that agree but have no slope to slide along keep it low.
    if (m.scan_min > kDisagreeingQuality) {
      s << ": the pressures' curves disagree by more than their errors whatever beta is (S_min "
        << m.scan_min << "; more seeds or grains per pressure narrow the curves' spread)";
    } else {
      s << " (no amplitude past the bending point?)";
    }
  } else if (m.at_edge) {
    s << name << ": the collapse quality is smallest at the edge of beta_range [" << o.beta_min
      << ", " << o.beta_max << "]";
  }
  return s.str();
}

json ErrorsJson(const ErrorBook& book) {
  json levels = json::array();
  for (double l : book.assumed_levels) levels.push_back(l);
  return {{"assumed_relative_error",
           levels.size() == 1 ? levels[0] : (levels.empty() ? json(nullptr) : levels)},
          {"amplitudes_with_assumed_error", book.assumed},
          {"seed_averaged_amplitudes", book.seed_averaged},
          {"min_relative_error", book.min_relative_error},
          {"amplitudes_at_floor", book.at_floor},
          {"max_seeds", book.max_seeds}};
}

// greseq: G'_res/kn = G'_mu + a sqrt(P) over the plateaus.
void ResidualModulus(const std::vector<PressureCurve>& curves, const std::vector<Estimate>& g_res,
                     json& doc) {
  std::vector<double> ph;
  for (const PressureCurve& c : curves) ph.push_back(c.pressure_hat);
  const detail::LinearFit f = detail::FitResidualModulus(ph, g_res);
  if (!f.ok) return;
  doc["g_res"]["offset"] = Est({f.coeffs[0], f.errors[0]});
  doc["g_res"]["sqrt_coeff"] = Est({f.coeffs[1], f.errors[1]});
  doc["g_res"]["chi2"] = f.chi2;
  doc["g_res"]["dof"] = f.dof;
}

// S(beta) beside the fit: around a fitted beta (six errors either side, at least 0.05, at most
// a quarter of beta_range), else over the whole beta_range; null without two curves to compare.
json QualityCurveJson(const std::vector<PressureCurve>& curves, const std::vector<Estimate>& g_res,
                      bool loss, const detail::CollapseWindow& w, const detail::Exponent& x,
                      bool fitted, const FitOptions& o) {
  std::vector<double> plateaus;
  for (const Estimate& e : g_res) plateaus.push_back(e.value);
  const std::vector<detail::CollapseCurve> data = detail::CollapseData(curves, plateaus, loss, w);
  if (data.size() < 2) return nullptr;
  double lo = o.beta_min, hi = o.beta_max;
  if (fitted && std::isfinite(x.minimum.beta)) {
    const double sigma = std::isfinite(x.error) ? x.error : x.minimum.curvature_error;
    const double half =
        std::clamp(std::isfinite(sigma) ? 6 * sigma : 0.05, 0.05, 0.25 * (o.beta_max - o.beta_min));
    lo = std::max(o.beta_min, x.minimum.beta - half);
    hi = std::min(o.beta_max, x.minimum.beta + half);
  }
  json beta = json::array(), quality = json::array(), terms = json::array();
  for (const detail::QualitySample& q : detail::QualityCurve(data, lo, hi, 61)) {
    beta.push_back(q.beta);
    quality.push_back(Num(q.s));
    terms.push_back(q.terms);
  }
  return {{"range", fitted ? "around the fitted exponent" : "beta_range"},
          {"beta", beta},
          {"s", quality},
          {"terms", terms}};
}

detail::ExponentOptions ExponentSettings(const FitOptions& o) {
  detail::ExponentOptions eo;
  eo.beta_min = o.beta_min;
  eo.beta_max = o.beta_max;
  eo.window.plateau_x_max = o.plateau_x_max;
  eo.window.storage_level = o.storage_window_level;
  eo.window.loss_factor = o.loss_window_factor;
  eo.steps = o.beta_scan_steps;
  eo.bootstrap_replicas = o.bootstrap_replicas;
  eo.seed = o.bootstrap_seed;
  return eo;
}

void FitGroup(const std::vector<const ModulusPoint*>& pts, const FitOptions& o, GroupResult& r) {
  json& doc = r.doc;
  ErrorBook book;
  book.min_relative_error = o.min_relative_error;
  const std::vector<PressureCurve> all = Curves(pts, o, book);
  doc["errors"] = ErrorsJson(book);
  std::vector<Estimate> g_res;
  const std::vector<PressureCurve> curves = Usable(all, o, g_res, doc);
  if (curves.size() < 2) {
    CannotFit(r, curves.empty() ? "no pressure with enough amplitudes and a G'_res plateau"
                                : "only one usable pressure (" + Pressures(curves) +
                                      "); a collapse needs at least two");
    return;
  }
  const char* fitted = o.provisional ? "provisional" : "final";
  ResidualModulus(curves, g_res, doc);
  if (doc["g_res"]["offset"].is_null()) {
    doc["g_res"]["status"] = "cannot_fit";
    doc["g_res"]["reason"] =
        "G'_res = G'_mu + a sqrt(P): the weighted least squares has no solution";
  } else {
    doc["g_res"]["status"] = fitted;
    doc["g_res"]["reason"] = nullptr;
  }
  const detail::ExponentOptions settings = ExponentSettings(o);
  const detail::Exponents ex = detail::FitExponents(curves, settings);
  std::vector<std::string> problems;
  auto exponent = [&](const char* name, const detail::Exponent& x, const char* key) {
    const std::string why = ExponentProblem(name, x.minimum, o);
    const bool loss = &x == &ex.loss;
    json j = ExponentJson(x);
    j["quality_curve"] = QualityCurveJson(curves, g_res, loss, settings.window, x, why.empty(), o);
    if (why.empty()) {
      j["status"] = fitted;
      j["reason"] = nullptr;
    } else {
      j["value"] = j["error"] = nullptr;
      j["status"] = "cannot_fit";
      j["reason"] = why;
      problems.push_back(why);
    }
    doc[key] = j;
  };
  exponent("beta'", ex.storage, "beta_prime");
  exponent("beta''", ex.loss, "beta_double_prime");
  doc["pressures"] = curves.size();
  Derived(curves, g_res, ex, o, r);
  if (!problems.empty()) {
    std::string why = problems.front();
    for (std::size_t k = 1; k < problems.size(); ++k) why += "; " + problems[k];
    CannotFit(r, why);
    return;
  }
  doc["status"] = fitted;
  doc["reason"] = o.provisional ? json("the campaign's grid is not complete yet") : json(nullptr);
}

// A job id in JSON: an integer when it is one (a campaign's ids, a table's job_id column of
// numbers), as the rest of the API gives ids; the text otherwise.
json IdJson(const std::string& id) {
  if (JobIdOrder::Numeric(id) && id.size() <= 18) return std::stoll(id);
  return id;
}

json IdsJson(const std::set<std::string, JobIdOrder>& ids) {
  json out = json::array();
  for (const std::string& id : ids) out.push_back(IdJson(id));
  return out;
}

json EmptyGroup(const ModulusPoint& key, const std::vector<const ModulusPoint*>& pts) {
  std::set<std::string, JobIdOrder> ids;
  for (const ModulusPoint* p : pts) {
    if (!p->job_id.empty()) ids.insert(p->job_id);
  }
  json doc = {
      {"mu", Num(key.mu)},
      {"omega_hat_over_2pi", Num(key.omega_hat_over_2pi)},
      {"N", key.N > 0 ? json(key.N) : json(nullptr)},
      {"status", "cannot_fit"},
      {"reason", nullptr},
      {"beta_prime", nullptr},
      {"beta_double_prime", nullptr},
      {"g_res", {{"offset", nullptr}, {"sqrt_coeff", nullptr}, {"plateaus", json::array()}}},
      {"bending_point", nullptr},
      {"loss_peak", nullptr},
      {"large_amplitude_slopes", nullptr},
      {"g_loss_plateau", nullptr},
      {"x_c", nullptr},
      {"across_omega", nullptr},
      {"job_ids", IdsJson(ids)},
      {"points", pts.size()}};
  return doc;
}

// ln y = a_P + s ln Omega_hat, one intercept per pressure seen at >= 2 Omegas (fit.h).
json AcrossOmegaFit(const std::vector<std::array<double, 3>>& pts, bool x_c) {
  std::vector<double> pressures;
  std::map<std::size_t, std::set<double>> omegas;  // pressure index -> Omegas
  std::vector<std::array<double, 3>> used;         // (pressure index, omega_hat, value)
  json points = json::array();
  for (const auto& [omega2pi, ph, value] : pts) {
    if (!(std::isfinite(value) && value > 0)) continue;
    std::size_t k = 0;
    while (k < pressures.size() && !Same(pressures[k], ph)) ++k;
    if (k == pressures.size()) pressures.push_back(ph);
    const double omega_hat = 2 * std::numbers::pi * omega2pi;
    omegas[k].insert(omega_hat);
    used.push_back({static_cast<double>(k), omega_hat, value});
    points.push_back({{"omega_hat_over_2pi", omega2pi}, {"pressure_hat", ph}, {"value", value}});
  }
  std::vector<std::size_t> column(pressures.size(), SIZE_MAX);
  std::size_t columns = 0;
  for (std::size_t k = 0; k < pressures.size(); ++k) {
    if (omegas[k].size() >= 2) column[k] = columns++;
  }
  std::vector<std::vector<double>> rows;
  std::vector<double> y, s, ratio;
  for (const auto& [kd, omega_hat, value] : used) {
    ratio.push_back(value / omega_hat);
    const std::size_t k = static_cast<std::size_t>(kd);
    if (column[k] == SIZE_MAX) continue;
    std::vector<double> row(columns + 1, 0.0);
    row[column[k]] = 1;
    row[columns] = std::log(omega_hat);
    rows.push_back(row);
    y.push_back(std::log(value));
    s.push_back(1.0);
  }
  Estimate exponent;
  if (columns > 0) {
    // Unit weights: the error comes from the residuals alone.
    const detail::LinearFit f = detail::WeightedLeastSquares(rows, y, s, true);
    if (f.ok) exponent = {f.coeffs[columns], f.errors[columns]};
  }
  return {{"exponent", Est(exponent)},
          {x_c ? "x_c_over_omega_hat" : "value_over_omega_hat", Est(GeometricMean(ratio))},
          {"points", points}};
}

void AcrossOmega(std::vector<GroupResult>& groups) {
  std::map<std::pair<double, int>, std::vector<std::size_t>> sets;  // (mu, N) -> groups
  for (std::size_t i = 0; i < groups.size(); ++i) {
    const json& d = groups[i].doc;
    if (d["status"] == "cannot_fit" || !d["mu"].is_number() ||
        !d["omega_hat_over_2pi"].is_number() || d["N"].is_null()) {
      continue;
    }
    sets[{d["mu"].get<double>(), d["N"].get<int>()}].push_back(i);
  }
  for (const auto& [key, members] : sets) {
    std::set<double> omegas;
    std::vector<std::array<double, 3>> g0, xc;
    for (std::size_t i : members) {
      const double w = groups[i].doc["omega_hat_over_2pi"].get<double>();
      omegas.insert(w);
      for (const auto& [ph, plateau, x] : groups[i].loss_points) {
        g0.push_back({w, ph, plateau});
        xc.push_back({w, ph, x});
      }
    }
    if (omegas.size() < 2) continue;
    const json across = {{"omegas", json(std::vector<double>(omegas.begin(), omegas.end()))},
                         {"g_loss_plateau", AcrossOmegaFit(g0, false)},
                         {"x_c", AcrossOmegaFit(xc, true)}};
    for (std::size_t i : members) groups[i].doc["across_omega"] = across;
  }
}

// "" when the options can be used, else the first problem.
std::string OptionsProblem(const FitOptions& o) {
  auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  const std::pair<bool, const char*> checks[] = {
      {positive(o.beta_min) && std::isfinite(o.beta_max) && o.beta_max > o.beta_min,
       "fit options: beta_range must be two positive numbers, the first smaller"},
      {positive(o.default_relative_error), "fit options: default_relative_error must be > 0"},
      {std::isfinite(o.min_relative_error) && o.min_relative_error >= 0 && o.min_relative_error < 1,
       "fit options: min_relative_error must lie in [0, 1)"},
      {positive(o.plateau_x_max), "fit options: plateau_x_max must be > 0"},
      {o.tail_level > 0 && o.tail_level < 1, "fit options: tail_level must lie in (0, 1)"},
      {o.storage_window_level > 0 && o.storage_window_level < 1,
       "fit options: storage_window_level must lie in (0, 1)"},
      {std::isfinite(o.loss_window_factor) && o.loss_window_factor >= 1,
       "fit options: loss_window_factor must be >= 1"},
      {o.min_amplitudes_per_pressure >= 2, "fit options: min_amplitudes_per_pressure must be >= 2"},
      {o.beta_scan_steps >= 50, "fit options: beta_scan_steps must be >= 50"},
  };
  for (const auto& [ok, what] : checks) {
    if (!ok) return what;
  }
  return "";
}

struct Keyed {
  double mu, omega;
  int N;
  const ModulusPoint* point;
};

// An unknown value (NaN: a table without that column) sorts after every known one, as one key.
double SortKey(double v) {
  return std::isnan(v) ? std::numeric_limits<double>::infinity() : v;
}

// Points with a known or unknown (NaN) but not infinite (mu, Omega), sorted by their canonical
// (mu, Omega, N).
std::vector<Keyed> ByGroup(const std::vector<const ModulusPoint*>& pts) {
  std::vector<double> mus, omegas;
  for (const ModulusPoint* p : pts) {
    mus.push_back(SortKey(p->mu));
    omegas.push_back(SortKey(p->omega_hat_over_2pi));
  }
  const Canonical mu(mus), omega(omegas);
  std::vector<Keyed> keyed;
  for (const ModulusPoint* p : pts)
    keyed.push_back({mu(SortKey(p->mu)), omega(SortKey(p->omega_hat_over_2pi)), p->N, p});
  std::stable_sort(keyed.begin(), keyed.end(), [](const Keyed& a, const Keyed& b) {
    return std::tie(a.mu, a.omega, a.N) < std::tie(b.mu, b.omega, b.N);
  });
  return keyed;
}

// A modulus at or below zero is a real measurement (deep in the plastic regime the loop's
// sigma~ at the read-off phase can be noise-negative) but has no logarithm: such points leave
// the log-log collapse and are listed with the reason, instead of voiding the whole group.
std::vector<const ModulusPoint*> WithoutNonPositive(const std::vector<const ModulusPoint*>& pts,
                                                    json* excluded) {
  std::vector<const ModulusPoint*> kept;
  for (const ModulusPoint* p : pts) {
    const char* why = !(p->storage_modulus > 0) ? "storage_modulus is not positive"
                      : !(p->loss_modulus > 0)  ? "loss_modulus is not positive"
                                                : nullptr;
    if (why == nullptr || !std::isfinite(p->storage_modulus) || !std::isfinite(p->loss_modulus)) {
      kept.push_back(p);
      continue;
    }
    excluded->push_back({{"job_id", IdJson(p->job_id)},
                         {"pressure_hat", p->pressure_hat},
                         {"gamma0_eff", p->gamma0_eff},
                         {"seed", p->seed},
                         {"reason", why}});
  }
  return kept;
}

GroupResult FitOneGroup(const std::vector<const ModulusPoint*>& all, const FitOptions& options) {
  json excluded = json::array();
  const std::vector<const ModulusPoint*> pts = WithoutNonPositive(all, &excluded);
  GroupResult r{EmptyGroup(*all.front(), all), {}};
  r.doc["excluded_points"] = excluded;
  std::string problem = OptionsProblem(options);
  if (pts.empty()) problem = "no point has positive storage and loss moduli";
  for (std::size_t k = 0; k < pts.size() && problem.empty(); ++k) problem = Problem(*pts[k]);
  if (problem.empty()) {
    FitGroup(pts, options, r);
  } else {
    CannotFit(r, problem);
  }
  return r;
}

}  // namespace

json FitGroups(std::span<const ModulusPoint> points, const FitOptions& options) {
  std::vector<const ModulusPoint*> valid_key, bad_key;
  for (const ModulusPoint& p : points) {
    (std::isinf(p.mu) || std::isinf(p.omega_hat_over_2pi) ? bad_key : valid_key).push_back(&p);
  }
  const std::vector<Keyed> keyed = ByGroup(valid_key);
  std::vector<GroupResult> groups;
  for (std::size_t i = 0; i < keyed.size();) {
    std::vector<const ModulusPoint*> pts;
    const auto key = std::tie(keyed[i].mu, keyed[i].omega, keyed[i].N);
    for (; i < keyed.size() && std::tie(keyed[i].mu, keyed[i].omega, keyed[i].N) == key; ++i) {
      pts.push_back(keyed[i].point);
    }
    groups.push_back(FitOneGroup(pts, options));
  }
  AcrossOmega(groups);
  json out = json::array();
  for (GroupResult& g : groups) out.push_back(std::move(g.doc));
  if (!bad_key.empty()) {
    json doc = EmptyGroup(*bad_key.front(), bad_key);
    doc["reason"] = Describe(*bad_key.front()) + ": mu or omega_hat_over_2pi is infinite";
    out.push_back(std::move(doc));
  }
  for (json& g : out) g["fit_version"] = kFitVersion;
  return out;
}

}  // namespace gs::fit
