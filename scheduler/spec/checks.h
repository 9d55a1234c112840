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

std::string Member(const std::string& path, std::string_view key);  // "grid" + "mu"
std::string Element(const std::string& path, std::size_t index);    // "grid.mu" + 0
std::string FormatNumber(double v);                                 // shortest round trip
std::string DescribeRange(const NumberRange& range);                // "in (0, 0.1]"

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
