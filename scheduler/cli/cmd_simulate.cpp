// grainsweep simulate JOB.json --out DIR [--data DIR] [--resume]: one job in the foreground.
#include <unistd.h>

#include <atomic>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "base/durable_file.h"
#include "cli/commands.h"
#include "cli/shared.h"
#include "runner/runner.h"
#include "spec/spec.h"

namespace gs::cli {
namespace {

std::atomic<bool> g_interrupted{false};

void OnSignal(int) {
  g_interrupted.store(true);
}

std::string FormatSeconds(double s) {
  char buf[32];
  if (s >= 3600) {
    std::snprintf(buf, sizeof buf, "%dh%02dm", static_cast<int>(s / 3600),
                  static_cast<int>(s / 60) % 60);
  } else {
    std::snprintf(buf, sizeof buf, "%dm%02ds", static_cast<int>(s / 60), static_cast<int>(s) % 60);
  }
  return buf;
}

struct SimulateOptions {
  std::string job_file, out_dir, data_dir;
  bool resume = false;
  double checkpoint_every = 120;
};

int RunSimulate(const SimulateOptions& o) {
  auto text = base::ReadWholeFile(o.job_file);
  if (!text.ok()) {
    std::cerr << "grainsweep simulate: " << text.status().message() << "\n";
    return 2;
  }
  Validated<dem::JobParams> job = ParseJobSpecText(*text);
  if (!job.ok()) {
    std::cerr << "grainsweep simulate: invalid job spec " << o.job_file << ":\n";
    for (const Problem& p : job.problems) {
      std::cerr << "  " << (p.field.empty() ? "(document)" : p.field) << ": " << p.reason << "\n";
    }
    return 2;
  }
  const std::string dir = o.out_dir;
  if (!o.resume) {
    for (const char* f : {"result.json", "job.h5", "manifest", "checkpoint", "checkpoint.prev"}) {
      if (base::FileExists(dir + "/" + f)) {
        std::cerr << "grainsweep simulate: " << dir << " already holds a "
                  << (std::string(f).rfind("checkpoint", 0) == 0 ? "partial" : "finished")
                  << " job (" << f << "); use --resume to continue it or choose another --out\n";
        return 2;
      }
    }
  }
  // One place for a prepared packing: DIR/prepared/ of --data, or of --out without it, as in a
  // campaign's data directory. So a job run with --out D finds its packing again with --data D.
  JobPaths paths{dir, (o.data_dir.empty() ? dir : o.data_dir) + "/prepared"};
  CheckpointPolicy policy;
  policy.every_seconds = o.checkpoint_every;
  RunControl control;
  control.cancel = &g_interrupted;
  control.resume = o.resume;
  // --out names one job's folder: another job's checkpoint or result there is an error, not
  // something to set aside.
  control.refuse_foreign = true;
  control.notice = [](const std::string& notice) {
    std::fprintf(stderr, "grainsweep simulate: %s\n", notice.c_str());
  };
  const bool tty = ::isatty(STDERR_FILENO) != 0;
  auto last_line = std::chrono::steady_clock::now() - std::chrono::hours(1);
  control.progress = [&](const JobProgress& p) {
    const auto now = std::chrono::steady_clock::now();
    if (!tty && now - last_line < std::chrono::seconds(10)) return;
    last_line = now;
    std::fprintf(
        stderr, "%s%-11s %5.1f%%  cycle %d/%d  %.3g steps/s  ETA %s%s", tty ? "\r" : "",
        p.stage.c_str(), 100 * p.fraction, p.cycle,
        (job.value.shear.steady.on ? job.value.shear.steady.max : job.value.shear.cycles_discard) +
            job.value.shear.cycles_average,
        p.steps_per_s, FormatSeconds(p.eta_s).c_str(), tty ? "   " : "\n");
    std::fflush(stderr);
  };
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  auto result = RunJob(job.value, paths, policy, control);
  if (tty) std::fprintf(stderr, "\n");
  if (!result.ok()) {
    if (result.status().code() == base::StatusCode::kInvalidArgument) {
      std::cerr << "grainsweep simulate: " << result.status().message() << "\n";
      return 2;
    }
    if (result.status().code() == base::StatusCode::kAborted) {
      std::cerr << "grainsweep simulate: interrupted (" << result.status().message()
                << "); checkpoint saved in " << dir << "; continue with --resume\n";
    } else {
      std::cerr << "grainsweep simulate: job failed: " << result.status().ToString() << "\n";
    }
    return 1;
  }
  const nlohmann::json& r = result->result;
  std::printf("job %s\n", r.value("job_key", "").c_str());
  for (const char* k : {"storage_modulus", "loss_modulus", "storage_modulus_h1", "loss_modulus_h1",
                        "mu_macro", "phi_mean", "z_mean", "pressure_measured"}) {
    std::printf("  %-20s %.6g +- %.2g\n", k, r.value(k, 0.0),
                r.value(std::string(k) + "_err", 0.0));
  }
  if (const auto it = r.find("steady_state"); it != r.end() && it->is_object()) {
    std::printf("  cycles discarded     %d (%s: |t| G' %.2f, G'' %.2f against %.2f)\n",
                r.value("cycles_discarded", 0),
                it->value("steady", false) ? "steady" : "not steady at the maximum",
                std::abs(it->value("t_storage", 0.0)), std::abs(it->value("t_loss", 0.0)),
                it->value("t_critical", 0.0));
  }
  std::printf("wrote %s/job.h5 and %s/result.json\n", dir.c_str(), dir.c_str());
  return 0;
}

}  // namespace

void AddSimulateCommand(CLI::App& app, int& exit_code) {
  auto [cmd, opts] = AddCommand<SimulateOptions>(app, "simulate", "run one job in the foreground",
                                                 exit_code, RunSimulate);
  cmd->add_option("JOB.json", opts->job_file, "flat job spec")->required();
  cmd->add_option("--out", opts->out_dir, "output directory (job.h5, result.json, checkpoint)")
      ->required();
  cmd->add_option("--data", opts->data_dir,
                  "directory whose prepared/ keeps the prepared packings (default: --out); a "
                  "campaign's data directory or another job's --out");
  cmd->add_flag("--resume", opts->resume, "continue from the checkpoint in --out");
  cmd->add_option("--checkpoint-every", opts->checkpoint_every, "seconds between checkpoints")
      ->check(PositiveReal());
}

}  // namespace gs::cli
