// Reading typed values out of a JSON document while collecting every problem on the way.
#pragma once

#include <initializer_list>
#include <nlohmann/json.hpp>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "spec/spec.h"

namespace gs::spec_internal {

// "grid" + "mu". A key that is long (over kMaxKeyShown characters), not UTF-8, or holds
// control characters or quotes appears as Quote(key, kMaxKeyShown) instead.
std::string Member(const std::string& path, std::string_view key);
std::string Element(const std::string& path, std::size_t index);  // "grid.mu" + 0
std::string FormatNumber(double v);                               // shortest round trip
std::string DescribeRange(const NumberRange& range);              // "in (0, 0.1]"

// User text inside a message must neither make the message huge nor make dumping it as JSON
// throw (nlohmann refuses invalid UTF-8). These keep every field and reason valid UTF-8 and
// short, whatever the document holds.
inline constexpr std::size_t kMaxValueShown = 80;  // characters of a value in a reason
inline constexpr std::size_t kMaxKeyShown = 40;    // characters of a key in a field path
inline constexpr std::size_t kMaxFieldShown = 120;

bool IsUtf8(std::string_view s);
// s as a JSON string literal: quoted, control characters escaped, invalid UTF-8 replaced by
// U+FFFD, and cut after max_chars characters ("…" after the closing quote).
std::string Quote(std::string_view s, std::size_t max_chars = kMaxValueShown);
// A value for a message: JSON, containers nested more than two levels shown as [...] / {...},
// at most max_chars characters. Never recurses deeper than that, never throws.
std::string Shown(const nlohmann::json& v, std::size_t max_chars = kMaxValueShown);

// Every Read* adds a problem (and returns nullopt) when the value is not what is asked for.
class Checker {
 public:
  void Add(std::string field, std::string reason);
  std::size_t count() const { return problems_.size(); }
  std::vector<Problem> Take() { return std::move(problems_); }

  // The object itself, or nullptr; unknown keys are problems.
  const nlohmann::json* ReadObject(const nlohmann::json& v, const std::string& path,
                                   std::span<const std::string_view> known);
  std::optional<double> ReadNumber(const nlohmann::json& v, const std::string& path,
                                   const NumberRange& range);
  std::optional<std::string> ReadString(const nlohmann::json& v, const std::string& path);
  // A required member: "required" when missing.
  const nlohmann::json* Require(const nlohmann::json& obj, const std::string& path,
                                std::string_view key);
  // Problems for values that repeat an earlier one (paths[i] names values[i]).
  void RejectRepeats(const std::vector<double>& values, const std::vector<std::string>& paths);

 private:
  std::vector<Problem> problems_;
};

}  // namespace gs::spec_internal
