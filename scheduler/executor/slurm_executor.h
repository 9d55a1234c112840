// The Slurm executor: the daemon's jobs run in pilots — Slurm jobs running `grainsweep worker`,
// which claim jobs over HTTP until none is left — and this module keeps the pilots matched to
// the work. The daemon remains the only process that opens the database.
//
// One thread, one cycle at an adaptive interval (min_poll after a change or Notify(), doubling
// to max_poll while nothing changes). A cycle observes — one `squeue` for all of this daemon's
// pilots (named gs-<tag>-c<campaign>), the pilots' last call-ins (CalledIn(), fed by the worker
// routes), the store's running jobs and runnable work — then decides what to do with the pure
// function of executor/slurm_cycle.h (its rules are stated there), and carries it out:
// * A give-back names Slurm's reason (sacct, where accounting exists: time limit, node failure,
//   out of memory, cancelled) as the job's event. The job continues from its checkpoint in
//   another pilot; an interruption is not a failed attempt.
// * The scancels of one cycle go in one call, each pilot once in the daemon's life.
// * Submissions are one array (with a %k throttle) per campaign and cycle, running the
//   campaign's batch script (<log_dir>/gs-<tag>-c<campaign>.sh, written at each submission).
// An squeue that fails or times out means "unknown": the cycle does nothing else.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "base/status.h"
#include "base/thread_annotations.h"
#include "executor/slurm_cycle.h"
#include "slurm/slurm.h"
#include "store/store.h"

namespace gs::executor {

struct SlurmExecutorOptions {
  slurm::SlurmOptions slurm;
  std::string daemon_tag;                // names this daemon's pilots: stable across restarts
  std::vector<std::string> worker_argv;  // the worker's command line; "--campaign ID" is added
  int loops_per_pilot = 1;               // worker loops a pilot runs (--slurm-cpus-per-pilot)
  double call_in_bound_s = 60;           // a running pilot silent this long is a launch failure
  std::chrono::milliseconds min_poll{2000};
  std::chrono::milliseconds max_poll{30000};
  std::function<void(const std::string&)> log;  // one line per action; stderr if unset
};

struct PilotCounts {
  int pending = 0, running = 0;
};

// Pilots by Slurm's side and the daemon's (slurm_cycle.h), as "slurm/daemon" → count
// ("running/working": 3).
using PilotStates = std::map<std::string, int>;

struct ExecutorSnapshot {
  bool queue_known = false;                                   // the last squeue answered
  std::map<std::int64_t, PilotCounts> pilots;                 // by campaign
  PilotStates states;                                         // all campaigns
  std::int64_t submitted = 0, cancelled = 0, given_back = 0;  // pilots, pilots, jobs; since start
  std::int64_t launch_failures = 0;                           // pilots, since start
  std::map<std::string, std::int64_t>
      failed_calls;  // by command (sbatch, squeue, ...), since start
  // What failed in the last cycle (squeue, sbatch or scancel, named in the message); "" when
  // the last cycle went through.
  std::string last_error;
  std::string pilot_script;  // the batch script of the last submission; "" before the first
};

// The snapshot as GET /api/health's "executor": {"kind": "slurm", "queue_known", "pilots":
// {"pending", "running"}, "pilot_states": {"slurm/daemon": count}, "campaigns": [{"campaign_id",
// "pending", "running"}], "submitted", "cancelled", "given_back", "launch_failures",
// "failed_calls": {"squeue": n, ...}, "last_error": text or null, "pilot_script": path or null}.
nlohmann::json SnapshotJson(const ExecutorSnapshot& snapshot);

// A tag for the pilots of the daemon whose database is `db_path`: the same after a restart,
// different for two daemons on one cluster account.
std::string DaemonTag(const std::string& db_path);

class SlurmExecutor {
 public:
  // `client` runs the Slurm commands; nullptr: the real ones (slurm::CommandSlurmClient).
  SlurmExecutor(store::Store& store, SlurmExecutorOptions options,
                std::unique_ptr<slurm::SlurmClient> client = nullptr);
  ~SlurmExecutor();  // Stop()
  SlurmExecutor(const SlurmExecutor&) = delete;
  SlurmExecutor& operator=(const SlurmExecutor&) = delete;

  // Checks the options, asks Slurm whether it would take a pilot (sbatch --test-only: a refusal
  // is kInvalidArgument naming our flag and Slurm's words; no sbatch is kNotFound: both exit 2),
  // runs one cycle (reconciling with what an earlier daemon left), starts the thread. A cluster
  // that does not answer is not an error here: it is retried.
  base::Status Start();
  // A worker called in (claim, heartbeat, finish, notice): `worker` is its id (pool/remote.h),
  // which names its Slurm job. Ids outside Slurm are ignored.
  void CalledIn(const std::string& worker);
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
  double Now() const;
  void CallFailed(const std::string& command);
  base::Result<Observed> Observe(const std::vector<slurm::QueueEntry>& queue);
  std::string VanishedReason(const std::string& slurm_job, bool pending_again);
  std::int64_t GiveBack(const Action& a);
  int CancelAll(const std::vector<Action>& cancels, std::string& cycle_error);
  int SubmitPilots(const Action& a, std::string& cycle_error, std::string& script);

  store::Store& store_;
  SlurmExecutorOptions options_;
  std::unique_ptr<slurm::SlurmClient> client_;
  bool accounting_off_ = false;
  const std::chrono::steady_clock::time_point epoch_ = std::chrono::steady_clock::now();
  double watching_since_s_ = 0;
  std::set<std::string> cancelled_pilots_;  // by the cycle's thread only

  mutable base::Mutex mu_;
  base::CondVar cv_;
  bool stop_ GS_GUARDED_BY(mu_) = false;
  bool poke_ GS_GUARDED_BY(mu_) = false;
  std::thread thread_;  // started by Start() under mu_, joined by Stop()
  ExecutorSnapshot snapshot_ GS_GUARDED_BY(mu_);
  std::map<std::string, double> last_call_in_ GS_GUARDED_BY(mu_);  // by Slurm job id
};

}  // namespace gs::executor
