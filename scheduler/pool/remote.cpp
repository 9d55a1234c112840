#include "pool/remote.h"

#include <sys/random.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <set>

#include "base/sha256.h"
#include "dem/version.h"
#include "pool/disk_check.h"
#include "runner/job_files.h"
#include "runner/result_schema.h"
#include "spec/spec.h"

namespace gs::pool {

namespace {

using nlohmann::json;

constexpr std::uint64_t kMiB = 1 << 20;
// Bounds on a reported file's size: far above what a job writes (result.json of 10^4 cycles is
// a few MB; job.h5 holds loops and snapshots of up to 10^6 grains), far below what would let a
// report make the daemon hash for minutes.
constexpr std::uint64_t kMaxResultBytes = 64 * kMiB;
constexpr std::uint64_t kMaxManifestBytes = 1 * kMiB;
constexpr std::uint64_t kMaxDataBytes = 16ull << 30;

bool IsLowerHex(const std::string& text, std::size_t size) {
  if (text.size() != size) return false;
  for (char c : text) {
    if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'))) return false;
  }
  return true;
}

base::Result<std::string> NewLeaseSecret() {
  unsigned char bytes[16];
  std::size_t got = 0;
  while (got < sizeof bytes) {
    const ssize_t n = getrandom(bytes + got, sizeof bytes - got, 0);
    if (n < 0) {
      if (errno == EINTR) continue;
      return base::Status::Internal(std::string("getrandom: ") + std::strerror(errno));
    }
    got += static_cast<std::size_t>(n);
  }
  static constexpr char kHex[] = "0123456789abcdef";
  std::string out;
  for (unsigned char b : bytes) {
    out.push_back(kHex[b >> 4]);
    out.push_back(kHex[b & 15]);
  }
  return out;
}

base::Status NoLease() {
  return base::Status::InvalidArgument(
      "lease: the secret of the job's lease (32 hex digits, from the claim) is required");
}

}  // namespace

std::optional<RemoteReport::Kind> ParseReportKind(const std::string& text) {
  using Kind = RemoteReport::Kind;
  if (text == "done") return Kind::kDone;
  if (text == "failed") return Kind::kFailed;
  if (text == "released") return Kind::kReleased;
  if (text == "cancelled") return Kind::kCancelled;
  return std::nullopt;
}

base::Status CheckWorkerId(const std::string& worker) {
  if (worker.size() < 8 || worker.size() > 256) {
    return base::Status::InvalidArgument("worker: must be 8 to 256 characters");
  }
  if (worker.rfind("worker:", 0) != 0 && worker.rfind("slurm:", 0) != 0) {
    return base::Status::InvalidArgument("worker: must start with \"worker:\" or \"slurm:\"");
  }
  for (char ch : worker) {
    if (ch < 0x21 || ch > 0x7e || ch == '#') {
      return base::Status::InvalidArgument("worker: printable ASCII without spaces or '#' only");
    }
  }
  return base::Status::Ok();
}

bool IsLeaseSecret(const std::string& secret) {
  return IsLowerHex(secret, 32);
}

std::string LeaseOwner(const std::string& worker, const std::string& secret) {
  return worker + "#" + base::Sha256Hex(secret).substr(0, 32);
}

bool IsJobKey(const std::string& key) {
  return IsLowerHex(key, 64);
}

base::Result<std::vector<ExpectedFile>> ExpectedFiles(const store::Job& job) {
  if (!IsJobKey(job.key)) {
    return base::Status::InvalidArgument("job " + std::to_string(job.id) +
                                         " has no key of 64 hex digits");
  }
  if (job.kind == store::JobKind::kShear) {
    const std::string dir = "jobs/" + job.key + "/";
    return std::vector<ExpectedFile>{{"result.json", dir + "result.json", kMaxResultBytes},
                                     {"job.h5", dir + "job.h5", kMaxDataBytes},
                                     {"manifest", dir + "manifest", kMaxManifestBytes}};
  }
  auto params = ParseJobSpecText(job.params_json);
  if (!params.ok()) {
    return base::Status::InvalidArgument("job " + std::to_string(job.id) +
                                         ": its stored parameters do not parse");
  }
  const std::string stem = "prepared/" + PrepKey(params.value);
  return std::vector<ExpectedFile>{{"prepared.state", stem + ".state", kMaxDataBytes},
                                   {"prepared.h5", stem + ".h5", kMaxDataBytes}};
}

RemoteWorkers::RemoteWorkers(store::Store& store, Fitter fitter, RemoteOptions options,
                             std::function<void()> on_change,
                             std::function<void(const std::string&)> log)
    : store_(store),
      fitter_(std::move(fitter)),
      options_(std::move(options)),
      on_change_(std::move(on_change)),
      log_(std::move(log)) {}

base::Result<std::optional<Lease>> RemoteWorkers::Claim(const std::string& worker,
                                                        std::optional<std::int64_t> campaign) {
  GS_RETURN_IF_ERROR(CheckWorkerId(worker));
  auto secret = NewLeaseSecret();
  if (!secret.ok()) return secret.status();
  auto claimed = store_.ClaimNext(LeaseOwner(worker, *secret), options_.lease_seconds, campaign);
  if (!claimed.ok()) return claimed.status();
  if (!claimed->has_value()) return std::optional<Lease>();
  NoteLostCheckpoint(store_, **claimed, LeaseOwner(worker, *secret), options_.data_dir);
  return std::optional<Lease>(Lease{std::move(**claimed), std::move(*secret)});
}

base::Result<store::LeaseRenewal> RemoteWorkers::Beat(const std::string& worker,
                                                      const std::vector<LeasedBeat>& beats) {
  GS_RETURN_IF_ERROR(CheckWorkerId(worker));
  // One owner per job: each lease has its own secret.
  std::vector<store::Store::OwnerBeats> mine;
  mine.reserve(beats.size());
  for (const LeasedBeat& b : beats) {
    if (!IsLeaseSecret(b.secret)) return NoLease();
    mine.push_back({LeaseOwner(worker, b.secret), {b.beat}});
  }
  PendingBeat me{&mine, std::nullopt};
  base::MutexLock lock(beat_mu_);
  beat_queue_.push_back(&me);
  while (!me.result) {
    if (beat_writing_) {
      beat_cv_.Wait(beat_mu_);
      continue;
    }
    beat_writing_ = true;
    std::vector<PendingBeat*> batch;
    batch.swap(beat_queue_);
    lock.Unlock();
    std::vector<store::Store::OwnerBeats> owners;
    for (const PendingBeat* p : batch)
      owners.insert(owners.end(), p->owners->begin(), p->owners->end());
    auto renewed = store_.RenewLeasesOfMany(owners, options_.lease_seconds);
    lock.Lock();
    std::size_t at = 0;
    for (PendingBeat* p : batch) {
      if (!renewed.ok()) {
        p->result.emplace(renewed.status());
        continue;
      }
      const auto first = renewed->begin() + static_cast<std::ptrdiff_t>(at);
      at += p->owners->size();
      p->result.emplace(std::vector<store::LeaseRenewal>(
          first, renewed->begin() + static_cast<std::ptrdiff_t>(at)));
    }
    beat_writing_ = false;
    beat_cv_.NotifyAll();
  }
  if (!me.result->ok()) return me.result->status();
  store::LeaseRenewal out;
  for (const store::LeaseRenewal& r : **me.result) {
    out.cancel_requested.insert(out.cancel_requested.end(), r.cancel_requested.begin(),
                                r.cancel_requested.end());
    out.lost.insert(out.lost.end(), r.lost.begin(), r.lost.end());
  }
  return out;
}

base::Status RemoteWorkers::Notice(const std::string& worker, const std::string& secret,
                                   std::int64_t job_id, const std::string& text, bool* dropped) {
  GS_RETURN_IF_ERROR(CheckWorkerId(worker));
  if (!IsLeaseSecret(secret)) return NoLease();
  if (dropped != nullptr) *dropped = false;
  base::Status s =
      store_.AddNotice(job_id, LeaseOwner(worker, secret),
                       text.substr(0, options_.max_notice_bytes), options_.max_notices);
  if (s.code() == base::StatusCode::kResourceExhausted && dropped != nullptr &&
      s.message().find("notices already") != std::string::npos) {
    *dropped = true;
    return base::Status::Ok();
  }
  return s;
}

std::string RemoteWorkers::EngineVersion() const {
  return options_.engine_version.empty() ? dem::EngineVersion() : options_.engine_version;
}

base::Status RemoteWorkers::CheckFiles(const store::Job& job, const RemoteReport& report) const {
  auto expected = ExpectedFiles(job);
  if (!expected.ok()) return expected.status();
  std::string names;
  for (const ExpectedFile& e : *expected) names += (names.empty() ? "" : ", ") + e.name;
  const std::string kind = store::KindName(job.kind);
  const auto wrong = [&](const std::string& why) {
    return base::Status::InvalidArgument("files: " + why + " (a " + kind + " job reports " + names +
                                         ", each once, where the daemon puts them)");
  };
  if (report.files.size() != expected->size()) {
    return wrong(std::to_string(report.files.size()) + " files reported");
  }
  std::set<std::string> seen;
  for (const store::Artifact& f : report.files) {
    const ExpectedFile* e = nullptr;
    for (const ExpectedFile& x : *expected) {
      if (x.name == f.name) e = &x;
    }
    if (e == nullptr) return wrong(json(f.name.substr(0, 64)).dump() + " is not one of them");
    if (!seen.insert(f.name).second) return wrong(f.name + " is reported twice");
    if (f.path != e->relative) return wrong(f.name + " is at " + e->relative + ", not elsewhere");
  }
  const auto deadline = std::chrono::steady_clock::now() +
                        std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                            std::chrono::duration<double>(options_.read_deadline_seconds));
  std::vector<OutputFile> computed;
  std::string result_text, manifest_text;
  for (const ExpectedFile& e : *expected) {
    std::string* text = e.name == "result.json" ? &result_text
                        : e.name == "manifest"  ? &manifest_text
                                                : nullptr;
    auto digest =
        DigestContained(e.name, options_.data_dir, e.relative, e.max_bytes, deadline, text);
    if (!digest.ok()) {
      return base::Status::InvalidArgument("files: " + e.name + ": " + digest.status().message());
    }
    const store::Artifact* reported = nullptr;
    for (const store::Artifact& f : report.files) {
      if (f.name == e.name) reported = &f;
    }
    if (digest->sha256 != reported->sha256 ||
        static_cast<std::int64_t>(digest->bytes) != reported->bytes) {
      return base::Status::InvalidArgument(
          "files: " + e.name + " (" + e.relative + ") does not match the report: " +
          std::to_string(digest->bytes) + " bytes, sha256 " + digest->sha256 + " here");
    }
    computed.push_back(std::move(*digest));
  }
  if (job.kind != store::JobKind::kShear) return base::Status::Ok();
  auto manifest = ParseManifest(manifest_text, "jobs/" + job.key + "/manifest");
  if (!manifest.ok()) return base::Status::InvalidArgument("files: " + manifest.status().message());
  if (manifest->job_key != job.key) {
    return base::Status::InvalidArgument("files: the manifest names job " +
                                         json(manifest->job_key.substr(0, 80)).dump() + ", not " +
                                         job.key);
  }
  if (manifest->engine_version != EngineVersion()) {
    return base::Status::InvalidArgument("files: the manifest was written by engine " +
                                         json(manifest->engine_version.substr(0, 80)).dump() +
                                         ", not this daemon's " + EngineVersion() +
                                         " (a pilot running another build?)");
  }
  for (const OutputFile& c : computed) {
    if (c.name == "manifest") continue;
    if (!ManifestLists(*manifest, c.name, c.sha256, c.bytes)) {
      return base::Status::InvalidArgument("files: " + c.name +
                                           " does not match what the manifest records for it");
    }
  }
  if (manifest->files.size() != computed.size() - 1) {
    return base::Status::InvalidArgument("files: the manifest lists other files than " +
                                         std::string("result.json and job.h5"));
  }
  return CheckResult(job, result_text, report);
}

