#include "plan/estimates.h"

#include <algorithm>

namespace gs::plan {

EstimateCache::EstimateCache(std::function<Speed()> speed, int workers)
    : speed_fn_(std::move(speed)), workers_(std::max(workers, 1)) {}

nlohmann::json EstimateCache::Of(std::int64_t campaign_id, const std::string& spec_json) {
  if (!speed_fn_) return nullptr;
  const std::size_t hash = std::hash<std::string>{}(spec_json);
  base::MutexLock lock(mu_);
  if (const auto it = by_campaign_.find(campaign_id);
      it != by_campaign_.end() && it->second.first == hash) {
    return it->second.second;
  }
  if (!speed_) speed_ = speed_fn_();
  auto spec = ParseSweepSpecText(spec_json);
  nlohmann::json out = nullptr;
  if (spec.ok() && speed_->particle_steps_per_s > 0) {
    out = EstimateJson(EstimateCost(spec.value, *speed_, workers_));
  }
  by_campaign_[campaign_id] = {hash, out};
  return out;
}

}  // namespace gs::plan
