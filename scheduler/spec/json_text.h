// JSON text to a document, with every failure as a Problem instead of an exception.
#pragma once

#include <cstddef>
#include <nlohmann/json.hpp>
#include <optional>
#include <string_view>
#include <vector>

#include "spec/spec.h"

namespace gs::spec_internal {

// Arrays and objects nested deeper than this are refused while parsing (a spec has 4): deeper
// documents are no spec, and recursive code (dump, copy, compare) could overflow the stack on
// them.
inline constexpr std::size_t kMaxJsonDepth = 64;

// Syntax errors, invalid UTF-8 and numbers overflowing a double (1e999) are reported with their
// byte position (counted from 1) and the path being read there; nesting deeper than
// kMaxJsonDepth at the path where it starts; a repeated key in an object at its path, since the
// usual parsers silently keep only one of the values. Problems quote the text only in short,
// valid UTF-8 excerpts. Does not throw.
std::optional<nlohmann::json> ParseJsonText(std::string_view text, std::vector<Problem>& problems);

}  // namespace gs::spec_internal
