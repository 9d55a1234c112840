// FormatFitTable: the fits as text, each value beside the seed paper's.
#include <cmath>
#include <cstdio>
#include <sstream>
#include <string>
#include <string_view>

#include "fit/fit.h"

namespace gs::fit {
namespace {

using nlohmann::json;

// j[key], or null when j is not an object or has no such key (const operator[] would not check).
const json& At(const json& j, const char* key) {
  static const json kNull;
  if (!j.is_object()) return kNull;
  const auto it = j.find(key);
  return it == j.end() ? kNull : *it;
}

double Get(const json& j, const char* key) {
  const json& v = At(j, key);
  return v.is_number() ? v.get<double>() : NAN;
}

std::string Fixed(double v, int decimals) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  return buf;
}

// "v ± e" with e to two significant digits and v to the same decimal place.
std::string PlusMinus(double v, double e) {
  if (!std::isfinite(v)) return "n/a";
  if (!std::isfinite(e) || e <= 0) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.4g", v);
    return buf;
  }
  const int decimals = std::max(0, 1 - static_cast<int>(std::floor(std::log10(e))));
  if (decimals > 8) return Fixed(v, 8) + " ± " + Fixed(e, 8);
  return Fixed(v, decimals) + " ± " + Fixed(e, decimals);
}

std::string Pm(const json& estimate) {
  return PlusMinus(Get(estimate, "value"), Get(estimate, "error"));
}

std::string Pad(std::string s, std::size_t width) {
  // Width counted in characters: "±" is two bytes in UTF-8.
  std::size_t chars = 0;
  for (unsigned char c : s) chars += (c & 0xC0) != 0x80;
  s.append(chars + 2 < width ? width - chars : 2, ' ');
  return s;
}

void Line(std::ostringstream& out, const std::string& what, const std::string& paper) {
  out << "  " << Pad(what, 62) << "paper: " << paper << "\n";
}

// "unknown" for a null key value (a table without that column).
std::string KeyValue(const json& g, const char* key) {
  const json& v = At(g, key);
  return v.is_null() ? "unknown" : v.dump();
}

// "n/a (cannot be fitted: why)" when a quantity has its own status of cannot_fit, else "".
std::string NotFitted(const json& x, std::string_view name) {
  if (!x.is_object() || At(x, "status") != "cannot_fit") return "";
  const json& reason = At(x, "reason");
  std::string why = reason.is_string() ? reason.get<std::string>() : "no reason given";
  const std::string prefix = std::string(name) + ": ";
  if (why.compare(0, prefix.size(), prefix) == 0) why.erase(0, prefix.size());
  return "n/a (cannot be fitted: " + why + ")";
}

void Exponent(std::ostringstream& out, const char* name, const json& x, const char* paper) {
  if (!x.is_object()) return;
  std::string_view bare(name);
  bare = bare.substr(0, bare.find(' '));
  if (const std::string no = NotFitted(x, bare); !no.empty()) {
    Line(out, std::string(name) + " = " + no, paper);
    return;
  }
  std::string s = std::string(name) + " = " + Pm(x);
  const double sys = Get(x, "systematic_error");
  if (std::isfinite(sys)) {
    char buf[32];
    std::snprintf(buf, sizeof buf, " (sys %.2g)", sys);
    s += buf;
  }
  const double q = Get(x, "quality");
  if (std::isfinite(q)) s += "  S_min = " + Fixed(q, 2);
  Line(out, s, paper);
}

// "refine: 3 rounds, 25 jobs added of 40 (this fit: 65 jobs); done: target reached (0.02)".
void Refine(std::ostringstream& out, const json& r) {
  if (!r.is_object()) return;
  out << "  refine: " << Get(r, "rounds") << " round(s), " << Get(r, "jobs_added")
      << " jobs added of at most " << Get(r, "max_jobs") << " (this fit: " << Get(r, "jobs")
      << " jobs); ";
  if (At(r, "done").is_boolean() && At(r, "done").get<bool>()) {
    out << "done, " << r.value("why_done", std::string()) << " (target error "
        << FormatRefineTarget(At(r, "target_error")) << ")\n";
  } else {
    out << "round " << Get(r, "round") << " adds " << At(r, "adding").size() << " amplitude(s)\n";
  }
}

