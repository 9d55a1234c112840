// grainsweep status [ID]: the campaigns, or one campaign, their progress, and the daemon's health.
#include <cstdio>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "api/client.h"
#include "cli/campaigns.h"
#include "cli/commands.h"
#include "cli/shared.h"
#include "fit/fit.h"
#include "plan/cost.h"
#include "service/discard.h"
#include "service/service.h"
#include "service/views.h"
#include "store/store.h"

namespace gs::cli {
namespace {

using nlohmann::json;

constexpr std::int64_t kStatusNotices = 10;  // the latest runner notices `status ID` shows
constexpr std::int64_t kStatusRunning = 10;  // the running jobs `status ID` lists
// Above this many done shear jobs `status ID` shows no discard summary (it reads every result).
constexpr std::int64_t kStatusDiscardJobs = 20000;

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

int Status(std::optional<std::int64_t> id, bool as_json, bool archived, const Target& t) {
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
        "status", t, archived ? "/api/campaigns?archived=1" : "/api/campaigns",
        [&](store::Store& s) -> base::Result<json> {
          auto all = service::CampaignList(s, archived);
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
      std::cout << (archived ? "no archived campaigns\n" : "no campaigns\n");
      return 0;
    }
    PrintCampaignHeader();
    for (const auto& c : out["campaigns"]) PrintCampaignLine(c);
  }
  return 0;
}

}  // namespace

void AddStatusCommand(CLI::App& app, int& exit_code) {
  auto id = std::make_shared<std::optional<std::int64_t>>();
  auto as_json = std::make_shared<bool>(false);
  auto t = std::make_shared<Target>();
  CLI::App* cmd = app.add_subcommand("status", "campaigns, or one campaign, and their progress");
  cmd->add_option("ID", *id, "a campaign id");
  auto archived = std::make_shared<bool>(false);
  cmd->add_flag("--json", *as_json, "JSON output");
  cmd->add_flag("--archived", *archived,
                "list the archived campaigns (grainsweep archive) instead of the others");
  AddTargetOptionsTo(cmd, *t);
  cmd->callback(
      [id, as_json, archived, t, &exit_code] { exit_code = Status(*id, *as_json, *archived, *t); });
}

}  // namespace gs::cli
