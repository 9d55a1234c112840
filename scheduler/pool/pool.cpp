#include "pool/pool.h"

#include <pthread.h>
#include <sys/resource.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <system_error>

#include "base/sha256.h"
#include "pool/disk_check.h"
#include "pool/outcome.h"
#include "spec/spec.h"

namespace gs::pool {

namespace fs = std::filesystem;

// ---------------------------------------------------------------------------------------------
// Owners

namespace {

std::string HostName() {
  char buf[256] = {};
  if (gethostname(buf, sizeof buf - 1) != 0) return "localhost";
  return buf;
}

// Field 22 of /proc/<pid>/stat: the start time in clock ticks after boot; "" if gone.
std::string ProcessStartTime(long pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
  if (!in) return "";
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  // The command name (field 2) is in parentheses and may hold spaces: start after the last ')'.
  auto close = text.rfind(')');
  if (close == std::string::npos) return "";
  std::istringstream rest(text.substr(close + 1));
  std::string field;
  for (int i = 3; i <= 22; ++i) {
    if (!(rest >> field)) return "";
  }
  return field;
}

}  // namespace

std::string MakeOwnerId() {
  const long pid = static_cast<long>(getpid());
  return HostName() + ":" + std::to_string(pid) + ":" + ProcessStartTime(pid);
}

std::string MakeWorkerId() {
  const long pid = static_cast<long>(getpid());
  const std::string process = std::to_string(pid) + ":" + ProcessStartTime(pid);
  auto env = [](const char* name) -> std::string {
    const char* v = std::getenv(name);
    return v != nullptr ? v : "";
  };
  std::string node = env("SLURMD_NODENAME");
  if (node.empty()) node = HostName();
  std::string job = env("SLURM_JOB_ID");
  if (!env("SLURM_ARRAY_JOB_ID").empty() && !env("SLURM_ARRAY_TASK_ID").empty()) {
    job = env("SLURM_ARRAY_JOB_ID") + "_" + env("SLURM_ARRAY_TASK_ID");
  }
  if (job.empty()) return "worker:" + node + ":" + process;
  return "slurm:" + job + ":" + node + ":" + process;
}

std::optional<WorkerPlace> PlaceOfWorker(const std::string& lease_owner) {
  // A worker process's lease owner is "<worker id>#<lease tag>" (pool/remote.h).
  const std::string owner = lease_owner.substr(0, lease_owner.find('#'));
  std::vector<std::string> parts;
  std::size_t start = 0;
  for (;;) {
    auto colon = owner.find(':', start);
    parts.push_back(owner.substr(start, colon - start));
    if (colon == std::string::npos) break;
    start = colon + 1;
  }
  if (parts.size() == 5 && parts[0] == "slurm") return WorkerPlace{parts[1], parts[2]};
  if (parts.size() == 4 && parts[0] == "worker") return WorkerPlace{"", parts[1]};
  return std::nullopt;
}

bool OwnerIsDead(const std::string& owner) {
  // host:pid:start; the host may itself hold no ':'.
  auto last = owner.rfind(':');
  if (last == std::string::npos || last == 0) return false;
  auto mid = owner.rfind(':', last - 1);
  if (mid == std::string::npos) return false;
  const std::string host = owner.substr(0, mid);
  const std::string pid_text = owner.substr(mid + 1, last - mid - 1);
  const std::string start = owner.substr(last + 1);
  if (host != HostName()) return false;
  char* end = nullptr;
  long pid = std::strtol(pid_text.c_str(), &end, 10);
  if (pid_text.empty() || *end != '\0' || pid <= 0) return false;
  const std::string now = ProcessStartTime(pid);
  return now.empty() || now != start;
}

// ---------------------------------------------------------------------------------------------
// Results

namespace {

std::optional<double> Number(const nlohmann::json& doc, const char* key) {
  auto it = doc.find(key);
  if (it == doc.end() || !it->is_number()) return std::nullopt;
  return it->get<double>();
}

}  // namespace

base::Result<store::ResultColumns> CheckResult(const nlohmann::json& result) {
  if (!result.is_object()) return base::Status::Internal("the result is not a JSON object");
  store::ResultColumns c;
  for (const char* key : {"storage_modulus", "loss_modulus"}) {
    auto v = Number(result, key);
    if (!v) return base::Status::Internal(std::string("the result has no number ") + key);
    if (!std::isfinite(*v))
      return base::Status::Internal(std::string("the result's ") + key + " is not finite");
  }
  c.storage_modulus = Number(result, "storage_modulus");
  c.loss_modulus = Number(result, "loss_modulus");
  c.storage_modulus_err = Number(result, "storage_modulus_err");
  c.loss_modulus_err = Number(result, "loss_modulus_err");
  c.storage_modulus_h1 = Number(result, "storage_modulus_h1");
  c.loss_modulus_h1 = Number(result, "loss_modulus_h1");
  c.phi_mean = Number(result, "phi_mean");
  c.z_mean = Number(result, "z_mean");
  c.mu_macro = Number(result, "mu_macro");
  c.coupled_stress_ratio_max = Number(result, "coupled_stress_ratio_max");
  return c;
}

namespace {

bool Same(const store::ResultColumns& a, const store::ResultColumns& b) {
  return a.storage_modulus == b.storage_modulus && a.loss_modulus == b.loss_modulus &&
         a.storage_modulus_err == b.storage_modulus_err &&
         a.loss_modulus_err == b.loss_modulus_err && a.storage_modulus_h1 == b.storage_modulus_h1 &&
         a.loss_modulus_h1 == b.loss_modulus_h1 && a.phi_mean == b.phi_mean &&
         a.z_mean == b.z_mean && a.mu_macro == b.mu_macro &&
         a.coupled_stress_ratio_max == b.coupled_stress_ratio_max;
}

}  // namespace

bool ResultIsConsistent(const store::ResultRow& r) {
  if (!r.result_sha256.empty() && base::Sha256Hex(r.result_json) != r.result_sha256) return false;
  const nlohmann::json doc = nlohmann::json::parse(r.result_json, nullptr, false);
  auto columns = CheckResult(doc);
  return columns.ok() && Same(*columns, r.columns);
}

bool IsNoSpace(const base::Status& status) {
  const std::string& m = status.message();
  return !status.ok() && (m.find(std::strerror(ENOSPC)) != std::string::npos ||
                          m.find(std::strerror(EDQUOT)) != std::string::npos);
}

// ---------------------------------------------------------------------------------------------
// The pool

// `seconds` from now, for a wait that may wake early and wait again.
std::chrono::steady_clock::time_point Deadline(double seconds) {
  return std::chrono::steady_clock::now() +
         std::chrono::duration_cast<std::chrono::steady_clock::duration>(
             std::chrono::duration<double>(seconds));
}

enum class StopReason : int { kNone = 0, kCancelRequested, kShutdown, kLeaseLost };

struct WorkerPool::Active {
  std::int64_t job_id = 0;
  std::string checkpoint_path;
  std::atomic<bool> cancel{false};
  std::atomic<int> reason{static_cast<int>(StopReason::kNone)};
  base::Mutex mu;
  JobProgress progress GS_GUARDED_BY(mu);

