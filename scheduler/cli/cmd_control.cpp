// grainsweep cancel | resume | archive | unarchive ID: a campaign's jobs stopped or queued
// again, or the campaign hidden from the listings or listed again.
#include <iostream>
#include <memory>
#include <string>

#include "api/client.h"
#include "cli/campaigns.h"
#include "cli/commands.h"
#include "cli/shared.h"
#include "service/service.h"
#include "service/views.h"

namespace gs::cli {
namespace {

using nlohmann::json;

// A change to a campaign: the service call, the API route's last word, and what it says.
struct Change {
  const char* name;  // the command and the route: POST /api/campaigns/ID/NAME
  const char* description;
  base::Status (*apply)(store::Store&, std::int64_t, const std::string&);
  const char* done;  // "campaign ID (NAME) " + done + "\n"; "{id}" is the campaign's id
};

constexpr Change kChanges[] = {
    {"cancel", "cancel a campaign: running jobs stop at their next checkpoint", service::Cancel,
     "cancelled: its pending jobs will not run, and its running ones stop at their next "
     "checkpoint (grainsweep resume {id} undoes it)"},
    {"resume", "re-queue a campaign's unfinished, cancelled and failed jobs", service::Resume,
     "resumed: its failed and cancelled jobs are pending again (run or serve runs them)"},
    {"archive",
     "hide a campaign from status and the status page; its jobs and results are kept, for "
     "other campaigns may share them",
     service::Archive,
     "archived: status and the status page no longer list it; its jobs and results are kept "
     "(status --archived lists it, grainsweep unarchive {id} brings it back)"},
    {"unarchive", "list an archived campaign again", service::Unarchive,
     "unarchived: status and the status page list it again"},
};

std::string Said(const Change& change, std::int64_t id) {
  std::string text = change.done;
  if (const std::size_t at = text.find("{id}"); at != std::string::npos) {
    text.replace(at, 4, std::to_string(id));
  }
  return text;
}

int Apply(const Change& change, std::int64_t id, bool as_json, const Target& t) {
  const std::string cmd = change.name;
  json out;
  if (!t.server.empty()) {
    auto client = ClientOf(t);
    if (!client.ok()) return Report(cmd, client.status());
    auto reply = (*client)->Post("/api/campaigns/" + std::to_string(id) + "/" + cmd, "");
    if (!reply.ok()) return Report(cmd, reply.status());
    if (reply->status != 200) {
      std::cerr << "grainsweep " << cmd << ": " << api::ReplyError(*reply) << "\n";
      return ExitStatusOfHttp(reply->status);
    }
    out = reply->json;
  } else {
    auto opened = OpenExistingStore(t.db);  // no campaign to change in a new database
    if (opened.ok()) opened = OpenStore(t.db, true);
    if (!opened.ok()) return Report(cmd, opened.status());
    store::Store& s = **opened;
    if (base::Status done = change.apply(s, id, "grainsweep " + cmd); !done.ok()) {
      return Report(cmd, done);
    }
    auto status = service::CampaignStatus(s, id);
    if (!status.ok()) return Report(cmd, status.status());
    out = std::move(*status);
    service::AddHolders(s, out);
  }
  if (as_json) {
    std::cout << out.dump(2) << "\n";
    return 0;
  }
  std::cout << "campaign " << id << " (" << out.value("name", std::string()) << ") "
            << Said(change, id) << "\n";
  PrintCampaignHeader();
  PrintCampaignLine(out);
  const json& jobs = out["jobs"];
  if (cmd == "archive" && jobs.value("pending", 0LL) + jobs.value("running", 0LL) > 0) {
    std::cout << "its pending and running jobs still run: grainsweep cancel " << id
              << " stops them\n";
  }
  return 0;
}

}  // namespace

void AddControlCommands(CLI::App& app, int& exit_code) {
  for (const Change& change : kChanges) {
    auto id = std::make_shared<std::int64_t>(0);
    auto t = std::make_shared<Target>();
    auto as_json = std::make_shared<bool>(false);
    CLI::App* cmd = app.add_subcommand(change.name, change.description);
    cmd->add_option("ID", *id, "the campaign id")->required();
    cmd->add_flag("--json", *as_json, "JSON output: the campaign's status afterwards");
    AddTargetOptionsTo(cmd, *t);
    cmd->callback(
        [&change, id, as_json, t, &exit_code] { exit_code = Apply(change, *id, *as_json, *t); });
  }
}

}  // namespace gs::cli