base::Status RemoteWorkers::CheckResult(const store::Job& job, const std::string& text,
                                        const RemoteReport& report) const {
  std::vector<Problem> problems;
  auto stored = ReadJsonText(text, problems);
  if (!stored) {
    return base::Status::InvalidArgument("result.json: not valid JSON: " +
                                         FormatProblems(problems));
  }
  if (*stored != report.result) {
    return base::Status::InvalidArgument("result: differs from jobs/" + job.key + "/result.json");
  }
  GS_RETURN_IF_ERROR(CheckResultSchema(*stored));
  const auto mismatch = [&](const std::string& what) {
    return base::Status::InvalidArgument("result: " + what + " is not job " +
                                         std::to_string(job.id) + "'s");
  };
  if ((*stored)["job_key"] != job.key) return mismatch("job_key");
  if ((*stored)["engine_version"] != EngineVersion()) return mismatch("engine_version");
  const store::JobPoint& p = job.point;
  if ((*stored)["N"] != p.N || (*stored)["seed"] != p.seed || (*stored)["mu"] != p.mu ||
      (*stored)["pressure_hat"] != p.pressure_hat || (*stored)["gamma0_eff"] != p.gamma0_eff ||
      (*stored)["omega_hat_over_2pi"] != p.omega_hat_over_2pi) {
    return mismatch("the grid point (N, seed, mu, pressure_hat, gamma0_eff, omega_hat_over_2pi)");
  }
  if (auto spec = stored->find("job"); spec != stored->end()) {
    auto params = ParseJobSpecText(job.params_json);
    if (!params.ok() || *spec != JobToJson(params.value)) return mismatch("the job spec");
  }
  return base::Status::Ok();
}

