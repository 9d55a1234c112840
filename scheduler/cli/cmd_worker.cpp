// grainsweep worker: a process that runs a daemon's jobs where the daemon is not — a Slurm
// pilot on a cluster node. It claims a job over HTTP (api/worker_client.h), runs it with the
// same runner as the daemon's threads (checkpoints and outputs in the shared data directory),
// heartbeats its progress, reports the outcome, and claims the next, until nothing is left to
// claim for --idle-exit seconds.
//
// --loops K runs K such loops in one process (a pilot of K CPUs), each claiming its own jobs
// under the pilot's worker id; --loops-from-slurm takes K from the allocation (SLURM_CPUS_ON_NODE,
// else SLURM_JOB_CPUS_PER_NODE: a pilot of whole nodes). The process exits when every loop has.
//
// Signals: SIGUSR1 (Slurm's warning before the time limit, --signal=B:USR1@T), SIGTERM
// (scancel, a requeue), SIGINT and SIGHUP: the running job writes a checkpoint, is given back
// to the daemon, and the worker exits 0.
// The daemon out of reach (or refusing the token): the job keeps computing; every call is
// retried with backoff for --retry-for seconds, then the worker exits 3, its checkpoint kept.
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "api/server.h"
#include "api/worker_client.h"
#include "base/thread_annotations.h"
#include "cli/commands.h"
#include "cli/shared.h"
#include "pool/pool.h"
#include "pool/remote.h"
#include "spec/spec.h"

namespace gs::cli {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

std::atomic<int> g_signal{0};

void OnWorkerSignal(int sig) {
  g_signal.store(sig);
}

void InstallWorkerSignals() {
  g_signal.store(0);
  struct sigaction sa {};
  sa.sa_handler = OnWorkerSignal;
  sigemptyset(&sa.sa_mask);
  for (int sig : {SIGUSR1, SIGTERM, SIGINT, SIGHUP}) sigaction(sig, &sa, nullptr);
  std::signal(SIGPIPE, SIG_IGN);
}

std::string SignalReason(int sig) {
  switch (sig) {
    case SIGUSR1:
      return "the worker's Slurm job is near its time limit (SIGUSR1); resumes from its "
             "checkpoint";
    case SIGTERM:
      return "the worker was stopped (SIGTERM: scancel, a requeue or a shutdown); resumes "
             "from its checkpoint";
    default:
      return "the worker was interrupted (signal " + std::to_string(sig) +
             "); resumes from its checkpoint";
  }
}

struct WorkerOptions {
  std::string server;
  std::string token_file;
  std::string data;
  std::optional<std::int64_t> campaign;
  double idle_exit_seconds = 30;
  double retry_for_seconds = 300;
  double heartbeat_seconds = 2;
  double checkpoint_seconds = CheckpointPolicy{}.every_seconds;
  int max_jobs = 0;
  int loops = 1;
  bool loops_from_slurm = false;
};

// The CPUs of this Slurm allocation on this node, as Slurm's environment states them; 0 when it
// states none. SLURM_JOB_CPUS_PER_NODE reads "8" or "8(x2)" or "8,4": the first count is ours.
int AllocatedCpus() {
  for (const char* name : {"SLURM_CPUS_ON_NODE", "SLURM_JOB_CPUS_PER_NODE"}) {
    const char* v = std::getenv(name);
    if (v == nullptr) continue;
    const int n = std::atoi(v);
    if (n > 0) return n;
  }
  return 0;
}

void Say(const std::string& worker, const std::string& text) {
  std::cerr << "grainsweep worker " << worker << ": " << text << std::endl;
}

// Runs `call` until it succeeds, the daemon says something other than "try later", the
// deadline passes or (with `stop_on_signal`) a signal arrives. Waits 0.5 s, doubling to 10 s.
template <class Call>
auto WithRetry(const WorkerOptions& o, const std::string& worker, const char* what, Call call,
               bool stop_on_signal) -> decltype(call()) {
  const auto until = Clock::now() + std::chrono::duration<double>(o.retry_for_seconds);
  double wait = 0.5;
  bool said = false;
  for (;;) {
    auto r = call();
    const bool retry = !r.ok() && (r.status().code() == base::StatusCode::kIOError ||
                                   r.status().code() == base::StatusCode::kFailedPrecondition);
    if (!retry) {
      if (said) Say(worker, std::string(what) + ": the daemon answers again");
      return r;
    }
    if (Clock::now() >= until || (stop_on_signal && g_signal.load() != 0)) return r;
    if (!said) {
      Say(worker, std::string(what) + ": " + r.status().message() + "; retrying for up to " +
                      std::to_string(static_cast<int>(o.retry_for_seconds)) + " s");
      said = true;
    }
    std::this_thread::sleep_for(std::chrono::duration<double>(wait));
    wait = std::min(10.0, wait * 2);
  }
}

// One job run: the runner on this thread, heartbeats on another.
class JobRun {
 public:
  JobRun(const WorkerOptions& o, api::WorkerClient& beats, const api::ClaimedJob& job)
      : o_(o), beats_(beats), job_(job) {}

