// FormatFitTable: the fits as text, each value beside the seed paper's.
#include <cmath>
#include <cstdio>
#include <sstream>
#include <string>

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

void Exponent(std::ostringstream& out, const char* name, const json& x, const char* paper) {
  if (!x.is_object()) return;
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

void Group(std::ostringstream& out, const json& g) {
  out << "mu=" << g.value("mu", json()).dump()
      << " Omega/2pi=" << g.value("omega_hat_over_2pi", json()).dump()
      << " N=" << g.value("N", json()).dump() << ": " << g.value("status", std::string("?")) << " ("
      << g.value("points", 0) << " points";
  if (g.contains("pressures")) out << ", " << At(g, "pressures").dump() << " pressures";
  out << ")\n";
  if (g.contains("reason") && At(g, "reason").is_string()) {
    out << "  reason: " << At(g, "reason").get<std::string>() << "\n";
  }
  if (g.value("status", std::string()) == "cannot_fit") return;
  const json& errors = At(g, "errors");
  if (Get(errors, "amplitudes_with_assumed_error") > 0) {
    out << "  errors: " << Get(errors, "amplitudes_with_assumed_error")
        << " amplitudes without a measured error, assumed relative error "
        << At(errors, "assumed_relative_error").dump() << "\n";
  }
  Exponent(out, "beta' ", At(g, "beta_prime"), "1.00 ± 0.03");
  Exponent(out, "beta''", At(g, "beta_double_prime"), "1.05 ± 0.01");
  const json& res = At(g, "g_res");
  if (res.is_object() && At(res, "offset").is_object()) {
    Line(out, "G'_mu  = " + Pm(At(res, "offset")), "0.26 ± 0.01 (mu = 1)");
    Line(out, "a      = " + Pm(At(res, "sqrt_coeff")), "1.49 ± 0.12 (mu = 1)");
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

std::string FormatFitTable(const nlohmann::json& groups) {
  std::ostringstream out;
  if (!groups.is_array() || groups.empty()) return "no fit groups\n";
  for (const json& g : groups) Group(out, g);
  return out.str();
}

}  // namespace gs::fit
