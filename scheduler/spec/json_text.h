// JSON text to a document, with every failure as a Problem (field "") instead of an exception.
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "spec/spec.h"

namespace gs::spec_internal {

// Syntax errors and numbers overflowing a double (1e999) are reported with their byte
// position; a repeated key in an object is reported at its path, since the usual parsers
// silently keep only one of the values.
std::optional<nlohmann::json> ParseJsonText(const std::string& text,
                                            std::vector<Problem>& problems);

}  // namespace gs::spec_internal
