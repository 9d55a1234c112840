// grainsweep cancel | resume ID: a campaign's jobs stopped, or queued again.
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

int Action(const std::string& cmd, std::int64_t id, bool as_json, const Target& t) {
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
    auto opened = OpenExistingStore(t.db);  // nothing to cancel or resume in a new database
    if (opened.ok()) opened = OpenStore(t.db, true);
    if (!opened.ok()) return Report(cmd, opened.status());
    store::Store& s = **opened;
    base::Status done = cmd == "cancel" ? service::Cancel(s, id, "grainsweep cancel")
                                        : service::Resume(s, id, "grainsweep resume");
    if (!done.ok()) return Report(cmd, done);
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
            << (cmd == "cancel" ? "cancelled: its pending jobs will not run, and its running ones "
                                  "stop at their next checkpoint (grainsweep resume "
                                : "resumed: its failed and cancelled jobs are pending again (")
            << (cmd == "cancel" ? std::to_string(id) + " undoes it)" : "run or serve runs them)")
            << "\n";
  PrintCampaignHeader();
  PrintCampaignLine(out);
  return 0;
}

}  // namespace

void AddControlCommands(CLI::App& app, int& exit_code) {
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
}

}  // namespace gs::cli
