// The worker pool: N threads that take runnable jobs from the store, run them through a
// JobRunner with checkpoints, and record the outcome.
//
// Order: preparations first, then shear jobs whose preparation is done, by ascending id (the
// store's ClaimNext). Each running job holds a lease (lease_seconds) that a heartbeat thread
// renews every heartbeat_seconds, writing the job's progress; the same thread reclaims jobs
// whose lease expired and passes on cancellations requested in the store (CancelCampaign) to
// the runner's cancel flag, so a cancelled job stops at its next checkpoint.
//
// Outcomes: ok -> done with the digests of the files the runner left (shear results checked for
// finite moduli, then the fit of each group that just completed is computed and stored); the
// runner's notices become job events (to_state "notice") and log lines; a non-ok Status, an
// exception or a non-finite modulus -> a failed attempt, retried until the job's max_attempts;
// kAborted after a cancellation -> cancelled; kAborted at Shutdown() -> pending again without
// counting the attempt, to be continued from its checkpoint by the next pool on this database.
//
// At Start(), running jobs of dead owners (same host, process gone) are reclaimed at once.
// Owner ids are hostname:pid:start-time (the process start time from /proc).
#pragma once

#include <atomic>
#include <cstdint>
#include <ctime>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "base/status.h"
#include "base/thread_annotations.h"
#include "pool/fits.h"
#include "pool/job_runner.h"
#include "store/store.h"

namespace gs::pool {

// Where the pool's and the Slurm executor's lines go: to `log` when it is set, else to stderr as
// "grainsweep: " + stderr_prefix + line.
using LogSink = std::function<void(const std::string&)>;
void WriteLogLine(const LogSink& log, const char* stderr_prefix, const std::string& line);

struct PoolOptions {
  // Worker threads; negative: std::thread::hardware_concurrency(). 0: none — the heartbeat
  // thread still reclaims expired leases and fits complete groups (jobs run by worker
  // processes, pool/remote.h).
  int workers = -1;
  std::string data_dir = "grainsweep-data";
  std::string owner;  // "": MakeOwnerId()
  double lease_seconds = 30;
  double heartbeat_seconds = 2;
  double idle_poll_seconds = 0.5;  // how often an idle worker looks for work
  CheckpointPolicy checkpoint;
  // Nice value of the worker threads: the engine yields the CPU to the store, the heartbeats
  // and the HTTP threads, so that status stays fast while every core computes.
  int worker_nice = 10;
  std::optional<std::int64_t> campaign;  // only this campaign's jobs (grainsweep run)
  LogSink log;                           // one line per event worth telling; stderr if unset
};

struct PoolMetrics {
  int workers = 0;
  int busy = 0;                // workers running a job now
  double worker_cpu_s = 0;     // CPU time of the worker threads so far
  double process_cpu_s = 0;    // CPU time of the whole process (getrusage)
  double scheduler_cpu_s = 0;  // process minus workers: store, heartbeat, HTTP, ...
  std::int64_t jobs_done = 0;  // by this pool
  std::int64_t attempts_failed = 0;
  std::int64_t jobs_cancelled = 0;
  std::int64_t jobs_released = 0;  // handed back at shutdown
  double steps_per_s = 0;          // sum over running jobs, as last reported
};

class WorkerPool {
 public:
  WorkerPool(store::Store& store, JobRunner runner, PoolOptions options, Fitter fitter = {});
  ~WorkerPool();  // Shutdown()
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  // Reclaims jobs of dead owners and expired leases, then starts the threads.
  base::Status Start();
  // Something changed in the store (a submission, a cancel, a resume): look for work now, and
  // store the final fit of groups that are complete without running anything (a campaign whose
  // jobs earlier campaigns did).
  void Notify();
  // Stops: running jobs are asked to checkpoint and stop, then handed back as pending.
  // Waits for every thread. Idempotent.
  void Shutdown();

  PoolMetrics Metrics() const;
  const std::string& owner() const { return options_.owner; }
  const std::string& data_dir() const { return options_.data_dir; }
  int workers() const { return options_.workers; }

 private:
  struct Active;
  void WorkerMain();
  void HeartbeatMain();
  void RunOne(const store::Job& job);
  void Finish(const store::Job& job, Active& active, base::Status status, const JobOutput* output);
  std::vector<store::Artifact> Artifacts(const JobOutput& output) const;
  void Wake();               // workers look for work now
  void FitCompleteGroups();  // by a worker, when fits_due_

  std::vector<store::Heartbeat> CollectBeats();
  void Log(const std::string& message) const;
  double WorkerCpuSeconds() const GS_REQUIRES(mu_);

  store::Store& store_;
  JobRunner runner_;
  PoolOptions options_;
  Fitter fitter_;

  mutable base::Mutex mu_;
  base::CondVar work_cv_;                            // workers wait here for work
  base::CondVar beat_cv_;                            // the heartbeat thread waits here
  std::uint64_t generation_ GS_GUARDED_BY(mu_) = 0;  // bumped by Notify()
  bool started_ GS_GUARDED_BY(mu_) = false;
  bool stopping_ GS_GUARDED_BY(mu_) = false;
  bool beat_now_ GS_GUARDED_BY(mu_) = false;
  bool beat_stop_ GS_GUARDED_BY(mu_) = false;  // set once the workers have ended
  base::Mutex shutdown_mu_;                    // serialises Shutdown() callers
  std::map<std::int64_t, std::shared_ptr<Active>> active_ GS_GUARDED_BY(mu_);
  std::vector<std::thread> threads_ GS_GUARDED_BY(mu_);
  // Started by Start() and joined by Shutdown(), each once (shutdown_mu_ serialises Shutdown).
  std::thread heartbeat_;
  // One per live worker thread.
  std::vector<std::optional<clockid_t>> worker_clocks_ GS_GUARDED_BY(mu_);
  double finished_worker_cpu_s_ GS_GUARDED_BY(mu_) = 0;  // of worker threads that have ended

  std::atomic<bool> fits_due_{false};
  std::atomic<std::int64_t> jobs_done_{0}, attempts_failed_{0}, jobs_cancelled_{0},
      jobs_released_{0};
};

// hostname:pid:start-time of this process.
std::string MakeOwnerId();
// The owner id of a worker process (`grainsweep worker`, pool/remote.h): inside a Slurm job
// "slurm:<job id>:<node>:<pid>:<start>" (an array task's id as JOBID_TASKID, as squeue -r
// prints it), elsewhere "worker:<host>:<pid>:<start>".
std::string MakeWorkerId();
// Where a worker id (or the lease owner "<worker id>#<tag>" of a job it holds) says it runs: its
// Slurm job id ("" outside Slurm) and its node; nullopt for any other owner.
struct WorkerPlace {
  std::string slurm_job;
  std::string node;
};
std::optional<WorkerPlace> PlaceOfWorker(const std::string& owner);
// True when `owner` names a process on this host that is not running any more. Owners on other
// hosts are never called dead here (their leases expire instead).
bool OwnerIsDead(const std::string& owner);

// Checks a shear result: storage_modulus and loss_modulus present and finite; fills the indexed
// columns from the keys of DESIGN.md §2.
base::Result<store::ResultColumns> CheckResult(const nlohmann::json& result);
// The row's stored result has the digest stored with it (schema 0007; a changed digit anywhere
// fails) and its indexed moduli are the numbers of that result (CheckResult of result_json):
// false for a row damaged in the database, which is then neither served, exported nor fitted.
bool ResultIsConsistent(const store::ResultRow& row);

}  // namespace gs::pool
