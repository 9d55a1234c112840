// grainsweep run SPEC.json: submits or resumes a campaign, works to its end in this process
// (threads, or Slurm pilots reporting to this process), prints the fits.
#include <iostream>
#include <memory>
#include <optional>
#include <string>

#include "api/server.h"
#include "cli/campaigns.h"
#include "cli/commands.h"
#include "cli/executor_options.h"
#include "cli/shared.h"
#include "cli/watch.h"
#include "pool/fits.h"
#include "pool/pool.h"
#include "service/fits.h"
#include "service/service.h"
#include "spec/spec.h"
#include "store/store.h"

namespace gs::cli {
namespace {

using nlohmann::json;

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

// `run`'s checks before anything is opened: the token and exposure of a Slurm daemon, and a
// worker count that runs something. Returns the exit status to end with, or nullopt.
std::optional<int> CheckRunOptions(const RunOptions& o, api::ApiOptions& ao) {
  if (o.executor.executor == "slurm") {
    if (!o.token_file.empty()) {
      auto token = api::ReadTokenFile(o.token_file);
      if (!token.ok()) return Report("run", token.status());
      ao.token = *token;
    }
    if (base::Status s = CheckExposure(o.bind, !ao.token.empty()); !s.ok()) return Report("run", s);
    if (base::Status s = CheckDataDir(o.data); !s.ok()) return Report("run", s);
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
  if (!submitted->warning.empty()) {
    std::cerr << "grainsweep run: warning: " << submitted->warning << "\n";
  }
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

// The end of a finished `run`: the final fits of groups completed without running anything
// here (jobs done by earlier campaigns; the others got theirs when their last job finished),
// the fit table, and the failed jobs. Returns the exit status.
int ReportRun(store::Store& store, const RunOptions& o, std::int64_t id,
              std::optional<store::CampaignSummary> summary) {
  if (auto fitted = pool::FitCompleteGroups(store, CampaignFitter(), id); !fitted.ok()) {
    std::cerr << "campaign " << id << ": storing the fits: " << fitted.status().message() << "\n";
  }
  auto fits = service::CampaignFitsJson(store, id, CampaignFitter());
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
  if (!opened.ok()) return Report("run", opened.status());
  store::Store& store = **opened;
  auto submitted = SubmitOrResume(store, *spec, o.max_attempts);
  if (!submitted.ok()) return Report("run", submitted.status());
  const std::int64_t id = *submitted;

  InstallStopHandlers();
  pool::PoolOptions po;
  po.workers = o.workers >= 0 ? o.workers : (slurm ? 0 : -1);
  po.data_dir = o.data;
  po.campaign = id;
  po.checkpoint.every_seconds = o.checkpoint_seconds;
  RefitStaleFits(store);
  pool::WorkerPool workers(store, hooks.runner(), po, CampaignFitter());
  base::Status started = workers.Start();
  if (!started.ok()) return Report("run", started);
  std::unique_ptr<DaemonApi> daemon;
  if (slurm) {
    daemon = std::make_unique<DaemonApi>(store, workers, CampaignFitter(), o.data);
    ao.bind = o.bind;
    ao.port = o.port;
    ao.reads_need_token = !IsLoopback(o.bind);
    ao.max_attempts = o.max_attempts;
    ao.fitter = CampaignFitter();
    started = daemon->Start(ao, &o.executor,
                            {o.db, o.data, o.token_file, o.bind, 0, o.checkpoint_seconds});
    if (!started.ok()) {
      daemon->StopExecutor();
      workers.Shutdown();
      daemon->Stop();
      return Report("run", started);
    }
    std::cerr << "campaign " << id << ": Slurm pilots report to http://" << o.bind << ":"
              << daemon->port() << "/\n";
  }

  std::optional<store::CampaignSummary> summary =
      WatchProgress(store, id, spec->refine.has_value(), [&] { workers.Notify(); });
  const bool interrupted = StopRequested();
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

}  // namespace

void AddRunCommand(CLI::App& app, int& exit_code, const Hooks& hooks) {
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

}  // namespace gs::cli
