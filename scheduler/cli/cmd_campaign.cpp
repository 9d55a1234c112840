// grainsweep run | serve | submit | status | cancel | resume | fits: campaigns over the job
// store, in this process (run, serve, --db) or through a server's HTTP API (--server).
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <iostream>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <thread>

#include "api/client.h"
#include "api/server.h"
#include "cli/commands.h"
#include "cli/executor_options.h"
#include "cli/shared.h"
#include "fit/fit.h"
#include "plan/cost.h"
#include "plan/speed.h"
#include "pool/fits.h"
#include "pool/job_runner.h"
#include "pool/pool.h"
#include "pool/remote.h"
#include "service/discard.h"
#include "service/fits.h"
#include "service/service.h"
#include "service/views.h"
#include "spec/spec.h"
#include "store/store.h"
#include "store/writable.h"

namespace gs::cli {
namespace {

using nlohmann::json;

constexpr const char* kDefaultDb = "grainsweep.db";
constexpr const char* kDefaultData = "grainsweep-data";
constexpr std::int64_t kStatusNotices = 10;  // the latest runner notices `status ID` shows
constexpr std::int64_t kStatusRunning = 10;  // the running jobs `status ID` lists
constexpr std::int64_t kStatusDiscardJobs = 20000;
constexpr const char* kDefaultDataDir =
    "grainsweep-data";  // run's and serve's --data  // above: no discard summary in `status ID`

std::atomic<bool> g_stop{false};

void OnStopSignal(int) {
  g_stop.store(true);
}

// SIGTERM, SIGINT and SIGHUP (a closed terminal or ssh session) all take the orderly path:
// running jobs write a checkpoint and go back to pending.
void InstallStopHandlers() {
  g_stop.store(false);
  struct sigaction sa {};
  sa.sa_handler = OnStopSignal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  sigaction(SIGHUP, &sa, nullptr);
  std::signal(SIGPIPE, SIG_IGN);
}

// ---- runner and fitter of this binary --------------------------------------------------------

pool::Fitter ProductionFitter() {
  return CampaignFitter();
}

// ---- shared options ----------------------------------------------------------------------------

int Fail(const std::string& cmd, const base::Status& s) {
  std::cerr << "grainsweep " << cmd << ": " << s.message() << "\n";
  return ExitStatusOf(s);
}

// `write`: the command changes the database, so a file it could only read is refused here, by
// name, rather than failing at every write later.
// A command that only reads (`write` false) never creates the database: "no database at PATH".
base::Result<std::unique_ptr<store::Store>> OpenStore(const std::string& path, bool write) {
  if (!write) return OpenExistingStore(path);
  GS_RETURN_IF_ERROR(store::CheckWritable(path));
  return store::Store::Open(path);
}

// The store of a command that will write results (run, serve): refused when SQLite finds the
// file damaged, so that no number is served or added from a database that lost pages.
base::Result<std::unique_ptr<store::Store>> OpenCheckedStore(const std::string& path) {
  auto opened = OpenStore(path, true);
  base::Status checked = opened.ok() ? (*opened)->QuickCheck() : opened.status();
  if (checked.code() == base::StatusCode::kCorruption) {
    std::string message = checked.message();
    if (message.find("failed its check") == std::string::npos) {
      message = "database " + path + " failed its check: " + message;
    }
    return base::Status::Corruption(message +
                                    "; refusing to use it (restore a copy, or move it aside: "
                                    "results on disk are reused when their checksums match)");
  }
  if (!checked.ok()) return checked;
  return opened;
}

void PrintFits(const json& fits, bool as_json) {
  if (as_json) {
    std::cout << fits.dump(2) << "\n";
  } else {
    std::cout << fit::FormatFitTable(fits);
  }
}

// ---- run
// ------------------------------------------------------------------------------------------

struct RunOptions {
  std::string spec_file;
  std::string db = kDefaultDb;
  std::string data = kDefaultData;
  int workers = -1;  // threads: cores; slurm: none
  int max_attempts = 3;
  double checkpoint_seconds = CheckpointPolicy{}.every_seconds;
  ExecutorFlags executor;
  // With --executor slurm: where the pilots reach this process.
  std::string bind = "127.0.0.1";
  int port = 0;
  std::string token_file;
};

// What runs, for the progress line: "preparations 5/5 · shear 31/70 · 44% · ETA 6m".
std::string ProgressLine(const store::CampaignSummary& s) {
  const store::JobCounts& all = s.counts;
  const store::JobCounts& shear = s.shear_counts;
  char pct[32];
  std::snprintf(pct, sizeof pct, "%.0f%%", 100.0 * s.progress);
  std::string line = "preparations " + std::to_string(all.done - shear.done) + "/" +
                     std::to_string(all.total() - shear.total()) + " · shear " +
                     std::to_string(shear.done) + "/" + std::to_string(shear.total()) + " · " +
                     pct + " · ETA " + (s.eta_s ? service::FormatDuration(*s.eta_s) : "-");
  if (all.failed) line += " · failed " + std::to_string(all.failed);
  return line;
}

// The refit at start-up of run and serve: fits stored by a binary with other fitting rules.
void RefitStaleFits(store::Store& store) {
  if (auto refit = service::RefitStale(store, fit::kFitVersion, ProductionFitter());
      refit.ok() && *refit > 0) {
    std::cerr << "refitted " << *refit << " group(s) stored by another fit version\n";
  }
}

// `run`'s checks before anything is opened: the token and exposure of a Slurm daemon, and a
// worker count that runs something. Returns the exit status to end with, or nullopt.
std::optional<int> CheckRunOptions(const RunOptions& o, api::ApiOptions& ao) {
  if (o.executor.executor == "slurm") {
    if (!o.token_file.empty()) {
      auto token = api::ReadTokenFile(o.token_file);
      if (!token.ok()) return Fail("run", token.status());
      ao.token = *token;
    }
    if (base::Status s = CheckExposure(o.bind, !ao.token.empty()); !s.ok()) return Fail("run", s);
    if (base::Status s = CheckDataDir(o.data); !s.ok()) return Fail("run", s);
  } else if (o.workers == 0) {
    std::cerr << "grainsweep run: --workers: 0 would run nothing; give at least 1, or use "
                 "grainsweep serve --executor slurm to run the jobs on a cluster\n";
    return 2;
  }
  return std::nullopt;
}

// Submits the spec, or resumes its campaign when it was submitted before and is not done.
base::Result<std::int64_t> SubmitOrResume(store::Store& store, const SweepSpec& spec,
                                          int max_attempts) {
  auto submitted = service::Submit(store, spec, max_attempts);
  if (!submitted.ok()) return submitted.status();
  const std::int64_t id = submitted->campaign_id;
  if (submitted->created) {
    std::cerr << "campaign " << id << " (" << spec.name << "): " << submitted->jobs_total
              << " jobs, " << submitted->jobs_new << " new\n";
    return id;
  }
  auto before = store.Summarize(id);
  if (before.ok() && before->state == "done") {
    std::cerr << "campaign " << id << " (" << spec.name << "): already done\n";
  } else {
    base::Status resumed = service::Resume(store, id, "grainsweep run again");
    std::cerr << "campaign " << id << " (" << spec.name << "): resuming"
              << (resumed.ok() ? " (failed and cancelled jobs re-queued)" : "") << "\n";
  }
  return id;
}

// Prints the progress line until the campaign has nothing pending or running, or a stop signal
// came. With `refine` nothing pending or running is not the end while a complete group has no
// current fit: the fit of a group's last job may add a refine round (pool/refine.h); `nudge`
// (the pool's Notify, which fits such groups) is called every few seconds meanwhile. Returns the
// last summary read.
std::optional<store::CampaignSummary> WatchProgress(store::Store& store, std::int64_t id,
                                                    bool refine,
                                                    const std::function<void()>& nudge) {
  const bool tty = isatty(STDERR_FILENO) != 0;
  std::int64_t last_done = -1;
  auto last_line = std::chrono::steady_clock::now() - std::chrono::hours(1);
  auto last_nudge = std::chrono::steady_clock::now();
  std::optional<store::CampaignSummary> summary;
  for (;;) {
    auto s = store.Summarize(id);
    if (s.ok()) {
      summary = *s;
      const auto now = std::chrono::steady_clock::now();
      bool finished = s->counts.pending + s->counts.running == 0;
      if (finished && refine) {
        auto unfitted = store.GroupsNeedingFit(id);
        if (!unfitted.ok() || !unfitted->empty()) {
          finished = false;
          if (now - last_nudge > std::chrono::seconds(5)) {
            nudge();
            last_nudge = now;
          }
        }
      }
      const std::string line = ProgressLine(*s);
      if (tty) {
        std::cerr << "\r\033[K" << line << std::flush;
      } else if (s->counts.done != last_done || now - last_line > std::chrono::seconds(30) ||
                 finished) {
        std::cerr << line << "\n";
        last_line = now;
      }
      last_done = s->counts.done;
      if (finished) break;
    }
    if (g_stop.load()) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(tty ? 250 : 500));
  }
  if (tty) std::cerr << "\n";
  return summary;
}

// The end of a finished `run`: the final fits of groups completed without running anything
// here (jobs done by earlier campaigns; the others got theirs when their last job finished),
// the fit table, and the failed jobs. Returns the exit status.
int ReportRun(store::Store& store, const RunOptions& o, std::int64_t id,
              std::optional<store::CampaignSummary> summary) {
  if (auto fitted = pool::FitCompleteGroups(store, ProductionFitter(), id); !fitted.ok()) {
    std::cerr << "campaign " << id << ": storing the fits: " << fitted.status().message() << "\n";
  }
  auto fits = service::CampaignFitsJson(store, id, ProductionFitter());
  if (fits.ok()) PrintFits(*fits, false);
  auto final_summary = store.Summarize(id);
  if (final_summary.ok()) summary = *final_summary;
  if (!summary || summary->counts.failed == 0) return 0;
  std::cerr << "campaign " << id << ": " << summary->counts.failed << " jobs failed:\n";
  auto failed = store.ListCampaignJobs(id, store::JobState::kFailed, 0, 10);
  if (failed.ok()) {
    for (const auto& j : failed->jobs) {
      std::cerr << "  job " << j.id << " (" << store::KindName(j.kind) << "): " << j.error << "\n";
    }
  }
  std::cerr << "re-run them with: grainsweep resume " << id << " --db " << o.db
            << " and grainsweep run again\n";
  return 1;
}

int Run(const RunOptions& o, const Hooks& hooks) {
  const bool slurm = o.executor.executor == "slurm";
  api::ApiOptions ao;
  if (auto refused = CheckRunOptions(o, ao)) return *refused;
  auto spec = LoadSpec("run", o.spec_file);
  if (!spec) return 2;
  auto opened = OpenCheckedStore(o.db);
  if (!opened.ok()) return Fail("run", opened.status());
  store::Store& store = **opened;
  auto submitted = SubmitOrResume(store, *spec, o.max_attempts);
  if (!submitted.ok()) return Fail("run", submitted.status());
  const std::int64_t id = *submitted;

  InstallStopHandlers();
  pool::PoolOptions po;
  po.workers = o.workers >= 0 ? o.workers : (slurm ? 0 : -1);
  po.data_dir = o.data;
  po.campaign = id;
  po.checkpoint.every_seconds = o.checkpoint_seconds;
  RefitStaleFits(store);
  pool::WorkerPool workers(store, hooks.runner(), po, ProductionFitter());
  base::Status started = workers.Start();
  if (!started.ok()) return Fail("run", started);
  std::unique_ptr<DaemonApi> daemon;
  if (slurm) {
    daemon = std::make_unique<DaemonApi>(store, workers, ProductionFitter(), o.data);
    ao.bind = o.bind;
    ao.port = o.port;
    ao.reads_need_token = !IsLoopback(o.bind);
    ao.max_attempts = o.max_attempts;
    ao.fitter = ProductionFitter();
    started = daemon->Start(ao, &o.executor,
                            {o.db, o.data, o.token_file, o.bind, 0, o.checkpoint_seconds});
    if (!started.ok()) {
      daemon->StopExecutor();
      workers.Shutdown();
      daemon->Stop();
      return Fail("run", started);
    }
    std::cerr << "campaign " << id << ": Slurm pilots report to http://" << o.bind << ":"
              << daemon->port() << "/\n";
  }

  std::optional<store::CampaignSummary> summary =
      WatchProgress(store, id, spec->refine.has_value(), [&] { workers.Notify(); });
  const bool interrupted = g_stop.load();
  if (interrupted) std::cerr << "stopping: running jobs write a checkpoint...\n";
  // No daemon is left to report to once `run` ends: its pilots give their jobs back first.
  if (daemon) daemon->CancelPilots(30);
  workers.Shutdown();
  if (daemon) daemon->Stop();
  if (interrupted) {
    std::cerr << "interrupted; campaign " << id << " keeps what is done. Run the same command "
              << "again to resume:\n  grainsweep run " << o.spec_file << " --db " << o.db
              << " --data " << o.data << "\n";
    return 1;
  }
  return ReportRun(store, o, id, std::move(summary));
}

// ---- serve
// ----------------------------------------------------------------------------------------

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

int Serve(const ServeOptions& o, const Hooks& hooks) {
  api::ApiOptions ao;
  if (!o.token_file.empty()) {
    auto token = api::ReadTokenFile(o.token_file);
    if (!token.ok()) return Fail("serve", token.status());
    ao.token = *token;
  }
  if (base::Status s = CheckExposure(o.bind, !ao.token.empty()); !s.ok()) {
    return Fail("serve", s);
  }
  const bool slurm = o.executor.executor == "slurm";
  if (base::Status s = CheckDataDir(o.data); !s.ok()) return Fail("serve", s);
  if (std::string warning = NetworkFileSystemWarning(o.db); !warning.empty()) {
    std::cerr << "grainsweep serve: warning: " << warning << std::endl;
  }
  auto opened = OpenCheckedStore(o.db);
  if (!opened.ok()) return Fail("serve", opened.status());
  store::Store& store = **opened;
  InstallStopHandlers();
  pool::PoolOptions po;
  po.workers = o.workers >= 0 ? o.workers : (slurm ? 0 : -1);
  po.data_dir = o.data;
  po.checkpoint.every_seconds = o.checkpoint_seconds;
  RefitStaleFits(store);
  pool::WorkerPool workers(store, hooks.runner(), po, ProductionFitter());
  base::Status started = workers.Start();
  if (!started.ok()) return Fail("serve", started);

  ao.bind = o.bind;
  ao.port = o.port;
  ao.reads_need_token = !IsLoopback(o.bind) && !o.public_read;
  ao.limits.max_connections_per_client = o.max_connections_per_client;
  ao.max_attempts = o.max_attempts;
  ao.fitter = ProductionFitter();
  ao.engine_speed = [data = o.data] { return plan::MeasuredSpeed(data); };
  ao.estimate_workers = workers.workers() > 0
                            ? workers.workers()
                            : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  DaemonApi daemon(store, workers, ProductionFitter(), o.data);
  started = daemon.Start(ao, slurm ? &o.executor : nullptr,
                         {o.db, o.data, o.token_file, o.bind, 0, o.checkpoint_seconds});
  if (!started.ok()) {
    daemon.StopExecutor();
    workers.Shutdown();
    daemon.Stop();
    return Fail("serve", started);
  }
  std::cerr << "grainsweep serve: http://" << o.bind << ":" << daemon.port() << "/ (db " << o.db
            << ", data " << o.data << " writable, " << workers.workers() << " worker threads"
            << (slurm ? ", executor slurm: pilots run grainsweep worker" : "")
            << (ao.token.empty()      ? ""
                : ao.reads_need_token ? ", token required"
                                      : ", token required on mutating routes")
            << ")" << std::endl;
  while (!g_stop.load()) std::this_thread::sleep_for(std::chrono::milliseconds(100));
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

// ---- client commands
// ------------------------------------------------------------------------------

// {"id", "created", "jobs", "jobs_new"}, as the API's reply to a submission.
void PrintSubmitted(const json& r, bool as_json) {
  if (as_json) {
    std::cout << r.dump(2) << "\n";
    return;
  }
  std::cout << "campaign " << r.value("id", 0LL)
            << (r.value("created", false) ? " submitted: " : " was submitted before: ")
            << r.value("jobs", 0LL) << " jobs, " << r.value("jobs_new", 0LL)
            << " new (grainsweep status " << r.value("id", 0LL) << " follows it)\n";
  if (const std::string line = plan::FormatEstimateLine(r.value("estimate", json()));
      !line.empty()) {
    std::cout << line << "\n";
  }
}

int Submit(const std::string& spec_file, bool as_json, const Target& t) {
  if (!t.server.empty()) {
    const std::optional<std::string> text = ReadSpecText("submit", spec_file);
    if (!text) return 2;
    auto client = ClientOf(t);
    if (!client.ok()) return Fail("submit", client.status());
    auto reply = (*client)->Post("/api/campaigns", *text);
    if (!reply.ok()) return Fail("submit", reply.status());
    if (reply->status != 200 && reply->status != 201) {
      std::cerr << "grainsweep submit: " << api::ReplyError(*reply) << "\n";
      return ExitStatusOfHttp(reply->status);
    }
    PrintSubmitted(reply->json, as_json);
    return 0;
  }
  auto spec = LoadSpec("submit", spec_file);
  if (!spec) return 2;
  auto opened = OpenStore(t.db, true);
  if (!opened.ok()) return Fail("submit", opened.status());
  auto submitted = service::Submit(**opened, *spec);
  if (!submitted.ok()) return Fail("submit", submitted.status());
  // The estimate the API's reply carries, on this machine's cores (run's default workers).
  const plan::Speed speed = plan::MeasuredSpeed(kDefaultDataDir);
  const int cores = std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  json submitted_json = service::SubmittedJson(*submitted);
  submitted_json["estimate"] = speed.particle_steps_per_s > 0
                                   ? plan::EstimateJson(plan::EstimateCost(*spec, speed, cores))
                                   : json(nullptr);
  PrintSubmitted(submitted_json, as_json);
  return 0;
}

// GET `path` from the server, or compute `local` from the database.
int Show(const std::string& cmd, const Target& t, const std::string& path,
         const std::function<base::Result<json>(store::Store&)>& local, json& out) {
  if (!t.server.empty()) {
    auto client = ClientOf(t);
    if (!client.ok()) return Fail(cmd, client.status());
    auto reply = (*client)->Get(path);
    if (!reply.ok()) return Fail(cmd, reply.status());
    if (reply->status != 200) {
      std::cerr << "grainsweep " << cmd << ": " << api::ReplyError(*reply) << "\n";
      return ExitStatusOfHttp(reply->status);
    }
    out = reply->json;
    return 0;
  }
  auto opened = OpenStore(t.db, false);
  if (!opened.ok()) return Fail(cmd, opened.status());
  auto r = local(**opened);
  if (!r.ok()) return Fail(cmd, r.status());
  out = std::move(r).value();
  return 0;
}

constexpr const char* kCampaignColumns = "%-5s %-24s %-10s %13s %9s  %s";

void PrintCampaignHeader() {
  char buf[256];
  std::snprintf(buf, sizeof buf, kCampaignColumns, "ID", "NAME", "STATE", "DONE/TOTAL", "PROGRESS",
                "ETA");
  std::cout << buf << "\n";
}

void PrintCampaignLine(const json& c) {
  char buf[512], done[64], progress[32];
  const json& jobs = c["jobs"];
  std::snprintf(done, sizeof done, "%lld/%lld", jobs.value("done", 0LL), jobs.value("total", 0LL));
  std::snprintf(progress, sizeof progress, "%.1f%%", 100.0 * c.value("progress", 0.0));
  std::snprintf(
      buf, sizeof buf, kCampaignColumns, std::to_string(c.value("id", 0LL)).c_str(),
      c.value("name", std::string()).c_str(), c.value("state", std::string()).c_str(), done,
      progress,
      c["eta_s"].is_number() ? service::FormatDuration(c["eta_s"].get<double>()).c_str() : "-");
  std::cout << buf;
  if (jobs.value("failed", 0LL)) std::cout << "  failed " << jobs.value("failed", 0LL);
  if (jobs.value("cancelled", 0LL)) std::cout << "  cancelled " << jobs.value("cancelled", 0LL);
  std::cout << "\n";
  if (const std::int64_t unheld = c.value("running_unheld", 0LL); unheld > 0) {
    std::cout << "      " << unheld << " of its running jobs are held by no live process (the "
              << "serve or run that took them was stopped or killed); they resume from their "
              << "checkpoints when serve or run starts on this database\n";
  }
}

// The refine lines of `status ID`: where each group stands and why the latest jobs were added.
void PrintRefine(const json& r) {
  if (!r.is_object()) return;
  std::cout << "  refine: " << r.value("jobs_added", 0LL) << " jobs added in "
            << r.value("rounds", 0LL) << " round(s), at most " << r.value("max_jobs", 0LL)
            << ", target error " << fit::FormatRefineTarget(r.value("target_error", json()))
            << "\n";
  for (const json& g : r.value("groups", json::array())) {
    std::cout << "    " << g.value("group", std::string()) << ": "
              << (g.value("done", false) ? "done, " + g.value("why_done", std::string())
                                         : "round " + std::to_string(g.value("round", 0)))
              << " (" << g.value("jobs_added", 0LL) << " jobs added, last fit of "
              << g.value("fit_jobs", 0LL) << ")\n";
  }
  for (const json& l : r.value("latest", json::array())) {
    std::cout << "    job " << l.value("job_id", 0LL) << ": " << l.value("reason", std::string())
              << "\n";
  }
}

// The daemon's health route's answer (with --server); null without a server or when the route
// does not answer (the listing stands without it).
json ServerHealth(const Target& t) {
  if (t.server.empty()) return nullptr;
  auto client = ClientOf(t);
  if (!client.ok()) return nullptr;
  auto reply = (*client)->Get("/api/health");
  if (!reply.ok() || reply->status != 200 || !reply->json.is_object()) return nullptr;
  return reply->json;
}

// The executor of a health answer when jobs run in Slurm pilots; null otherwise.
json SlurmExecutorState(const json& health) {
  json e = health.is_object() ? health.value("executor", json()) : json();
  return e.is_object() && e.value("kind", std::string()) == "slurm" ? e : json();
}

// "degraded: <reason>; <reason>" when the daemon says it is degraded.
void PrintDegraded(const json& health) {
  if (!health.is_object() || health.value("status", std::string()) != "degraded") return;
  std::string reasons;
  for (const json& p : health.value("problems", json::array())) {
    if (!p.is_object() || !p["reason"].is_string()) continue;
    reasons += (reasons.empty() ? "" : "; ") + p["reason"].get<std::string>();
  }
  std::cout << "degraded: " << reasons << "\n";
}

void PrintSlurmExecutor(const json& e) {
  if (!e.is_object()) return;
  const json pilots = e.value("pilots", json::object());
  const std::string error = e["last_error"].is_string() ? e["last_error"].get<std::string>() : "";
  if (!e.value("queue_known", false)) {
    std::cout << "slurm: the pilots' state is unknown"
              << (error.empty() ? " (no answer from squeue yet)" : ": " + error + "; retrying")
              << "\n";
    return;
  }
  std::cout << "slurm: " << pilots.value("running", 0) << " pilot(s) running, "
            << pilots.value("pending", 0) << " pending; since the daemon started "
            << e.value("submitted", 0LL) << " submitted, " << e.value("cancelled", 0LL)
            << " cancelled, " << e.value("given_back", 0LL) << " job(s) given back\n";
  if (!error.empty()) std::cout << "slurm: last cycle: " << error << "\n";
}

int Status(std::optional<std::int64_t> id, bool as_json, const Target& t) {
  json out;
  int rc = 0;
  if (id) {
    rc = Show(
        "status", t, "/api/campaigns/" + std::to_string(*id),
        [&](store::Store& s) -> base::Result<json> {
          auto c = service::CampaignStatus(s, *id);
          if (c.ok()) service::AddHolders(s, *c);
          return c;
        },
        out);
  } else {
    rc = Show(
        "status", t, "/api/campaigns",
        [&](store::Store& s) -> base::Result<json> {
          auto all = service::CampaignList(s);
          if (all.ok()) {
            for (json& c : (*all)["campaigns"]) service::AddHolders(s, c);
          }
          return all;
        },
        out);
  }
  if (rc != 0) return rc;
  // What the runners reported about the campaign's jobs (checkpoint fallbacks, files set
  // aside), from the database.
  json notices = json::array();
  if (id && t.server.empty()) {
    auto opened = OpenStore(t.db, false);
    auto found = opened.ok() ? (*opened)->CampaignNotices(*id, kStatusNotices)
                             : base::Result<std::vector<store::Event>>(opened.status());
    if (found.ok()) {
      for (const store::Event& e : *found) {
        notices.push_back({{"at", e.at}, {"job_id", e.job_id.value_or(0)}, {"notice", e.reason}});
      }
    }
    out["notices"] = notices;
  }
  // What cycles_discard "auto" chose over the done jobs (skipped for very large campaigns,
  // whose results would be read whole: their export has it per job).
  if (id && out["shear_jobs"].value("done", 0LL) <= kStatusDiscardJobs) {
    json results;
    if (Show(
            "status", t, "/api/campaigns/" + std::to_string(*id) + "/results",
            [&](store::Store& s) -> base::Result<json> {
              auto rows = s.CampaignResults(*id);
              if (!rows.ok()) return rows.status();
              json list = json::array();
              for (const store::ResultRow& r : *rows) {
                list.push_back({{"result", json::parse(r.result_json, nullptr, false)}});
              }
              return json{{"results", list}};
            },
            results) == 0) {
      std::vector<json> docs;
      for (const json& r : results.value("results", json::array())) {
        docs.push_back(r.value("result", json()));
      }
      out["discard"] = service::DiscardSummary(docs);
    }
  }
  const json health = ServerHealth(t);
  if (health.is_object()) {
    out["health"] = {{"status", health.value("status", std::string())},
                     {"problems", health.value("problems", json::array())}};
  }
  if (json e = SlurmExecutorState(health); !e.is_null()) out["executor"] = std::move(e);
  if (as_json) {
    std::cout << out.dump(2) << "\n";
    return 0;
  }
  PrintDegraded(health);
  PrintSlurmExecutor(out.value("executor", json()));
  if (id) {
    PrintCampaignHeader();
    PrintCampaignLine(out);
    if (const std::string line = plan::FormatEstimateLine(out.value("estimate", json()));
        !line.empty()) {
      std::cout << "  " << line << "\n";
    }
    if (out.contains("discard")) {
      if (const std::string line = service::FormatDiscardSummary(out["discard"]); !line.empty()) {
        std::cout << "  " << line << "\n";
      }
    }
    PrintRefine(out.value("refine", json()));
    // The running jobs and where they run (a Slurm pilot's job and node, or this machine).
    json running;
    if (out["jobs"].value("running", 0LL) > 0 &&
        Show(
            "status", t,
            "/api/campaigns/" + std::to_string(*id) +
                "/jobs?state=running&limit=" + std::to_string(kStatusRunning),
            [&](store::Store& s) {
              return service::CampaignJobs(s, *id, {store::JobState::kRunning, 0, kStatusRunning});
            },
            running) == 0) {
      for (const json& j : running["jobs"]) {
        char line[256];
        std::snprintf(line, sizeof line, "  running: job %lld (%s, %.0f%%)", j.value("id", 0LL),
                      j.value("kind", std::string()).c_str(), 100.0 * j.value("progress", 0.0));
        std::cout << line;
        if (j["slurm_job"].is_string()) {
          std::cout << " in Slurm job " << j["slurm_job"].get<std::string>() << " on "
                    << j.value("node", std::string());
        } else if (j["node"].is_string()) {
          std::cout << " by a worker on " << j["node"].get<std::string>();
        }
        std::cout << "\n";
      }
    }
    for (auto it = notices.rbegin(); it != notices.rend(); ++it) {
      std::cout << "  job " << (*it)["job_id"].get<std::int64_t>() << ": "
                << (*it)["notice"].get<std::string>() << "\n";
    }
  } else {
    if (out["campaigns"].empty()) {
      std::cout << "no campaigns\n";
      return 0;
    }
    PrintCampaignHeader();
    for (const auto& c : out["campaigns"]) PrintCampaignLine(c);
  }
  return 0;
}

int Action(const std::string& cmd, std::int64_t id, bool as_json, const Target& t) {
  json out;
  if (!t.server.empty()) {
    auto client = ClientOf(t);
    if (!client.ok()) return Fail(cmd, client.status());
    auto reply = (*client)->Post("/api/campaigns/" + std::to_string(id) + "/" + cmd, "");
    if (!reply.ok()) return Fail(cmd, reply.status());
    if (reply->status != 200) {
      std::cerr << "grainsweep " << cmd << ": " << api::ReplyError(*reply) << "\n";
      return ExitStatusOfHttp(reply->status);
    }
    out = reply->json;
  } else {
    auto opened = OpenExistingStore(t.db);  // nothing to cancel or resume in a new database
    if (opened.ok()) opened = OpenStore(t.db, true);
    if (!opened.ok()) return Fail(cmd, opened.status());
    store::Store& s = **opened;
    base::Status done = cmd == "cancel" ? service::Cancel(s, id, "grainsweep cancel")
                                        : service::Resume(s, id, "grainsweep resume");
    if (!done.ok()) return Fail(cmd, done);
    auto status = service::CampaignStatus(s, id);
    if (!status.ok()) return Fail(cmd, status.status());
    out = std::move(*status);
    service::AddHolders(s, out);
  }
  if (as_json) {
    std::cout << out.dump(2) << "\n";
    return 0;
  }
  std::cout << "campaign " << id << " (" << out.value("name", std::string()) << ") "
            << (cmd == "cancel" ? "cancelled: its pending jobs will not run, and its running ones "
                                  "stop at their next checkpoint (grainsweep resume "
                                : "resumed: its failed and cancelled jobs are pending again (")
            << (cmd == "cancel" ? std::to_string(id) + " undoes it)" : "run or serve runs them)")
            << "\n";
  PrintCampaignHeader();
  PrintCampaignLine(out);
  return 0;
}

int Fits(std::int64_t id, bool as_json, const Target& t) {
  json out;
  int rc = Show(
      "fits", t, "/api/campaigns/" + std::to_string(id) + "/fits",
      [&](store::Store& s) -> base::Result<json> {
        // Complete groups whose final fit was never stored get it now, once.
        auto fitted = pool::FitCompleteGroups(s, ProductionFitter(), id);
        if (!fitted.ok()) return fitted.status();
        return service::CampaignFitsJson(s, id, ProductionFitter());
      },
      out);
  if (rc != 0) return rc;
  PrintFits(out, as_json);
  return 0;
}

// Seconds between a job's checkpoints, for run and serve (and worker, cmd_worker.cpp).
void AddCheckpointOption(CLI::App* cmd, double& seconds) {
  cmd->add_option("--checkpoint-seconds", seconds,
                  "seconds of wall clock between a job's checkpoints: a crash, kill -9 or a "
                  "node failure loses at most this much of each running job")
      ->check(PositiveReal())
      ->capture_default_str();
}

}  // namespace

void AddCampaignCommands(CLI::App& app, int& exit_code, const Hooks& hooks) {
  {
    auto o = std::make_shared<RunOptions>();
    CLI::App* cmd = app.add_subcommand(
        "run", "submit or resume a campaign, work to the end in this process, print the fits");
    cmd->add_option("SPEC.json", o->spec_file, "the sweep spec")->required();
    cmd->add_option("--db", o->db, "the SQLite database")->capture_default_str();
    cmd->add_option("--data", o->data, "the data directory")->capture_default_str();
    cmd->add_option("--workers", o->workers,
                    "worker threads (default: cores; with --executor slurm: none)")
        ->check(IntegerIn(0, 1024));
    cmd->add_option("--max-attempts", o->max_attempts, "attempts per job before it fails")
        ->check(IntegerIn(1, 1000))
        ->capture_default_str();
    AddExecutorOptions(cmd, o->executor);
    cmd->add_option("--bind", o->bind, "with --executor slurm: address the pilots reach")
        ->capture_default_str()
        ->group("Slurm executor");
    cmd->add_option("--port", o->port, "with --executor slurm: port (0: any free one)")
        ->check(IntegerIn(0, 65535))
        ->capture_default_str()
        ->group("Slurm executor");
    cmd->add_option("--token-file", o->token_file,
                    "with --executor slurm: bearer token the pilots must send")
        ->group("Slurm executor");
    AddCheckpointOption(cmd, o->checkpoint_seconds);
    cmd->callback([o, &exit_code, hooks] { exit_code = Run(*o, hooks); });
  }
  {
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
  {
    auto spec = std::make_shared<std::string>();
    auto t = std::make_shared<Target>();
    auto as_json = std::make_shared<bool>(false);
    CLI::App* cmd = app.add_subcommand("submit", "submit a campaign; prints its id");
    cmd->add_option("SPEC.json", *spec, "the sweep spec")->required();
    cmd->add_flag("--json", *as_json, "JSON output: {\"id\", \"created\", \"jobs\", \"jobs_new\"}");
    AddTargetOptionsTo(cmd, *t);
    cmd->callback([spec, as_json, t, &exit_code] { exit_code = Submit(*spec, *as_json, *t); });
  }
  {
    auto id = std::make_shared<std::optional<std::int64_t>>();
    auto as_json = std::make_shared<bool>(false);
    auto t = std::make_shared<Target>();
    CLI::App* cmd = app.add_subcommand("status", "campaigns, or one campaign, and their progress");
    cmd->add_option("ID", *id, "a campaign id");
    cmd->add_flag("--json", *as_json, "JSON output");
    AddTargetOptionsTo(cmd, *t);
    cmd->callback([id, as_json, t, &exit_code] { exit_code = Status(*id, *as_json, *t); });
  }
  for (const char* name : {"cancel", "resume"}) {
    auto id = std::make_shared<std::int64_t>(0);
    auto t = std::make_shared<Target>();
    const std::string action = name;
    CLI::App* cmd = app.add_subcommand(
        name, action == "cancel" ? "cancel a campaign: running jobs stop at their next checkpoint"
                                 : "re-queue a campaign's unfinished, cancelled and failed jobs");
    auto as_json = std::make_shared<bool>(false);
    cmd->add_option("ID", *id, "the campaign id")->required();
    cmd->add_flag("--json", *as_json, "JSON output: the campaign's status afterwards");
    AddTargetOptionsTo(cmd, *t);
    cmd->callback(
        [id, as_json, t, action, &exit_code] { exit_code = Action(action, *id, *as_json, *t); });
  }
  {
    auto id = std::make_shared<std::optional<std::int64_t>>();
    auto as_json = std::make_shared<bool>(false);
    auto explain = std::make_shared<bool>(false);
    auto t = std::make_shared<Target>();
    CLI::App* cmd = app.add_subcommand("fits", "the fits of a campaign's groups");
    cmd->add_option("ID", *id, "the campaign id (required unless --explain alone)");
    cmd->add_flag("--json", *as_json, "JSON output");
    cmd->add_flag("--explain", *explain, "say what each quantity means and how it is fitted");
    AddTargetOptionsTo(cmd, *t);
    cmd->callback([id, as_json, explain, t, &exit_code] {
      if (!id->has_value() && !*explain) {
        std::cerr << "grainsweep fits: a campaign ID is required (or --explain)\n";
        exit_code = 2;
        return;
      }
      exit_code = id->has_value() ? Fits(**id, *as_json, *t) : 0;
      if (*explain && exit_code == 0 && !*as_json) {
        std::cout << (id->has_value() ? "\n" : "") << fit::ExplainFitTable();
      }
    });
  }
}

}  // namespace gs::cli
