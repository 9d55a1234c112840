// The executor flags of `grainsweep serve` and what is checked before it starts: where jobs
// run (`--executor threads|slurm`), the Slurm options of the pilots, the address a cluster's
// nodes reach the daemon at, and the start-up checks of the files a cluster shares.
#pragma once

#include <CLI/CLI.hpp>
#include <atomic>
#include <memory>
#include <string>

#include "api/server.h"
#include "base/status.h"
#include "executor/slurm_executor.h"
#include "pool/pool.h"
#include "pool/remote.h"
#include "store/store.h"

namespace gs::cli {

struct ExecutorFlags {
  std::string executor = "threads";  // or "slurm"
  std::string partition, account, time_limit, extra, log_dir;
  std::string mem, qos, constraint, gres;  // sbatch --mem, --qos, --constraint, --gres
  std::string setup;  // a file of shell lines each pilot runs before the worker ("" = none)
  std::string worker_command;  // the program a pilot runs as the worker; "" = this binary
  int max_jobs = 16;
  int cpus_per_pilot = 1;  // --cpus-per-task, and the worker loops of a pilot
  bool exclusive = false;  // whole nodes, a loop per CPU of the allocation
  double call_in_bound_seconds = 60;
  std::string advertise;  // the URL workers use; "" = from --bind and --port
  double warn_before_end_seconds = 120;
  double worker_idle_exit_seconds = 30;
};

void AddExecutorOptions(CLI::App* cmd, ExecutorFlags& flags);

// Whether --bind `bind` listens on loopback only: "localhost", 127.0.0.0/8, ::1. Any other
// address (0.0.0.0, ::, a host name) is reachable from elsewhere.
bool IsLoopback(const std::string& bind);

// A non-loopback --bind without a token: the API would take jobs and results from anyone who
// can reach the port. kInvalidArgument naming --bind and --token-file.
base::Status CheckExposure(const std::string& bind, bool has_token);

// A warning (empty when none) when `path` lies on a network file system (NFS, Lustre, GPFS,
// CIFS, ...), where SQLite's locking is unreliable.
std::string NetworkFileSystemWarning(const std::string& path);
// The same for a path whose file system has statfs type `f_type` (the part a test can reach
// without a network mount).
std::string NetworkFileSystemWarning(const std::string& path, unsigned long f_type);

// The data directory exists (created if needed) and can be written: a file is created, synced
// and removed there. Names the directory and the reason.
base::Status CheckDataDir(const std::string& dir);

struct ExecutorContext {
  std::string db, data, token_file, bind;
  int port = 0;
  double checkpoint_seconds = 0;
};

// The URL the pilots are told to reach the daemon at: --advertise, else http://HOST:PORT with
// this host's name for a wildcard --bind (0.0.0.0, ::) and the --bind address otherwise. What
// `run` and `serve` print.
std::string AdvertisedUrl(const ExecutorFlags& flags, const ExecutorContext& ctx);

// The advertised URL is http://host:port and its host resolves here (getaddrinfo); names
// --advertise and the resolver's words.
base::Status CheckAdvertisedUrl(const std::string& url);

// The Slurm executor of a daemon whose API listens on `ctx.port`; the worker it submits is
// this binary (/proc/self/exe).
base::Result<std::unique_ptr<executor::SlurmExecutor>> MakeSlurmExecutor(
    store::Store& store, const ExecutorFlags& flags, const ExecutorContext& ctx);

// What `serve` (always) and `run --executor slurm` put beside their pool: the API server with
// the worker routes, and the Slurm executor when asked for. Stop order: StopExecutor(), then
// the pool's Shutdown(), then Stop() — pilots keep computing while the daemon is away.
class DaemonApi {
 public:
  DaemonApi(store::Store& store, pool::WorkerPool& pool, pool::Fitter fitter, std::string data);
  ~DaemonApi();
  DaemonApi(const DaemonApi&) = delete;
  DaemonApi& operator=(const DaemonApi&) = delete;

  // Starts the API server with `options` (remote and notify filled in here), then, with
  // `slurm`, the executor whose pilots reach this server; `ctx.port` is taken from the server.
  base::Status Start(api::ApiOptions options, const ExecutorFlags* slurm, ExecutorContext ctx);
  int port() const;
  void StopExecutor();
  // StopExecutor(), then scancel of every pilot, waiting up to `grace_seconds` for the jobs
  // they run to be given back.
  void CancelPilots(double grace_seconds);
  void Stop();

 private:
  void Notify();

  store::Store& store_;
  pool::WorkerPool& pool_;
  pool::RemoteWorkers remote_;
  std::unique_ptr<api::ApiServer> server_;
  std::unique_ptr<executor::SlurmExecutor> executor_;
  std::atomic<executor::SlurmExecutor*> live_executor_{nullptr};
};

}  // namespace gs::cli