  // The report to send; nullopt when the lease was lost (another owner has the job).
  std::optional<pool::RemoteReport> Run(const pool::JobRunner& runner, api::WorkerClient& calls) {
    const JobPaths paths = pool::PathsOf(o_.data, job_.key);
    checkpoint_ = (fs::path(paths.job_dir) / "checkpoint").string();
    std::thread beat([this] { BeatMain(); });
    RunControl control;
    control.cancel = &cancel_;
    control.resume = true;
    control.progress = [this](const JobProgress& p) {
      base::MutexLock lock(mu_);
      progress_ = p;
    };
    control.notice = [this, &calls](const std::string& text) {
      Say(calls.worker_id(), "job " + std::to_string(job_.id) + ": " + text);
      base::Status s = calls.Notice(job_, text);
      if (!s.ok()) Say(calls.worker_id(), "recording a notice: " + s.message());
    };
    CheckpointPolicy policy;
    policy.every_seconds = o_.checkpoint_seconds;
    pool::RunResult run =
        pool::RunStoredJob(runner, job_.kind == "prep", job_.params_json, paths, policy, control);
    const base::Status& status = run.status;
    const std::optional<JobOutput>& output = run.output;
    {
      base::MutexLock lock(mu_);
      done_ = true;
    }
    cv_.NotifyAll();
    beat.join();

    if (lost_.load()) return std::nullopt;
    pool::RemoteReport report;
    using Kind = pool::RemoteReport::Kind;
    if (status.ok()) {
      report.kind = Kind::kDone;
      if (output) {
        report.result = output->result;
        for (const OutputFile& f : output->files) {
          const fs::path rel = fs::path(f.path).lexically_relative(o_.data);
          report.files.push_back(
              {f.name, rel.string(), f.sha256, static_cast<std::int64_t>(f.bytes)});
        }
      }
    } else if (status.code() == base::StatusCode::kAborted && cancelled_.load()) {
      report.kind = Kind::kCancelled;
    } else if (status.code() == base::StatusCode::kAborted && g_signal.load() != 0) {
      report.kind = Kind::kReleased;
      report.reason = SignalReason(g_signal.load());
    } else {
      report.kind = Kind::kFailed;
      report.code = status.code();
      report.reason = status.message();
    }
    return report;
  }

 private:
  void Stop() { cancel_.store(true); }

  void BeatMain() {
    auto next = Clock::now();
    for (;;) {
      {
        base::MutexLock lock(mu_);
        // Wakes at the cadence, and at once for a signal (checked every 100 ms).
        while (!done_ && Clock::now() < next) {
          cv_.WaitFor(mu_, std::chrono::milliseconds(100));
          if (g_signal.load() != 0) Stop();
        }
        if (done_) return;
      }
      next = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                std::chrono::duration<double>(o_.heartbeat_seconds));
      store::Heartbeat b;
      b.job_id = job_.id;
      {
        base::MutexLock lock(mu_);
        b.progress = progress_.fraction;
        b.stage = progress_.stage;
        b.steps_per_s = progress_.steps_per_s;
        if (progress_.eta_s > 0) b.eta_s = progress_.eta_s;
      }
      std::error_code ec;
      if (fs::exists(checkpoint_, ec)) b.checkpoint = checkpoint_;
      // One try per beat: the job computes on while the daemon is away, and the next beat
      // tries again.
      auto renewal = beats_.Beat({{b, job_.lease}});
      if (!renewal.ok()) {
        if (!beat_failing_) Say(beats_.worker_id(), "heartbeat: " + renewal.status().message());
        beat_failing_ = true;
        continue;
      }
      if (beat_failing_) Say(beats_.worker_id(), "heartbeat: the daemon answers again");
      beat_failing_ = false;
      for (std::int64_t id : renewal->cancel_requested) {
        if (id == job_.id) {
          cancelled_.store(true);
          Stop();
        }
      }
      for (std::int64_t id : renewal->lost) {
        if (id == job_.id) {
          lost_.store(true);
          Stop();
        }
      }
    }
  }

