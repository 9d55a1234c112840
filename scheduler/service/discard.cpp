#include "service/discard.h"

#include <algorithm>
#include <cstdio>

namespace gs::service {

using nlohmann::json;

json DiscardOfResult(const json& result) {
  json out = {{"cycles_discarded", nullptr}, {"steady_state", nullptr}};
  if (!result.is_object()) return out;
  if (const auto it = result.find("cycles_discarded"); it != result.end() && it->is_number()) {
    out["cycles_discarded"] = *it;
  }
  if (const auto it = result.find("steady_state"); it != result.end() && it->is_object()) {
    out["steady_state"] = *it;
  }
  return out;
}

json DiscardSummary(const std::vector<json>& results) {
  std::int64_t jobs = 0, auto_jobs = 0, total = 0, at_max = 0;
  std::int64_t lo = 0, hi = 0;
  for (const json& r : results) {
    const json d = DiscardOfResult(r);
    if (!d["cycles_discarded"].is_number_integer()) continue;
    ++jobs;
    if (!d["steady_state"].is_object()) continue;
    const auto n = d["cycles_discarded"].get<std::int64_t>();
    lo = auto_jobs == 0 ? n : std::min(lo, n);
    hi = auto_jobs == 0 ? n : std::max(hi, n);
    ++auto_jobs;
    total += n;
    if (!d["steady_state"].value("steady", true)) ++at_max;
  }
  json out = {{"jobs", jobs},    {"auto_jobs", auto_jobs}, {"min", nullptr},  {"max", nullptr},
              {"mean", nullptr}, {"total", total},         {"at_max", at_max}};
  if (auto_jobs > 0) {
    out["min"] = lo;
    out["max"] = hi;
    out["mean"] = static_cast<double>(total) / static_cast<double>(auto_jobs);
  }
  return out;
}

std::string FormatDiscardSummary(const json& s) {
  const std::int64_t n = s.value("auto_jobs", std::int64_t{0});
  if (n == 0) return "";
  char buf[256];
  std::snprintf(
      buf, sizeof buf, "cycles discarded (auto): %lld..%lld, mean %.1f, %lld in all over %lld jobs",
      static_cast<long long>(s.value("min", std::int64_t{0})),
      static_cast<long long>(s.value("max", std::int64_t{0})), s.value("mean", 0.0),
      static_cast<long long>(s.value("total", std::int64_t{0})), static_cast<long long>(n));
  std::string line = buf;
  if (const std::int64_t m = s.value("at_max", std::int64_t{0}); m > 0) {
    line += "; " + std::to_string(m) + " not steady at their maximum";
  }
  return line;
}

}  // namespace gs::service
