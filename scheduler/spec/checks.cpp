#include "spec/checks.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <map>
#include <set>

namespace gs::spec_internal {
namespace {

using nlohmann::json;

std::size_t EditDistance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t substitute = diagonal + (a[i - 1] == b[j - 1] ? 0 : 1);
      diagonal = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, substitute});
    }
  }
  return row[b.size()];
}

// Strings here are built with append: operator+ chains trip GCC 12's -Wrestrict at -O3.
std::string UnknownFieldReason(std::string_view key, std::span<const std::string_view> known) {
  std::string reason = "unknown field";
  for (std::string_view k : known) {
    if (EditDistance(key, k) <= 2)
      return reason.append(" (did you mean \"").append(k).append("\"?)");
  }
  reason.append("; known here:");
  for (std::string_view k : known) reason.append(" ").append(k);
  return reason;
}

std::string TypeOf(const json& v) {
  if (v.is_string()) return "string " + v.dump();
  return v.type_name();
}

bool InRange(double v, const NumberRange& r) {
  const bool above_min = r.min_exclusive ? v > r.min : v >= r.min;
  const bool below_max = r.max_exclusive ? v < r.max : v <= r.max;
  return above_min && below_max;
}

}  // namespace

std::string Member(const std::string& path, std::string_view key) {
  return path.empty() ? std::string(key) : path + "." + std::string(key);
}

std::string Element(const std::string& path, std::size_t index) {
  return path + "[" + std::to_string(index) + "]";
}

std::string FormatNumber(double v) {
  char buffer[64];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, v);
  return std::string(buffer, result.ptr);
}

std::string DescribeRange(const NumberRange& r) {
  const bool has_min = std::isfinite(r.min), has_max = std::isfinite(r.max);
  std::string out;
  if (has_min && has_max) {
    out.append("in ").append(r.min_exclusive ? "(" : "[").append(FormatNumber(r.min));
    out.append(", ").append(FormatNumber(r.max)).append(r.max_exclusive ? ")" : "]");
  } else if (has_min) {
    out.append(r.min_exclusive ? "> " : ">= ").append(FormatNumber(r.min));
  } else if (has_max) {
    out.append(r.max_exclusive ? "< " : "<= ").append(FormatNumber(r.max));
  } else {
    out = "finite";
  }
  return out;
}

void Checker::Add(std::string field, std::string reason) {
  problems_.push_back({std::move(field), std::move(reason)});
}

const json* Checker::ReadObject(const json& v, const std::string& path,
                                std::span<const std::string_view> known) {
  if (!v.is_object()) {
    Add(path, "must be an object, got " + TypeOf(v));
    return nullptr;
  }
  for (const auto& [key, value] : v.items()) {
    if (std::find(known.begin(), known.end(), key) == known.end()) {
      Add(Member(path, key), UnknownFieldReason(key, known));
    }
  }
  return &v;
}

std::optional<double> Checker::ReadNumber(const json& v, const std::string& path,
                                          const NumberRange& range) {
  const char* what = range.integer ? "an integer" : "a number";
  if (!v.is_number()) {
    Add(path, std::string("must be ") + what + ", got " + TypeOf(v));
    return std::nullopt;
  }
  const double x = v.get<double>();
  if (!std::isfinite(x)) {
    Add(path, std::string("must be a finite number, got ") + FormatNumber(x));
    return std::nullopt;
  }
  if (range.integer && std::floor(x) != x) {
    Add(path, "must be an integer, got " + FormatNumber(x));
    return std::nullopt;
  }
  if (!InRange(x, range)) {
    Add(path, "must be " + DescribeRange(range) + ", got " + FormatNumber(x));
    return std::nullopt;
  }
  if (range.multiple_of > 1 && std::fmod(x, static_cast<double>(range.multiple_of)) != 0) {
    Add(path,
        "must be a multiple of " + std::to_string(range.multiple_of) + ", got " + FormatNumber(x));
    return std::nullopt;
  }
  return x;
}

std::optional<std::string> Checker::ReadString(const json& v, const std::string& path) {
  if (!v.is_string()) {
    Add(path, "must be a string, got " + TypeOf(v));
    return std::nullopt;
  }
  return v.get<std::string>();
}

const json* Checker::Require(const json& obj, const std::string& path, std::string_view key) {
  const auto it = obj.find(key);
  if (it == obj.end()) {
    Add(Member(path, key), "required");
    return nullptr;
  }
  return &*it;
}

void Checker::RejectRepeats(const std::vector<double>& values,
                            const std::vector<std::string>& paths) {
  std::map<double, std::size_t> first;
  std::set<std::string> reported;
  for (std::size_t i = 0; i < values.size(); ++i) {
    const auto [it, inserted] = first.emplace(values[i], i);
    if (inserted || !reported.insert(paths[i]).second) continue;
    const std::string& earlier = paths[it->second];
    Add(paths[i], "repeats the value " + FormatNumber(values[i]) +
                      (earlier == paths[i] ? "" : " of " + earlier) +
                      "; the same jobs would run twice");
  }
}

}  // namespace gs::spec_internal
