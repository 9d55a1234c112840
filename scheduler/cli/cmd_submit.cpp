// grainsweep submit SPEC.json: a campaign into the database, or to a server; prints its id.
#include <algorithm>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <thread>

#include "api/client.h"
#include "cli/campaigns.h"
#include "cli/commands.h"
#include "cli/shared.h"
#include "plan/cost.h"
#include "plan/speed.h"
#include "service/service.h"
#include "spec/spec.h"

namespace gs::cli {
namespace {

using nlohmann::json;

// {"id", "created", "jobs", "jobs_new", "warning"?}, as the API's reply to a submission. The
// same spec again is its campaign, with nothing to estimate; the warning goes to stderr.
void PrintSubmitted(const json& r, bool as_json) {
  if (r["warning"].is_string()) {
    std::cerr << "grainsweep submit: warning: " << r["warning"].get<std::string>() << "\n";
  }
  if (as_json) {
    std::cout << r.dump(2) << "\n";
    return;
  }
  const std::int64_t id = r.value("id", 0LL);
  if (!r.value("created", false)) {
    std::cout << "campaign " << id
              << " was submitted before with this spec: it is that campaign, nothing is added ("
              << r.value("jobs", 0LL) << " jobs; grainsweep status " << id << " follows it)\n";
    return;
  }
  std::cout << "campaign " << id << " submitted: " << r.value("jobs", 0LL) << " jobs, "
            << r.value("jobs_new", 0LL) << " new (grainsweep status " << id << " follows it)\n";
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
    if (!client.ok()) return Report("submit", client.status());
    auto reply = (*client)->Post("/api/campaigns", *text);
    if (!reply.ok()) return Report("submit", reply.status());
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
  if (!opened.ok()) return Report("submit", opened.status());
  auto submitted = service::Submit(**opened, *spec);
  if (!submitted.ok()) return Report("submit", submitted.status());
  // The estimate the API's reply carries, on this machine's cores (run's default workers).
  const plan::Speed speed = plan::MeasuredSpeed(kDefaultData);
  const int cores = std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  json submitted_json = service::SubmittedJson(*submitted);
  submitted_json["estimate"] = speed.particle_steps_per_s > 0
                                   ? plan::EstimateJson(plan::EstimateCost(*spec, speed, cores))
                                   : json(nullptr);
  PrintSubmitted(submitted_json, as_json);
  return 0;
}

}  // namespace

void AddSubmitCommand(CLI::App& app, int& exit_code) {
  auto spec = std::make_shared<std::string>();
  auto t = std::make_shared<Target>();
  auto as_json = std::make_shared<bool>(false);
  CLI::App* cmd = app.add_subcommand("submit", "submit a campaign; prints its id");
  cmd->add_option("SPEC.json", *spec, "the sweep spec")->required();
  cmd->add_flag("--json", *as_json, "JSON output: {\"id\", \"created\", \"jobs\", \"jobs_new\"}");
  AddTargetOptionsTo(cmd, *t);
  cmd->callback([spec, as_json, t, &exit_code] { exit_code = Submit(*spec, *as_json, *t); });
}

}  // namespace gs::cli