  const WorkerOptions& o_;
  api::WorkerClient& beats_;
  api::ClaimedJob job_;
  std::string checkpoint_;
  std::atomic<bool> cancel_{false}, cancelled_{false}, lost_{false};
  bool beat_failing_ = false;
  base::Mutex mu_;
  base::CondVar cv_;
  bool done_ GS_GUARDED_BY(mu_) = false;
  JobProgress progress_ GS_GUARDED_BY(mu_);
};

// One loop: claims, runs and reports jobs until nothing is left to claim for --idle-exit
// seconds, a signal, or --max-jobs (counted over all loops in `jobs_done`). Its exit status.
int WorkLoop(const WorkerOptions& o, const pool::JobRunner& runner, const std::string& id,
             const std::string& token, std::atomic<int>& jobs_done) {
  api::WorkerClient calls(o.server, token, id);
  api::WorkerClient beats(o.server, token, id);
  int jobs = 0;
  auto idle_since = Clock::now();
  while (g_signal.load() == 0) {
    if (o.max_jobs > 0 && jobs_done.load() >= o.max_jobs) break;
    auto claimed = WithRetry(
        o, id, "claiming a job", [&] { return calls.Claim(o.campaign); }, true);
    if (!claimed.ok() && claimed.status().code() == base::StatusCode::kCorruption) {
      // A claim the worker cannot trust (a key that is no key): nothing of it is run or written.
      Say(id, "claiming a job: " + claimed.status().message());
      return 2;
    }
    if (!claimed.ok()) {
      if (g_signal.load() != 0) break;
      Say(id, "claiming a job: " + claimed.status().message() +
                  (calls.last_unauthorized() ? " (check --token-file)" : ""));
      return 3;
    }
    if (!claimed->has_value()) {
      if (Clock::now() - idle_since > std::chrono::duration<double>(o.idle_exit_seconds)) {
        Say(id, "nothing to claim for " + std::to_string(static_cast<int>(o.idle_exit_seconds)) +
                    " s; exiting after " + std::to_string(jobs) + " job(s)");
        return 0;
      }
      for (int i = 0; i < 10 && g_signal.load() == 0; ++i) {
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
      }
      continue;
    }
    const api::ClaimedJob job = **claimed;
    Say(id, "running " + job.kind + " job " + std::to_string(job.id) + " (attempt " +
                std::to_string(job.attempts) + ")");
    JobRun run(o, beats, job);
    auto report = run.Run(runner, calls);
    ++jobs;
    ++jobs_done;
    idle_since = Clock::now();
    if (!report) {
      Say(id, "job " + std::to_string(job.id) + ": lease lost to another owner; outcome dropped");
      continue;
    }
    // The report is retried even after a signal: giving the job back is what the signal asks.
    auto recorded = WithRetry(
        o, id, "reporting", [&] { return calls.Finish(job, *report); }, false);
    if (!recorded.ok()) {
      Say(id, "job " + std::to_string(job.id) +
                  ": the report was not taken: " + recorded.status().message());
      if (recorded.status().code() == base::StatusCode::kIOError ||
          recorded.status().code() == base::StatusCode::kFailedPrecondition) {
        return 3;
      }
      if (report->kind == pool::RemoteReport::Kind::kDone &&
          recorded.status().code() == base::StatusCode::kInvalidArgument) {
        // The daemon refused the files or the result: the attempt failed, with its reason,
        // rather than the job staying "running" until its lease expires.
        pool::RemoteReport failed;
        failed.kind = pool::RemoteReport::Kind::kFailed;
        failed.code = base::StatusCode::kCorruption;
        failed.reason =
            "the daemon refused the finished job's report: " + recorded.status().message();
        auto told = WithRetry(
            o, id, "reporting", [&] { return calls.Finish(job, failed); }, false);
        Say(id, "job " + std::to_string(job.id) + ": " +
                    (told.ok() ? *told : "not recorded: " + told.status().message()));
      }
      continue;
    }
    Say(id, "job " + std::to_string(job.id) + ": " + *recorded);
  }
  return 0;
}

