// grainsweep extend ID SPEC.json [--db F | --server URL]: grows campaign ID in place to the
// spec's grid (service::Extend), reusing every job that is stored; the fits of the groups
// that gained jobs are computed again once those are complete.
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "cli/commands.h"
#include "cli/shared.h"
#include "pool/fits.h"
#include "service/service.h"
#include "service/views.h"
#include "spec/spec.h"
#include "store/writable.h"

namespace gs::cli {
namespace {

using nlohmann::json;

struct ExtendOptions {
  std::int64_t id = 0;
  std::string spec_file;
  Target target;
  bool as_json = false;
};

void PrintExtended(const json& r, bool as_json) {
  if (as_json) {
    std::cout << r.dump(2) << "\n";
    return;
  }
  std::cout << "campaign " << r.value("id", 0LL) << " extended: " << r.value("jobs_added", 0LL)
            << " jobs added (" << r.value("jobs_new", 0LL) << " new, "
            << r.value("shear_jobs_done_already", 0LL) << " shear jobs done already), "
            << r.value("jobs", 0LL) << " jobs in all; " << r.value("groups_changed", 0LL)
            << " fit group(s) fitted again once complete\n";
}

int Extend(const ExtendOptions& o) {
  if (!o.target.server.empty()) {
    const std::optional<std::string> text = ReadSpecText("extend", o.spec_file);
    if (!text) return 2;
    auto client = ClientOf(o.target);
    if (!client.ok()) return Report("extend", client.status());
    auto reply = (*client)->Post("/api/campaigns/" + std::to_string(o.id) + "/extend", *text);
    if (!reply.ok()) return Report("extend", reply.status());
    if (reply->status != 200) {
      std::cerr << "grainsweep extend: " << api::ReplyError(*reply) << "\n";
      return ExitStatusOfHttp(reply->status);
    }
    PrintExtended(reply->json, o.as_json);
    return 0;
  }
  const std::optional<SweepSpec> spec = LoadSpec("extend", o.spec_file);
  if (!spec) return 2;
  auto opened = OpenExistingStore(o.target.db);
  if (!opened.ok()) return Report("extend", opened.status());
  if (base::Status w = store::CheckWritable(o.target.db); !w.ok()) return Report("extend", w);
  store::Store& store = **opened;
  auto extended = service::Extend(store, o.id, *spec);
  if (!extended.ok()) return Report("extend", extended.status());
  // Groups complete at once (every added job was done already) get their fit now.
  if (auto fitted = pool::FitCompleteGroups(store, CampaignFitter(), o.id); !fitted.ok()) {
    std::cerr << "grainsweep extend: storing the fits: " << fitted.status().message() << "\n";
  }
  PrintExtended(service::ExtendResultJson(*extended), o.as_json);
  return 0;
}

}  // namespace

void AddExtendCommand(CLI::App& app, int& exit_code) {
  auto [cmd, o] = AddCommand<ExtendOptions>(
      app, "extend", "add a spec's grid points to campaign ID, reusing what is done", exit_code,
      Extend);
  cmd->add_option("ID", o->id, "the campaign id")->required();
  cmd->add_option("SPEC.json", o->spec_file,
                  "the campaign's spec with more grid points (the same protocol)")
      ->required();
  cmd->add_flag("--json", o->as_json, "JSON output");
  AddTargetOptionsTo(cmd, o->target);
}

}  // namespace gs::cli
