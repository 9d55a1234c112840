// The daemon's side of worker processes that run jobs elsewhere — a Slurm pilot on a cluster
// node running `grainsweep worker` — and talk to it over HTTP. The daemon stays the only
// process that opens the SQLite file: a worker claims a job with a lease, renews the lease with
// heartbeats that carry its progress, and reports the outcome, which is recorded exactly as the
// pool's threads record theirs (pool/outcome.h).
//
// A report is checked, not believed (the threat model: a pilot holds the token, and may be buggy,
// stale, on a bad disk or in the wrong hands):
//   - The lease. A claim hands the worker a lease secret (128 random bits as 32 hex digits, shown
//     by no route and stored nowhere: the job's lease owner is "<worker>#<first 32 hex digits of
//     its SHA-256>"), and a heartbeat, notice, give-back or finish must carry it: without it the
//     call is refused, with another the job is not this caller's (lost / 409) and nothing
//     changes. Knowing a worker id is no longer enough to speak for it.
//   - The files. The daemon decides where a job's files are (ExpectedFiles: jobs/<key>/
//     result.json, job.h5, manifest for a shear job; prepared/<prep key>.state and .h5 for a
//     preparation) and the report must name exactly those, each once. Each is opened inside the
//     data directory without following links (base::ContainedFile: regular files only, bounded
//     sizes, a read deadline), and its SHA-256 and size computed here must equal the report's.
//     A refusal names only the files the report had a right to name.
//   - The manifest: intact, naming the job's key and the daemon's engine version, and listing
//     result.json and job.h5 with the digests computed here.
//   - The result: result.json's bytes (the ones hashed) parse to the report's result; it
//     validates against schema/result.schema.json (runner/result_schema.h: no unknown key,
//     finite numbers within the physical bounds stated there); its job_key, grid point and job
//     spec equal the job's.
//   - Notices: at most max_notices per job, each cut to max_notice_bytes; past the count they
//     are dropped (and said to be).
// A report on a job the worker does not hold is refused (kFailedPrecondition) and changes
// nothing. Worker ids start with "worker:" or "slurm:" so that they never look like the
// daemon's own thread owners (host:pid:start), and hold no '#'.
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
  // The engine version a finished job's manifest and result must name; "": dem::EngineVersion().
  std::string engine_version;
  // Reading one reported file may take this long (a file on a failing disk).
  double read_deadline_seconds = 30;
  int max_notices = 64;  // per job
  std::size_t max_notice_bytes = 1000;
  // Called with the worker id of each claim, heartbeat, finish and notice whose id is well
  // formed: the Slurm executor learns from it which pilots have called in.
  std::function<void(const std::string& worker)> on_call_in;
};

// What a claim hands a worker: the job and the secret of its lease.
struct Lease {
  store::Job job;
  std::string secret;
};

// A worker's heartbeat on one job, with the secret of its lease.
struct LeasedBeat {
  store::Heartbeat beat;
  std::string secret;
};

// A well-formed lease secret: 32 lowercase hex digits.
bool IsLeaseSecret(const std::string& secret);
// The owner a job leased to `worker` with `secret` is stored under.
std::string LeaseOwner(const std::string& worker, const std::string& secret);
// A job key as the daemon makes them: 64 lowercase hex digits.
bool IsJobKey(const std::string& key);

// A file the daemon expects a finished job to have left, relative to the data directory.
struct ExpectedFile {
  std::string name;  // "result.json", "job.h5", "manifest", "prepared.state", "prepared.h5"
  std::string relative;
  std::uint64_t max_bytes = 0;
};
// The files a done job of this kind must report, where the daemon puts them; kInvalidArgument
// for a job whose key or stored parameters cannot name a place.
base::Result<std::vector<ExpectedFile>> ExpectedFiles(const store::Job& job);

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
  base::Result<std::optional<Lease>> Claim(const std::string& worker,
                                           std::optional<std::int64_t> campaign);
  base::Result<store::LeaseRenewal> Beat(const std::string& worker,
                                         const std::vector<LeasedBeat>& beats);
  base::Result<Recorded> Finish(const std::string& worker, const std::string& secret,
                                std::int64_t job_id, const RemoteReport& report);
  // kOk with *dropped set when the job has max_notices already.
  base::Status Notice(const std::string& worker, const std::string& secret, std::int64_t job_id,
                      const std::string& text, bool* dropped = nullptr);

 private:
  base::Status CheckFiles(const store::Job& job, const RemoteReport& report) const;
  base::Status CheckResult(const store::Job& job, const std::string& text,
                           const RemoteReport& report) const;
  std::string EngineVersion() const;
  base::Status CallIn(const std::string& worker) const;

  // Heartbeats arriving together are written in one transaction (a group commit): the first
  // caller writes the batch while the others wait for it, so a thousand workers cost a few
  // commits a second rather than a thousand.
  struct PendingBeat {
    const std::vector<store::Store::OwnerBeats>* owners;
    std::optional<base::Result<std::vector<store::LeaseRenewal>>> result;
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
