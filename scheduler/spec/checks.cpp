#include "spec/checks.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <map>
#include <set>

#include "base/text.h"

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
    // Lengths apart by more than 2 are farther than 2 edits; a huge key costs nothing here.
    if (key.size() > k.size() + 2 || k.size() > key.size() + 2) continue;
    if (EditDistance(key, k) <= 2)
      return reason.append(" (did you mean \"").append(k).append("\"?)");
  }
  reason.append("; known here:");
  for (std::string_view k : known) reason.append(" ").append(k);
  return reason;
}

std::string TypeOf(const json& v) {
  if (v.is_string()) return "string " + Shown(v);
  return v.type_name();
}

bool InRange(double v, const NumberRange& r) {
  const bool above_min = r.min_exclusive ? v > r.min : v >= r.min;
  const bool below_max = r.max_exclusive ? v < r.max : v <= r.max;
  return above_min && below_max;
}

}  // namespace

std::string Member(const std::string& path, std::string_view key) {
  const bool plain = key.size() <= kMaxKeyShown && IsUtf8(key) &&
                     std::none_of(key.begin(), key.end(), [](char ch) {
                       const auto b = static_cast<unsigned char>(ch);
                       return b < 0x20 || b == 0x7f || ch == '"' || ch == '\\';
                     });
  std::string shown = plain ? std::string(key) : Quote(key, kMaxKeyShown);
  return path.empty() ? shown : path + "." + shown;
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

bool IsUtf8(std::string_view s) {
  std::size_t i = 0;
  while (i < s.size()) {
    const auto lead = static_cast<unsigned char>(s[i]);
    std::size_t length = 0;
    char32_t code = 0, min = 0;
    if (lead < 0x80) {
      ++i;
      continue;
    } else if ((lead & 0xE0) == 0xC0) {
      length = 2, code = lead & 0x1Fu, min = 0x80;
    } else if ((lead & 0xF0) == 0xE0) {
      length = 3, code = lead & 0x0Fu, min = 0x800;
    } else if ((lead & 0xF8) == 0xF0) {
      length = 4, code = lead & 0x07u, min = 0x10000;
    } else {
      return false;
    }
    if (s.size() - i < length) return false;
    for (std::size_t k = 1; k < length; ++k) {
      const auto next = static_cast<unsigned char>(s[i + k]);
      if ((next & 0xC0) != 0x80) return false;
      code = (code << 6) | (next & 0x3Fu);
    }
    // Overlong forms, UTF-16 surrogates and code points past U+10FFFF are not UTF-8.
    if (code < min || (code >= 0xD800 && code <= 0xDFFF) || code > 0x10FFFF) return false;
    i += length;
  }
  return true;
}

std::string Quote(std::string_view s, std::size_t max_chars) {
  // Only the head is escaped: it holds more than max_chars characters whenever s is longer.
  const std::size_t head = std::min(s.size(), 4 * max_chars + 4);
  const std::string quoted =
      json(std::string(s.substr(0, head))).dump(-1, ' ', false, json::error_handler_t::replace);
  std::string body = quoted.substr(1, quoted.size() - 2);
  const std::size_t full = body.size();
  body = base::CutToChars(std::move(body), max_chars);
  const bool cut = body.size() != full || head < s.size();
  if (cut && body.ends_with("…")) body.resize(body.size() - std::string_view("…").size());
  return "\"" + body + (cut ? "\"…" : "\"");
}

namespace {

void Render(const json& v, int depth, std::size_t max_chars, std::string& out) {
  const std::size_t max_bytes = 4 * max_chars;
  switch (v.type()) {
    case json::value_t::string:
      out += Quote(v.get_ref<const std::string&>(), max_chars);
      return;
    case json::value_t::array:
    case json::value_t::object: {
      const bool array = v.is_array();
      if (v.empty()) {
        out += array ? "[]" : "{}";
        return;
      }
      if (depth >= 2) {
        out += array ? "[...]" : "{...}";
        return;
      }
      out += array ? "[" : "{";
      bool first = true;
      for (auto it = v.begin(); it != v.end(); ++it) {
        if (out.size() > max_bytes) break;
        if (!first) out += ", ";
        first = false;
        if (!array) out.append(Quote(it.key(), max_chars)).append(": ");
        Render(it.value(), depth + 1, max_chars, out);
      }
      out += array ? "]" : "}";
      return;
    }
    case json::value_t::binary:
      out += "<binary>";
      return;
    case json::value_t::discarded:
      out += "<discarded>";
      return;
    default:  // numbers, booleans, null
      out += v.dump();
      return;
  }
}

}  // namespace

std::string Shown(const json& v, std::size_t max_chars) {
  if (v.is_string()) return Quote(v.get_ref<const std::string&>(), max_chars);
  std::string out;
  Render(v, 0, max_chars, out);
  return base::CutToChars(std::move(out), max_chars);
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