void Group(std::ostringstream& out, const json& g) {
  out << "mu=" << KeyValue(g, "mu") << " Omega/2pi=" << KeyValue(g, "omega_hat_over_2pi")
      << " N=" << KeyValue(g, "N") << ": " << g.value("status", std::string("?")) << " ("
      << g.value("points", 0) << " points";
  if (g.contains("pressures")) out << ", " << At(g, "pressures").dump() << " pressures";
  out << ")\n";
  if (g.contains("reason") && At(g, "reason").is_string()) {
    out << "  reason: " << At(g, "reason").get<std::string>() << "\n";
  }
  Refine(out, At(g, "refine"));
  if (!At(g, "beta_prime").is_object() && !At(At(g, "g_res"), "offset").is_object()) return;
  const json& errors = At(g, "errors");
  if (Get(errors, "amplitudes_with_assumed_error") > 0) {
    out << "  errors: " << Get(errors, "amplitudes_with_assumed_error")
        << " amplitudes without a measured error, assumed relative error "
        << At(errors, "assumed_relative_error").dump() << "\n";
  }
  Exponent(out, "beta' ", At(g, "beta_prime"), "1.00 ± 0.03");
  Exponent(out, "beta''", At(g, "beta_double_prime"), "1.05 ± 0.01");
  const json& res = At(g, "g_res");
  // The paper's G'_res is at mu = 1: said beside a group whose mu is known, and only there.
  const std::string at_mu = At(g, "mu").is_number() ? " (mu = 1)" : "";
  if (const std::string no = NotFitted(res, "G'_res"); !no.empty()) {
    Line(out, "G'_res = " + no, "G'_mu = 0.26 ± 0.01, a = 1.49 ± 0.12" + at_mu);
  } else if (res.is_object() && At(res, "offset").is_object()) {
    Line(out, "G'_mu  = " + Pm(At(res, "offset")), "0.26 ± 0.01" + at_mu);
    Line(out, "a      = " + Pm(At(res, "sqrt_coeff")), "1.49 ± 0.12" + at_mu);
  }
  const json& b = At(g, "bending_point");
  Line(out, "bending point of G'   gamma0/P = " + Pm(b), "1 < gamma0/P < 2");
  const json& pk = At(g, "loss_peak");
  Line(out,
       "peak of G''           gamma0/P = " + PlusMinus(Get(pk, "x"), Get(pk, "x_error")) +
           ", G''/kn = " + PlusMinus(Get(pk, "height"), Get(pk, "height_error")),
       "gamma0/P ~ 4");
  const json& sl = At(g, "large_amplitude_slopes");
  if (sl.is_object()) {
    Line(out,
         "large-amplitude slopes  G': " + Pm(At(sl, "storage")) + "  G'': " + Pm(At(sl, "loss")),
         "-1");
  }
  Line(out, "G''_0/kn = " + Pm(At(g, "g_loss_plateau")) + "  x_c = " + Pm(At(g, "x_c")),
       "G''_0/kn ~ x_c ~ Omega_hat xi_n");
  const json& ao = At(g, "across_omega");
  if (ao.is_object()) {
    Line(out,
         "across Omega: G''_0 ~ Omega^(" + Pm(At(At(ao, "g_loss_plateau"), "exponent")) +
             "), x_c ~ Omega^(" + Pm(At(At(ao, "x_c"), "exponent")) + ")",
         "both proportional to Omega");
  }
}

}  // namespace

std::string FormatRefineTarget(const json& target) {
  if (!target.is_object()) return target.dump();
  return "beta' " + target.value("beta_prime", json()).dump() + ", beta'' " +
         target.value("beta_double_prime", json()).dump();
}

std::string FormatFitTable(const nlohmann::json& groups) {
  std::ostringstream out;
  if (!groups.is_array() || groups.empty()) return "no fit groups\n";
  for (const json& g : groups) Group(out, g);
  out << "S_min: collapse quality at the fitted exponent (1: the pressures' curves agree within "
         "their errors); sys: systematic error, the largest change over variants of the fitting "
         "window. --explain says more.\n";
  return out.str();
}

std::string ExplainFitTable() {
  return R"(How to read a fit (every rule in full: docs/fits.md)
  A fit group is the shear jobs of one (mu, Omega, N). Seeds are averaged first; every point's
  error is at least 1% of its value.
  G'_res   the small-amplitude plateau of G' per pressure (gamma0/P <= 0.1), fitted as
           G'_res = G'_mu + a P^(1/2) (the paper's G'_1 is called G'_mu here).
  beta'    the exponent that collapses G'/G'_res against gamma0/P^beta' (from the first amplitude
           with G'/G'_res <= 0.9 on); beta'' the same for G''/G'_res (from the first with G'' at
           least 3x its small-amplitude plateau, which is set by Omega, not by P).
  S_min    the Houdayer-Hartmann collapse quality at the minimum: the mean squared distance of
           each curve from the others, in units of their errors. 1 is ideal; S_min > 1 means the
           curves do not collapse within their errors, and the error is widened by sqrt(S_min).
  ±        the statistical error: the curvature of S at its minimum, checked by a bootstrap, or
           the leave-one-pressure-out jackknife when the pressures disagree more than that.
  sys      the systematic error: the largest change of the exponent when the fitting window is
           moved (the lowest or highest quarter of the range dropped, the plateau threshold
           divided or multiplied by 3, the window levels changed).
  status   final (every job of the group done), provisional (the grid is still filling), or
           cannot_fit with the reason; each quantity has its own status.
)";
}

}  // namespace gs::fit