int Worker(const WorkerOptions& o, const Hooks& hooks) {
  std::string token;
  if (!o.token_file.empty()) {
    auto read = api::ReadTokenFile(o.token_file);
    if (!read.ok()) {
      std::cerr << "grainsweep worker: " << read.status().message() << "\n";
      return 2;
    }
    token = *read;
  }
  if (o.server.rfind("http://", 0) != 0) {
    std::cerr << "grainsweep worker: --server: \"" << o.server
              << "\" is not a URL; write it as http://host:port\n";
    return 2;
  }
  InstallWorkerSignals();
  const std::string id = pool::MakeWorkerId();
  const pool::JobRunner runner = hooks.runner();
  int loops = o.loops;
  if (o.loops_from_slurm) {
    loops = AllocatedCpus();
    if (loops <= 0) {
      Say(id, "--loops-from-slurm: Slurm's environment states no CPUs; running 1 loop");
      loops = 1;
    }
  }
  Say(id, "serving " + o.server + (o.campaign ? ", campaign " + std::to_string(*o.campaign) : "") +
              ", data " + o.data + ", " + std::to_string(loops) + " loop(s)");
  std::atomic<int> jobs_done{0};
  std::vector<int> status(static_cast<std::size_t>(loops), 0);
  std::vector<std::thread> threads;
  for (int k = 1; k < loops; ++k) {
    threads.emplace_back([&, k] {
      status[static_cast<std::size_t>(k)] = WorkLoop(o, runner, id, token, jobs_done);
    });
  }
  status[0] = WorkLoop(o, runner, id, token, jobs_done);
  for (std::thread& t : threads) t.join();
  if (g_signal.load() != 0) Say(id, "stopping on signal " + std::to_string(g_signal.load()));
  // A refusal to trust the daemon (2) outranks losing it (3).
  int worst = 0;
  for (int s : status) {
    if (s == 2 || (s == 3 && worst == 0)) worst = s;
  }
  return worst;
}
}  // namespace

void AddWorkerCommand(CLI::App& app, int& exit_code, const Hooks& hooks) {
  auto o = std::make_shared<WorkerOptions>();
  CLI::App* cmd = app.add_subcommand(
      "worker", "run a daemon's jobs in this process over HTTP (a Slurm pilot on a node)");
  cmd->add_option("--server", o->server, "URL of the grainsweep serve (http://host:port)")
      ->required();
  cmd->add_option("--token-file", o->token_file, "file holding the server's bearer token");
  cmd->add_option("--data", o->data, "the data directory the daemon uses (shared filesystem)")
      ->required();
  cmd->add_option("--campaign", o->campaign, "only this campaign's jobs");
  cmd->add_option("--idle-exit", o->idle_exit_seconds,
                  "exit after this many seconds with nothing to claim")
      ->check(RealIn(0, 86400))
      ->capture_default_str();
  cmd->add_option("--retry-for", o->retry_for_seconds,
                  "seconds to keep retrying an unreachable or refusing daemon")
      ->check(RealIn(0, 604800))
      ->capture_default_str();
  cmd->add_option("--heartbeat", o->heartbeat_seconds, "seconds between heartbeats")
      ->check(RealIn(0.05, 3600))
      ->capture_default_str();
  cmd->add_option("--max-jobs", o->max_jobs, "exit after this many jobs (0: no limit)")
      ->check(IntegerIn(0, 1000000000));
  cmd->add_option("--loops", o->loops, "worker loops in this process, each claiming jobs")
      ->check(IntegerIn(1, 4096))
      ->capture_default_str();
  cmd->add_flag("--loops-from-slurm", o->loops_from_slurm,
                "as many loops as this Slurm allocation has CPUs on this node");
  cmd->add_option("--checkpoint-seconds", o->checkpoint_seconds,
                  "seconds of wall clock between a job's checkpoints: a node failure loses at "
                  "most this much of the running job")
      ->check(PositiveReal())
      ->capture_default_str();
  cmd->callback([o, &exit_code, hooks] { exit_code = Worker(*o, hooks); });
}

}  // namespace gs::cli