  void Stop(StopReason why) {
    int none = static_cast<int>(StopReason::kNone);
    reason.compare_exchange_strong(none, static_cast<int>(why));
    cancel.store(true);
  }
  StopReason Reason() const { return static_cast<StopReason>(reason.load()); }
};

WorkerPool::WorkerPool(store::Store& store, JobRunner runner, PoolOptions options, Fitter fitter)
    : store_(store),
      runner_(std::move(runner)),
      options_(std::move(options)),
      fitter_(std::move(fitter)) {
  if (options_.workers < 0) {
    options_.workers = std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  }
  if (options_.owner.empty()) options_.owner = MakeOwnerId();
}

WorkerPool::~WorkerPool() {
  Shutdown();
}

void WriteLogLine(const LogSink& log, const char* stderr_prefix, const std::string& line) {
  if (log) {
    log(line);
  } else {
    std::fprintf(stderr, "grainsweep: %s%s\n", stderr_prefix, line.c_str());
  }
}

void WorkerPool::Log(const std::string& message) const {
  WriteLogLine(options_.log, "", message);
}

base::Status WorkerPool::Start() {
  {
    base::MutexLock lock(mu_);
    if (started_) return base::Status::FailedPrecondition("the pool is started already");
  }
  auto dead = store_.ReclaimOwners(
      [this](const std::string& owner) { return owner != options_.owner && OwnerIsDead(owner); },
      "owner process gone; reclaimed at start-up");
  if (!dead.ok()) return dead.status();
  if (*dead > 0) Log("reclaimed " + std::to_string(*dead) + " jobs of a stopped process");
  auto expired = store_.ReclaimExpired();
  if (!expired.ok()) return expired.status();
  if (*expired > 0) Log("reclaimed " + std::to_string(*expired) + " jobs with expired leases");
  auto on_disk = NoteResultsOnDisk(store_, options_.data_dir, options_.owner);
  if (!on_disk.ok()) return on_disk.status();
  if (*on_disk > 0) {
    Log("found " + std::to_string(*on_disk) +
        " finished jobs on disk that the database does not record as done (each has an event); "
        "they are recorded when they run, without being computed again");
  }

  std::error_code ec;
  fs::create_directories(fs::path(options_.data_dir) / "jobs", ec);
  fs::create_directories(fs::path(options_.data_dir) / "prepared", ec);
  if (ec) return base::Status::IOError("create " + options_.data_dir + ": " + ec.message());

  fits_due_.store(true);  // groups completed by earlier campaigns or processes
  base::MutexLock lock(mu_);
  started_ = true;
  worker_clocks_.assign(static_cast<std::size_t>(options_.workers), std::nullopt);
  for (int i = 0; i < options_.workers; ++i) {
    threads_.emplace_back([this, i] {
      if (options_.worker_nice != 0) {
        // Linux: a thread id names one thread for setpriority.
        (void)setpriority(PRIO_PROCESS, static_cast<id_t>(gettid()), options_.worker_nice);
      }
      clockid_t clock{};
      if (pthread_getcpuclockid(pthread_self(), &clock) == 0) {
        base::MutexLock l(mu_);
        worker_clocks_[static_cast<std::size_t>(i)] = clock;
      }
      WorkerMain();
      timespec ts{};
      base::MutexLock l(mu_);
      if (clock_gettime(clock, &ts) == 0) {
        finished_worker_cpu_s_ +=
            static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
      }
      worker_clocks_[static_cast<std::size_t>(i)].reset();
    });
  }
  heartbeat_ = std::thread([this] { HeartbeatMain(); });
  return base::Status::Ok();
}

void WorkerPool::Notify() {
  fits_due_.store(true);
  Wake();
}

void WorkerPool::Wake() {
  base::MutexLock lock(mu_);
  ++generation_;
  beat_now_ = true;
  work_cv_.NotifyAll();
  beat_cv_.NotifyAll();
}

void WorkerPool::Shutdown() {
  base::MutexLock once(shutdown_mu_);
  std::vector<std::thread> threads;
  {
    base::MutexLock lock(mu_);
    stopping_ = true;
    for (auto& [id, active] : active_) active->Stop(StopReason::kShutdown);
    work_cv_.NotifyAll();
    threads.swap(threads_);
  }
  for (auto& t : threads) {
    if (t.joinable()) t.join();
  }
  {
    base::MutexLock lock(mu_);
    beat_stop_ = true;
    beat_cv_.NotifyAll();
  }
  if (heartbeat_.joinable()) heartbeat_.join();
}

void WorkerPool::WorkerMain() {
  for (;;) {
    std::uint64_t seen = 0;
    {
      base::MutexLock lock(mu_);
      if (stopping_) return;
      seen = generation_;
    }
    if (fits_due_.exchange(false)) FitCompleteGroups();
    auto claimed = store_.ClaimNext(options_.owner, options_.lease_seconds, options_.campaign);
    if (claimed.ok() && claimed->has_value()) {
      RunOne(**claimed);
      continue;
    }
    if (!claimed.ok()) Log("claiming a job: " + claimed.status().ToString());
    base::MutexLock lock(mu_);
    const auto until = Deadline(options_.idle_poll_seconds);
    while (!stopping_ && generation_ == seen) {
      if (work_cv_.WaitUntil(mu_, until) == std::cv_status::timeout) break;
    }
  }
}

void WorkerPool::RunOne(const store::Job& job) {
  NoteLostCheckpoint(store_, job, options_.owner, options_.data_dir);
  auto active = std::make_shared<Active>();
  active->job_id = job.id;
  const JobPaths paths = PathsOf(options_.data_dir, job.key);
  active->checkpoint_path = (fs::path(paths.job_dir) / "checkpoint").string();
  {
    base::MutexLock lock(mu_);
    active_[job.id] = active;
    if (stopping_) active->Stop(StopReason::kShutdown);
  }
  const std::string name =
      std::string(store::KindName(job.kind)) + " job " + std::to_string(job.id);
  RunControl control;
  control.cancel = &active->cancel;
  control.resume = true;
  control.progress = [active](const JobProgress& p) {
    base::MutexLock lock(active->mu);
    active->progress = p;
  };
  control.notice = [this, &job, &name](const std::string& text) {
    Log(name + ": " + text);
    base::Status s = store_.AddNotice(job.id, options_.owner, text);
    if (!s.ok()) Log(name + ": recording a notice: " + s.ToString());
  };
  RunResult run = RunStoredJob(runner_, job.kind == store::JobKind::kPrep, job.params_json, paths,
                               options_.checkpoint, control);
  {
    base::MutexLock lock(mu_);
    active_.erase(job.id);
  }
  Finish(job, *active, run.status, run.output ? &*run.output : nullptr);
}

void WorkerPool::Finish(const store::Job& job, Active& active, base::Status status,
                        const JobOutput* output) {
  RunOutcome outcome;
  outcome.status = std::move(status);
  switch (active.Reason()) {
    case StopReason::kNone:
      break;
    case StopReason::kCancelRequested:
      outcome.stop = StopCause::kCancelRequested;
      break;
    case StopReason::kShutdown:
      outcome.stop = StopCause::kOwnerStops;
      break;
    case StopReason::kLeaseLost:
      outcome.stop = StopCause::kLeaseLost;
      break;
  }
  if (output != nullptr) {
    outcome.result = &output->result;
    outcome.files = Artifacts(*output);
  }
  const RecordReport report = RecordOutcome(store_, fitter_, job, options_.owner, outcome,
                                            [this](const std::string& m) { Log(m); });
  switch (report.what) {
    case Recorded::kDone:
      ++jobs_done_;
      {
        base::MutexLock lock(mu_);
        no_space_.episode = 0;  // it wrote all its files: there is room again
      }
      Wake();  // dependants may be runnable now
      break;
    case Recorded::kReleased:
      ++jobs_released_;
      break;
    case Recorded::kCancelled:
      ++jobs_cancelled_;
      break;
    case Recorded::kRetried:
    case Recorded::kFailed:
      ++attempts_failed_;
      CountFailure(outcome.status);
      Wake();
      break;
    case Recorded::kDropped:
    case Recorded::kNotRecorded:
      break;
  }
}

void WorkerPool::CountFailure(const base::Status& status) {
  if (status.code() == base::StatusCode::kResourceExhausted) ++attempts_resource_exhausted_;
  if (!IsNoSpace(status)) return;
  const double now = store_.Now();
  base::MutexLock lock(mu_);
  NoSpaceFailures& f = no_space_;
  if (!f.Live(now)) {
    f.episode = 0;
    f.episode_since = now;
  }
  ++f.episode;
  ++f.total;
  f.last_at = now;
  f.last_reason = status.ToString();
}

std::vector<store::Artifact> WorkerPool::Artifacts(const JobOutput& output) const {
  std::vector<store::Artifact> out;
  for (const OutputFile& f : output.files) {
    const fs::path rel = fs::path(f.path).lexically_relative(options_.data_dir);
    const bool inside = !rel.empty() && *rel.begin() != "..";
    out.push_back(
        {f.name, inside ? rel.string() : f.path, f.sha256, static_cast<std::int64_t>(f.bytes)});
  }
  return out;
}

void WorkerPool::FitCompleteGroups() {
  auto fitted = pool::FitCompleteGroups(store_, fitter_, options_.campaign);
  if (!fitted.ok()) {
    Log("fitting complete groups: " + fitted.status().ToString());
  } else if (*fitted > 0) {
    Log("stored the final fit of " + std::to_string(*fitted) + " complete group(s)");
  }
}

std::vector<store::Heartbeat> WorkerPool::CollectBeats() {
  std::vector<std::shared_ptr<Active>> actives;
  {
    base::MutexLock lock(mu_);
    for (auto& [id, a] : active_) actives.push_back(a);
  }
  std::vector<store::Heartbeat> beats;
  for (auto& a : actives) {
    store::Heartbeat b;
    b.job_id = a->job_id;
    {
      base::MutexLock lock(a->mu);
      b.progress = a->progress.fraction;
      b.stage = a->progress.stage;
      b.steps_per_s = a->progress.steps_per_s;
      if (a->progress.eta_s > 0) b.eta_s = a->progress.eta_s;
    }
    std::error_code ec;
    if (fs::exists(a->checkpoint_path, ec)) b.checkpoint = a->checkpoint_path;
    beats.push_back(std::move(b));
  }
  return beats;
}

void WorkerPool::HeartbeatMain() {
  for (;;) {
    {
      base::MutexLock lock(mu_);
      const auto until = Deadline(options_.heartbeat_seconds);
      while (!beat_now_ && !beat_stop_) {
        if (beat_cv_.WaitUntil(mu_, until) == std::cv_status::timeout) break;
      }
      beat_now_ = false;
      if (beat_stop_) return;
    }
    auto renewal = store_.RenewLeases(options_.owner, options_.lease_seconds, CollectBeats());
    if (!renewal.ok()) {
      Log("renewing leases: " + renewal.status().ToString());
    } else {
      base::MutexLock lock(mu_);
      for (std::int64_t id : renewal->cancel_requested) {
        auto it = active_.find(id);
        if (it != active_.end()) it->second->Stop(StopReason::kCancelRequested);
      }
      for (std::int64_t id : renewal->lost) {
        auto it = active_.find(id);
        if (it != active_.end()) it->second->Stop(StopReason::kLeaseLost);
      }
    }
    if (options_.workers == 0 && fits_due_.exchange(false)) FitCompleteGroups();
    auto expired = store_.ReclaimExpired();
    if (!expired.ok()) {
      Log("reclaiming expired leases: " + expired.status().ToString());
    } else if (*expired > 0) {
      Log("reclaimed " + std::to_string(*expired) + " jobs with expired leases");
      base::MutexLock lock(mu_);
      ++generation_;
      work_cv_.NotifyAll();
    }
  }
}

double WorkerPool::WorkerCpuSeconds() const {
  double total = finished_worker_cpu_s_;
  for (const auto& clock : worker_clocks_) {
    timespec ts{};
    if (clock && clock_gettime(*clock, &ts) == 0) {
      total += static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
    }
  }
  return total;
}

PoolMetrics WorkerPool::Metrics() const {
  PoolMetrics m;
  std::vector<std::shared_ptr<Active>> actives;
  {
    base::MutexLock lock(mu_);
    m.workers = options_.workers;
    m.busy = static_cast<int>(active_.size());
    m.worker_cpu_s = WorkerCpuSeconds();
    for (auto& [id, a] : active_) actives.push_back(a);
    m.no_space = no_space_;
  }
  for (auto& a : actives) {
    base::MutexLock lock(a->mu);
    m.steps_per_s += a->progress.steps_per_s;
  }
  rusage usage{};
  if (getrusage(RUSAGE_SELF, &usage) == 0) {
    m.process_cpu_s = static_cast<double>(usage.ru_utime.tv_sec + usage.ru_stime.tv_sec) +
                      1e-6 * static_cast<double>(usage.ru_utime.tv_usec + usage.ru_stime.tv_usec);
  }
  m.scheduler_cpu_s = std::max(0.0, m.process_cpu_s - m.worker_cpu_s);
  m.jobs_done = jobs_done_.load();
  m.attempts_failed = attempts_failed_.load();
  m.jobs_cancelled = jobs_cancelled_.load();
  m.jobs_released = jobs_released_.load();
  m.attempts_resource_exhausted = attempts_resource_exhausted_.load();
  return m;
}

NoSpaceFailures WorkerPool::NoSpace() const {
  base::MutexLock lock(mu_);
  return no_space_;
}

}  // namespace gs::pool
