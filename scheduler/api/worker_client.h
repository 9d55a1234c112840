// The worker routes of the API (api/server.h) seen from a worker process: typed calls for
// `grainsweep worker`, one HTTP request each, no retries (the caller decides).
//
// A claim reply is checked before it is believed: a job id, a kind ("prep" or "shear"), a key of
// 64 hex digits (the worker makes paths of it: anything else could name a place outside the data
// directory) and a lease secret of 32 hex digits; otherwise kCorruption and nothing is run.
//
// Errors: kIOError when the daemon cannot be reached or answers 5xx (try again later); 401 (no
// or a wrong token) as kFailedPrecondition, with last_unauthorized() set; 409 (the worker does
// not hold the job) as kNotFound; any other 4xx as kInvalidArgument with the daemon's message.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "api/client.h"
#include "base/status.h"
#include "pool/remote.h"
#include "store/store.h"

namespace gs::api {

struct ClaimedJob {
  std::int64_t id = 0;
  std::string kind;  // "prep" or "shear"
  std::string key;
  std::string params_json;
  int attempts = 0;
  std::string lease;  // the lease's secret: every later call on the job carries it
};

class WorkerClient {
 public:
  WorkerClient(const std::string& url, std::string token, std::string worker_id);

  const std::string& worker_id() const { return worker_; }
  base::Result<std::optional<ClaimedJob>> Claim(std::optional<std::int64_t> campaign);
  base::Result<store::LeaseRenewal> Beat(const std::vector<pool::LeasedBeat>& beats);
  // What the daemon recorded: "done", "released", "cancelled", "retried", "failed", ...
  base::Result<std::string> Finish(const ClaimedJob& job, const pool::RemoteReport& report);
  base::Status Notice(const ClaimedJob& job, const std::string& text);
  // True when the last error was the daemon refusing the token (401).
  bool last_unauthorized() const { return last_unauthorized_; }

 private:
  base::Result<nlohmann::json> Call(const std::string& path, nlohmann::json body);

  ApiClient client_;
  std::string worker_;
  bool last_unauthorized_ = false;
};

}  // namespace gs::api
