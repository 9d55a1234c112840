// The daemon's side of worker processes that run jobs elsewhere — a Slurm pilot on a cluster
// node running `grainsweep worker` — and talk to it over HTTP. The daemon stays the only
// process that opens the SQLite file: a worker claims a job with a lease, renews the lease with
// heartbeats that carry its progress, and reports the outcome, which is recorded exactly as the
// pool's threads record theirs (pool/outcome.h).
//
// A report is checked, not believed: every file it lists must lie inside the data directory
// (which the daemon and the workers share), exist, and have the size and SHA-256 it claims,
// computed here; a finished job's manifest must name the job's key, and a shear result must be
// what the job's result.json holds. A report on a job the worker does not hold is refused
// (kFailedPrecondition) and changes nothing. Worker ids start with "worker:" or "slurm:" so
// that they never look like the daemon's own thread owners (host:pid:start).
#pragma once

#include <cstdint>
#include <functional>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "base/status.h"
#include "base/thread_annotations.h"
#include "pool/fits.h"
#include "pool/outcome.h"
#include "store/store.h"

namespace gs::pool {

struct RemoteOptions {
  std::string data_dir;
  // Longer than the threads' lease: a worker keeps computing while the daemon is down or
  // restarting, and a worker whose Slurm job vanished is given back by reconciliation, not by
  // waiting for its lease.
  double lease_seconds = 180;
};

// What a worker says about the end of its run of a job.
struct RemoteReport {
  enum class Kind { kDone, kFailed, kReleased, kCancelled } kind = Kind::kDone;
  nlohmann::json result;               // kDone, shear jobs
  std::vector<store::Artifact> files;  // kDone: paths relative to the data directory
  base::StatusCode code = base::StatusCode::kInternal;  // kFailed
  std::string reason;  // kFailed: the runner's message; kReleased: why it stopped
};

// "done", "failed", "released", "cancelled"; nullopt otherwise.
std::optional<RemoteReport::Kind> ParseReportKind(const std::string& text);

// A worker id the daemon accepts: "worker:..." or "slurm:...", 8..256 printable ASCII bytes.
base::Status CheckWorkerId(const std::string& worker);

class RemoteWorkers {
 public:
  // `on_change` is called after a job ended (dependants may be runnable, fits due).
  RemoteWorkers(store::Store& store, Fitter fitter, RemoteOptions options,
                std::function<void()> on_change, std::function<void(const std::string&)> log);

  double lease_seconds() const { return options_.lease_seconds; }
  base::Result<std::optional<store::Job>> Claim(const std::string& worker,
                                                std::optional<std::int64_t> campaign);
  base::Result<store::LeaseRenewal> Beat(const std::string& worker,
                                         const std::vector<store::Heartbeat>& beats);
  base::Result<Recorded> Finish(const std::string& worker, std::int64_t job_id,
                                const RemoteReport& report);
  base::Status Notice(const std::string& worker, std::int64_t job_id, const std::string& text);

 private:
  base::Status CheckFiles(const store::Job& job, const RemoteReport& report) const;

  // Heartbeats arriving together are written in one transaction (a group commit): the first
  // caller writes the batch while the others wait for it, so a thousand workers cost a few
  // commits a second rather than a thousand.
  struct PendingBeat {
    const std::string* worker;
    const std::vector<store::Heartbeat>* beats;
    std::optional<base::Result<store::LeaseRenewal>> result;
  };
  base::Mutex beat_mu_;
  base::CondVar beat_cv_;
  std::vector<PendingBeat*> beat_queue_ GS_GUARDED_BY(beat_mu_);
  bool beat_writing_ GS_GUARDED_BY(beat_mu_) = false;

  store::Store& store_;
  Fitter fitter_;
  RemoteOptions options_;
  std::function<void()> on_change_;
  std::function<void(const std::string&)> log_;
};

}  // namespace gs::pool
