#include "pool/remote.h"

#include <filesystem>
#include <fstream>
#include <sstream>

#include "runner/job_files.h"

namespace gs::pool {

namespace fs = std::filesystem;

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
    if (ch < 0x21 || ch > 0x7e) {
      return base::Status::InvalidArgument("worker: printable ASCII without spaces only");
    }
  }
  return base::Status::Ok();
}

RemoteWorkers::RemoteWorkers(store::Store& store, Fitter fitter, RemoteOptions options,
                             std::function<void()> on_change,
                             std::function<void(const std::string&)> log)
    : store_(store),
      fitter_(std::move(fitter)),
      options_(std::move(options)),
      on_change_(std::move(on_change)),
      log_(std::move(log)) {}

base::Result<std::optional<store::Job>> RemoteWorkers::Claim(const std::string& worker,
                                                             std::optional<std::int64_t> campaign) {
  GS_RETURN_IF_ERROR(CheckWorkerId(worker));
  return store_.ClaimNext(worker, options_.lease_seconds, campaign);
}

base::Result<store::LeaseRenewal> RemoteWorkers::Beat(const std::string& worker,
                                                      const std::vector<store::Heartbeat>& beats) {
  GS_RETURN_IF_ERROR(CheckWorkerId(worker));
  PendingBeat me{&worker, &beats, std::nullopt};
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
    owners.reserve(batch.size());
    for (const PendingBeat* p : batch) owners.push_back({*p->worker, *p->beats});
    auto renewed = store_.RenewLeasesOfMany(owners, options_.lease_seconds);
    lock.Lock();
    for (std::size_t i = 0; i < batch.size(); ++i) {
      if (renewed.ok()) {
        batch[i]->result.emplace((*renewed)[i]);
      } else {
        batch[i]->result.emplace(renewed.status());
      }
    }
    beat_writing_ = false;
    beat_cv_.NotifyAll();
  }
  return std::move(*me.result);
}

base::Status RemoteWorkers::Notice(const std::string& worker, std::int64_t job_id,
                                   const std::string& text) {
  GS_RETURN_IF_ERROR(CheckWorkerId(worker));
  return store_.AddNotice(job_id, worker, text);
}

namespace {

base::Result<std::string> ReadText(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return base::Status::NotFound("cannot read " + path.string());
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

}  // namespace

base::Status RemoteWorkers::CheckFiles(const store::Job& job, const RemoteReport& report) const {
  const fs::path data(options_.data_dir);
  bool has_result = false, has_manifest = false;
  for (const store::Artifact& f : report.files) {
    const fs::path rel(f.path);
    const fs::path norm = rel.lexically_normal();
    if (rel.empty() || rel.is_absolute() || norm.empty() || *norm.begin() == "..") {
      return base::Status::InvalidArgument("files: \"" + f.path +
                                           "\" is not a path inside the data directory");
    }
    auto digest = DigestFile(f.name, (data / norm).string());
    if (!digest.ok()) {
      return base::Status::InvalidArgument("files: " + f.name + " (" + f.path +
                                           ") is not in the daemon's data directory " +
                                           options_.data_dir + ": " + digest.status().message());
    }
    if (digest->sha256 != f.sha256 || static_cast<std::int64_t>(digest->bytes) != f.bytes) {
      return base::Status::InvalidArgument(
          "files: " + f.name + " (" + f.path + ") does not match the report: " +
          std::to_string(digest->bytes) + " bytes, sha256 " + digest->sha256 + " here");
    }
    if (f.name == "manifest") {
      has_manifest = true;
      auto manifest = ReadManifest((data / norm).string());
      if (!manifest.ok())
        return base::Status::InvalidArgument("files: " + manifest.status().message());
      if (manifest->job_key != job.key) {
        return base::Status::InvalidArgument("files: the manifest names job " + manifest->job_key +
                                             ", not " + job.key);
      }
    }
    if (f.name == "result.json") {
      has_result = true;
      auto text = ReadText(data / norm);
      if (!text.ok()) return text.status();
      const nlohmann::json stored = nlohmann::json::parse(*text, nullptr, false);
      if (stored.is_discarded() || stored != report.result) {
        return base::Status::InvalidArgument("result: differs from " + f.path);
      }
    }
  }
  if (job.kind == store::JobKind::kShear && (!has_result || !has_manifest)) {
    return base::Status::InvalidArgument("files: a shear job reports result.json and manifest");
  }
  return base::Status::Ok();
}

base::Result<Recorded> RemoteWorkers::Finish(const std::string& worker, std::int64_t job_id,
                                             const RemoteReport& report) {
  GS_RETURN_IF_ERROR(CheckWorkerId(worker));
  auto job = store_.GetJob(job_id);
  if (!job.ok()) return job.status();
  if (job->state != store::JobState::kRunning || job->lease_owner != worker) {
    return base::Status::FailedPrecondition("job " + std::to_string(job_id) +
                                            " is not running under " + worker);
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
      RecordOutcome(store_, fitter_, *job, worker, outcome,
                    [this, &worker](const std::string& m) { log_(m + " [" + worker + "]"); });
  if (recorded.what == Recorded::kNotRecorded) return recorded.status;
  if (on_change_) on_change_();
  return recorded.what;
}

}  // namespace gs::pool
