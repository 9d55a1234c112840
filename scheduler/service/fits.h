// The fits of a campaign as its users see them: every group's stored fit while it is current,
// otherwise a provisional one computed on demand (through a FitCache, so that many pollers do
// not refit a group on every request); and the refit of fits stored by another fitting version.
// Storing the fit when a group's last job finishes is the pool's (pool/fits.h).
#pragma once

#include <cstdint>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "base/status.h"
#include "base/thread_annotations.h"
#include "pool/fits.h"
#include "store/store.h"

namespace gs::service {

using pool::FitRequest;
using pool::Fitter;

// Refits every stored fit whose "fit_version" is not `current_version` (fits stored by a binary
// with other fitting rules), so an upgrade never keeps serving stale exponents. Returns how many
// groups were refitted.
base::Result<int> RefitStale(store::Store& store, const std::string& current_version,
                             const Fitter& fitter);

// Provisional fits recently computed, so that many pollers of GET .../fits do not refit a
// group on every request: an entry is reused while its group's done jobs are unchanged, or for
// max_age_seconds after it was computed. Thread-safe.
class FitCache {
 public:
  explicit FitCache(double max_age_seconds = 10) : max_age_s_(max_age_seconds) {}
  // The cached fit of (campaign, group) computed from `job_ids`, or within max age; null if none.
  nlohmann::json Find(std::int64_t campaign, const std::string& group,
                      const std::vector<std::int64_t>& job_ids, double now) const;
  void Put(std::int64_t campaign, const std::string& group, std::vector<std::int64_t> job_ids,
           nlohmann::json fit, double now);

 private:
  struct Entry {
    std::vector<std::int64_t> job_ids;
    nlohmann::json fit;
    double at = 0;
  };
  double max_age_s_;
  mutable base::Mutex mu_;
  std::map<std::pair<std::int64_t, std::string>, Entry> entries_ GS_GUARDED_BY(mu_);
};

// Every group of the campaign: the stored fit when it is current (same done jobs), otherwise a
// provisional fit of the done results (status "provisional" — a quick fit is never "final" —
// computed with `quick`, through `cache` when given), or a stub naming the group with "reason": "no
// results yet". Each entry has "jobs_done" and "jobs_total" of its group, "pressures_total" and
// "pressures_finished" (no job of that pressure pending or running), and "pressure_jobs":
// [{"pressure_hat", "jobs_done", "jobs_total", "finished"}] by ascending pressure.
base::Result<nlohmann::json> CampaignFitsJson(store::Store& store, std::int64_t campaign_id,
                                              const Fitter& fitter, FitCache* cache = nullptr);

}  // namespace gs::service
