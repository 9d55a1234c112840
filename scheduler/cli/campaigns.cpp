#include "cli/campaigns.h"

#include <atomic>
#include <csignal>
#include <cstdio>
#include <iostream>

#include "fit/fit.h"
#include "service/fits.h"
#include "service/views.h"
#include "store/writable.h"

namespace gs::cli {
namespace {

using nlohmann::json;

std::atomic<bool> g_stop{false};

void OnStopSignal(int) {
  g_stop.store(true);
}

constexpr const char* kCampaignColumns = "%-5s %-24s %-10s %13s %9s  %s";

}  // namespace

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

bool StopRequested() {
  return g_stop.load();
}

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

void RefitStaleFits(store::Store& store) {
  if (auto refit = service::RefitStale(store, fit::kFitVersion, CampaignFitter());
      refit.ok() && *refit > 0) {
    std::cerr << "refitted " << *refit << " group(s) stored by another fit version\n";
  }
}

void AddCheckpointOption(CLI::App* cmd, double& seconds) {
  cmd->add_option("--checkpoint-seconds", seconds,
                  "seconds of wall clock between a job's checkpoints: a crash, kill -9 or a "
                  "node failure loses at most this much of each running job")
      ->check(PositiveReal())
      ->capture_default_str();
}

int Show(const std::string& cmd, const Target& t, const std::string& path,
         const std::function<base::Result<json>(store::Store&)>& local, json& out) {
  if (!t.server.empty()) {
    auto client = ClientOf(t);
    if (!client.ok()) return Report(cmd, client.status());
    auto reply = (*client)->Get(path);
    if (!reply.ok()) return Report(cmd, reply.status());
    if (reply->status != 200) {
      std::cerr << "grainsweep " << cmd << ": " << api::ReplyError(*reply) << "\n";
      return ExitStatusOfHttp(reply->status);
    }
    out = reply->json;
    return 0;
  }
  auto opened = OpenStore(t.db, false);
  if (!opened.ok()) return Report(cmd, opened.status());
  auto r = local(**opened);
  if (!r.ok()) return Report(cmd, r.status());
  out = std::move(r).value();
  return 0;
}

void PrintFits(const json& fits, bool as_json) {
  if (as_json) {
    std::cout << fits.dump(2) << "\n";
  } else {
    std::cout << fit::FormatFitTable(fits);
  }
}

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
  if (c.value("archived", false)) std::cout << "  archived";
  std::cout << "\n";
  if (const std::int64_t unheld = c.value("running_unheld", 0LL); unheld > 0) {
    std::cout << "      " << unheld << " of its running jobs are held by no live process (the "
              << "serve or run that took them was stopped or killed); they resume from their "
              << "checkpoints when serve or run starts on this database\n";
  }
}

}  // namespace gs::cli
