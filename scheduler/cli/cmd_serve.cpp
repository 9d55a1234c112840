// grainsweep serve: the workers and the HTTP API over one database, until a stop signal.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <iostream>
#include <string>
#include <thread>
#include <utility>

#include "api/http_server.h"
#include "api/server.h"
#include "cli/campaigns.h"
#include "cli/commands.h"
#include "cli/executor_options.h"
#include "cli/shared.h"
#include "plan/speed.h"
#include "pool/pool.h"
#include "store/store.h"

namespace gs::cli {
namespace {

using nlohmann::json;

struct ServeOptions {
  std::string db = kDefaultDb;
  std::string data = kDefaultData;
  int workers = -1;  // threads: cores; slurm: none
  std::string bind = "127.0.0.1";
  int port = 8321;
  std::string token_file;
  bool public_read = false;  // beyond loopback, GETs without the token
  int max_attempts = 3;
  int max_connections_per_client = http::Limits{}.max_connections_per_client;
  double checkpoint_seconds = CheckpointPolicy{}.every_seconds;
  ExecutorFlags executor;
};

// The socket of http::Listen until the API server takes it over.
struct ListenSocket {
  int fd = -1;
  ~ListenSocket() {
    if (fd >= 0) close(fd);
  }
  int Release() { return std::exchange(fd, -1); }
};

int Serve(const ServeOptions& o, const Hooks& hooks) {
  api::ApiOptions ao;
  if (!o.token_file.empty()) {
    auto token = api::ReadTokenFile(o.token_file);
    if (!token.ok()) return Report("serve", token.status());
    ao.token = *token;
  }
  if (base::Status s = CheckExposure(o.bind, !ao.token.empty()); !s.ok()) {
    return Report("serve", s);
  }
  const bool slurm = o.executor.executor == "slurm";
  // The port first: a serve that cannot listen leaves no database or data directory behind.
  auto listening = http::Listen(o.bind, o.port);
  if (!listening.ok()) return Report("serve", listening.status());
  ListenSocket listener{*listening};
  if (base::Status s = CheckDataDir(o.data); !s.ok()) return Report("serve", s);
  if (std::string warning = NetworkFileSystemWarning(o.db); !warning.empty()) {
    std::cerr << "grainsweep serve: warning: " << warning << std::endl;
  }
  auto opened = OpenCheckedStore(o.db);
  if (!opened.ok()) return Report("serve", opened.status());
  store::Store& store = **opened;
  InstallStopHandlers();
  pool::PoolOptions po;
  po.workers = o.workers >= 0 ? o.workers : (slurm ? 0 : -1);
  po.data_dir = o.data;
  po.checkpoint.every_seconds = o.checkpoint_seconds;
  RefitStaleFits(store);
  pool::WorkerPool workers(store, hooks.runner(), po, CampaignFitter());
  base::Status started = workers.Start();
  if (!started.ok()) return Report("serve", started);

  ao.bind = o.bind;
  ao.port = o.port;
  ao.reads_need_token = !IsLoopback(o.bind) && !o.public_read;
  ao.limits.max_connections_per_client = o.max_connections_per_client;
  ao.max_attempts = o.max_attempts;
  ao.fitter = CampaignFitter();
  ao.engine_speed = [data = o.data] { return plan::MeasuredSpeed(data); };
  ao.estimate_workers = workers.workers() > 0
                            ? workers.workers()
                            : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  ao.listen_fd = listener.Release();
  DaemonApi daemon(store, workers, CampaignFitter(), o.data);
  started = daemon.Start(ao, slurm ? &o.executor : nullptr,
                         {o.db, o.data, o.token_file, o.bind, 0, o.checkpoint_seconds});
  if (!started.ok()) {
    daemon.StopExecutor();
    workers.Shutdown();
    daemon.Stop();
    return Report("serve", started);
  }
  std::cerr << "grainsweep serve: http://" << o.bind << ":" << daemon.port() << "/ (db " << o.db
            << ", data " << o.data << " writable, " << workers.workers() << " worker threads"
            << (slurm ? ", executor slurm: pilots run grainsweep worker" : "")
            << (ao.token.empty()      ? ""
                : ao.reads_need_token ? ", token required"
                                      : ", token required on mutating routes")
            << ")" << std::endl;
  while (!StopRequested()) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  std::cerr << "grainsweep serve: stopping; running jobs write a checkpoint..." << std::endl;
  // Pilots keep computing while the daemon is away, and report once it is back.
  daemon.StopExecutor();
  // The workers first: their checkpoints must not wait for HTTP clients, and the API keeps
  // answering while they stop. The server then closes whatever connections are left at once.
  workers.Shutdown();
  daemon.Stop();
  std::cerr << "grainsweep serve: stopped" << std::endl;
  return 0;
}

}  // namespace

void AddServeCommand(CLI::App& app, int& exit_code, const Hooks& hooks) {
  auto o = std::make_shared<ServeOptions>();
  CLI::App* cmd = app.add_subcommand("serve", "run workers and the HTTP API");
  cmd->add_option("--db", o->db, "the SQLite database")->capture_default_str();
  cmd->add_option("--data", o->data, "the data directory")->capture_default_str();
  cmd->add_option("--workers", o->workers,
                  "worker threads (default: cores; with --executor slurm: 0, API only)")
      ->check(IntegerIn(0, 1024));
  AddExecutorOptions(cmd, o->executor);
  cmd->add_option("--bind", o->bind, "address to listen on")->capture_default_str();
  cmd->add_option("--port", o->port, "port to listen on")
      ->check(IntegerIn(0, 65535))
      ->capture_default_str();
  cmd->add_option("--token-file", o->token_file,
                  "file with a bearer token required on every mutating route, and beyond "
                  "loopback on every route but /api/health and the status page's files");
  cmd->add_flag("--public-read", o->public_read,
                "beyond loopback, let GET routes (campaigns, jobs, results, exports, metrics) "
                "answer without the token");
  cmd->add_option("--max-connections-per-client", o->max_connections_per_client,
                  "connections one client address may hold open; past it a new one is "
                  "closed at once (0: no cap)")
      ->check(IntegerIn(0, 1 << 20))
      ->capture_default_str();
  cmd->add_option("--max-attempts", o->max_attempts, "attempts per job before it fails")
      ->check(IntegerIn(1, 1000))
      ->capture_default_str();
  AddCheckpointOption(cmd, o->checkpoint_seconds);
  cmd->callback([o, &exit_code, hooks] { exit_code = Serve(*o, hooks); });
}

}  // namespace gs::cli