base::Result<Recorded> RemoteWorkers::Finish(const std::string& worker, const std::string& secret,
                                             std::int64_t job_id, const RemoteReport& report) {
  GS_RETURN_IF_ERROR(CheckWorkerId(worker));
  if (!IsLeaseSecret(secret)) return NoLease();
  const std::string owner = LeaseOwner(worker, secret);
  auto job = store_.GetJob(job_id);
  if (!job.ok()) return job.status();
  if (job->state != store::JobState::kRunning || job->lease_owner != owner) {
    return base::Status::FailedPrecondition("job " + std::to_string(job_id) +
                                            " is not running under " + worker + " with this lease");
  }
  RunOutcome outcome;
  using Kind = RemoteReport::Kind;
  switch (report.kind) {
    case Kind::kDone:
      GS_RETURN_IF_ERROR(CheckFiles(*job, report));
      outcome.result = &report.result;
      outcome.files = report.files;
      break;
    case Kind::kFailed:
      outcome.status = base::Status(
          report.code == base::StatusCode::kOk ? base::StatusCode::kInternal : report.code,
          report.reason);
      break;
    case Kind::kReleased:
      outcome.status = base::Status::Aborted(report.reason);
      outcome.stop = StopCause::kOwnerStops;
      outcome.stop_reason = report.reason.empty() ? "the worker stopped" : report.reason;
      break;
    case Kind::kCancelled:
      outcome.status = base::Status::Aborted("cancelled");
      outcome.stop = StopCause::kCancelRequested;
      break;
  }
  // A worker's "failed" with kAborted would otherwise read as a stop: keep it a failure.
  if (report.kind == Kind::kFailed && outcome.status.code() == base::StatusCode::kAborted) {
    outcome.status = base::Status::Internal(report.reason);
  }
  const RecordReport recorded =
      RecordOutcome(store_, fitter_, *job, owner, outcome,
                    [this, &worker](const std::string& m) { log_(m + " [" + worker + "]"); });
  if (recorded.what == Recorded::kNotRecorded) return recorded.status;
  if (on_change_) on_change_();
  return recorded.what;
}

}  // namespace gs::pool
