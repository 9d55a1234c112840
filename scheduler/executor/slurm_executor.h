// The Slurm executor: the daemon's jobs run in pilots — Slurm jobs running `grainsweep worker`,
// which claim jobs over HTTP until none is left — and this module keeps the pilots matched to
// the work. The daemon remains the only process that opens the database.
//
// One thread, one cycle at an adaptive interval (min_poll after a change or Notify(), doubling
// to max_poll while nothing changes):
// 1. One `squeue` for all of this daemon's pilots (named gs-<tag>-c<campaign>). An answer that
//    fails or times out means "unknown": the cycle does nothing else.
// 2. Give back at once every running job whose pilot (its owner "slurm:<id>:...") is not
//    running any more — gone from the queue, ended, or pending again after a requeue or a
//    preemption — with the reason Slurm gives (sacct, where accounting exists: time limit,
//    node failure, out of memory, cancelled) as the job's event. The job continues from its
//    checkpoint in another pilot; an interruption is not a failed attempt.
// 3. scancel the pilots that serve nothing: those of a campaign with no pending or running job
//    left, and the queued ones of a cancelled campaign (its running pilots stop their jobs at a
//    checkpoint first, told by their heartbeat).
// 4. Submit pilots where a campaign has more runnable and running jobs than pilots, within
//    max_jobs pilots in all, as one array (with a %k throttle) per campaign and cycle, running
//    the campaign's batch script (<log_dir>/gs-<tag>-c<campaign>.sh, written at each submission).
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "base/status.h"
#include "base/thread_annotations.h"
#include "slurm/slurm.h"
#include "store/store.h"

namespace gs::executor {

struct SlurmExecutorOptions {
  slurm::SlurmOptions slurm;
  std::string daemon_tag;                // names this daemon's pilots: stable across restarts
  std::vector<std::string> worker_argv;  // the worker's command line; "--campaign ID" is added
  std::chrono::milliseconds min_poll{2000};
  std::chrono::milliseconds max_poll{30000};
  std::function<void(const std::string&)> log;  // one line per action; stderr if unset
};

struct PilotCounts {
  int pending = 0, running = 0;
};

struct ExecutorSnapshot {
  bool queue_known = false;                                   // the last squeue answered
  std::map<std::int64_t, PilotCounts> pilots;                 // by campaign
  std::int64_t submitted = 0, cancelled = 0, given_back = 0;  // since start
  // What failed in the last cycle (squeue, sbatch or scancel, named in the message); "" when
  // the last cycle went through.
  std::string last_error;
  std::string pilot_script;  // the batch script of the last submission; "" before the first
};

// The snapshot as GET /api/health's "executor": {"kind": "slurm", "queue_known", "pilots":
// {"pending", "running"}, "campaigns": [{"campaign_id", "pending", "running"}], "submitted",
// "cancelled", "given_back", "last_error": text or null, "pilot_script": path or null}.
nlohmann::json SnapshotJson(const ExecutorSnapshot& snapshot);

// A tag for the pilots of the daemon whose database is `db_path`: the same after a restart,
// different for two daemons on one cluster account.
std::string DaemonTag(const std::string& db_path);

class SlurmExecutor {
 public:
  SlurmExecutor(store::Store& store, SlurmExecutorOptions options);
  ~SlurmExecutor();  // Stop()
  SlurmExecutor(const SlurmExecutor&) = delete;
  SlurmExecutor& operator=(const SlurmExecutor&) = delete;

  // Checks the options, runs one cycle (reconciling with what an earlier daemon left), starts
  // the thread. A cluster that does not answer is not an error here: it is retried.
  base::Status Start();
  // Something changed in the store (a submission, a cancel, a job ended): cycle soon.
  void Notify();
  void Stop();
  // scancel every pilot of this daemon (`run` at its end: no daemon will be left to report to).
  // Their running jobs checkpoint and are given back while the daemon still answers.
  base::Status CancelPilots();
  ExecutorSnapshot Snapshot() const;

  // One cycle, on the caller's thread (the thread calls it; tests may too). True when it acted.
  bool Cycle();

 private:
  void Main();
  void Log(const std::string& line) const;
  std::string VanishedReason(const std::string& slurm_job, bool pending_again);

  store::Store& store_;
  SlurmExecutorOptions options_;
  slurm::SlurmClient client_;
  bool accounting_off_ = false;

  mutable base::Mutex mu_;
  base::CondVar cv_;
  bool stop_ GS_GUARDED_BY(mu_) = false;
  bool poke_ GS_GUARDED_BY(mu_) = false;
  std::thread thread_;  // started by Start() under mu_, joined by Stop()
  ExecutorSnapshot snapshot_ GS_GUARDED_BY(mu_);
};

}  // namespace gs::executor
