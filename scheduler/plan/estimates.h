// The cost estimates a server shows (submit's reply, the campaign view), computed once per
// campaign spec and engine speed. Thread-safe.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "base/thread_annotations.h"
#include "plan/cost.h"

namespace gs::plan {

class EstimateCache {
 public:
  // speed is called once, at the first estimate (it may calibrate: a fraction of a second);
  // null: every estimate is null. workers: the wall time's workers (at least 1).
  EstimateCache(std::function<Speed()> speed, int workers);

  // EstimateJson of the campaign's stored spec; null without a speed or for a spec that no
  // longer parses. Recomputed when the spec text changes (extend).
  nlohmann::json Of(std::int64_t campaign_id, const std::string& spec_json);

 private:
  base::Mutex mu_;
  const std::function<Speed()> speed_fn_;
  const int workers_;
  std::optional<Speed> speed_ GS_GUARDED_BY(mu_);
  std::map<std::int64_t, std::pair<std::size_t, nlohmann::json>> by_campaign_ GS_GUARDED_BY(mu_);
};

}  // namespace gs::plan
