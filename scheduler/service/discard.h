// What cycles_discard "auto" chose, as the views show it: per job from its result.json, and
// over a campaign's results.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace gs::service {

// {"cycles_discarded": n or null, "steady_state": the result's object or null}.
nlohmann::json DiscardOfResult(const nlohmann::json& result);

// Over results (result.json documents): {"jobs": results with cycles_discarded, "auto_jobs":
// those with a steady_state, "min", "max", "mean", "total" of cycles_discarded over the auto
// jobs, "at_max": auto jobs that reached their maximum without passing the test}.
nlohmann::json DiscardSummary(const std::vector<nlohmann::json>& results);

// "cycles discarded (auto): 4..10, mean 5.3, 412 in all over 70 jobs; 3 not steady at the
// maximum", or "" when no job was auto.
std::string FormatDiscardSummary(const nlohmann::json& summary);

}  // namespace gs::service
