// grainsweep extend ID SPEC.json [--db F | --server URL]: grows campaign ID in place to the
// spec's grid (service::Extend), reusing every job that is stored; the fits of the groups
// that gained jobs are computed again once those are complete.
#include <fstream>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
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
  std::string text;
  {
    std::ifstream in(o.spec_file, std::ios::binary);
    if (!in) {
      std::cerr << "grainsweep extend: cannot read " << o.spec_file << "\n";
      return 2;
    }
    std::stringstream s;
    s << in.rdbuf();
    text = s.str();
  }
  if (!o.target.server.empty()) {
    auto client = ClientOf(o.target);
    if (!client.ok()) return Report("extend", client.status());
    auto reply = (*client)->Post("/api/campaigns/" + std::to_string(o.id) + "/extend", text);
    if (!reply.ok()) return Report("extend", reply.status());
    if (reply->status != 200) {
      std::cerr << "grainsweep extend: " << api::ReplyError(*reply) << "\n";
      return ExitStatusOfHttp(reply->status);
    }
    PrintExtended(reply->json, o.as_json);
    return 0;
  }
  auto spec = ParseSweepSpecText(text);
  if (!spec.ok()) {
    std::cerr << "grainsweep extend: invalid sweep spec " << o.spec_file << ":\n";
    for (const Problem& p : spec.problems) {
      std::cerr << "  " << (p.field.empty() ? "(document)" : p.field) << ": " << p.reason << "\n";
    }
    return 2;
  }
  auto opened = OpenExistingStore(o.target.db);
  if (!opened.ok()) return Report("extend", opened.status());
  if (base::Status w = store::CheckWritable(o.target.db); !w.ok()) return Report("extend", w);
  store::Store& store = **opened;
  auto extended = service::Extend(store, o.id, spec.value);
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
  auto o = std::make_shared<ExtendOptions>();
  CLI::App* cmd =
      app.add_subcommand("extend", "add a spec's grid points to campaign ID, reusing what is done");
  cmd->add_option("ID", o->id, "the campaign id")->required();
  cmd->add_option("SPEC.json", o->spec_file,
                  "the campaign's spec with more grid points (the same protocol)")
      ->required();
  cmd->add_flag("--json", o->as_json, "JSON output");
  AddTargetOptionsTo(cmd, o->target);
  cmd->callback([o, &exit_code] { exit_code = Extend(*o); });
}

}  // namespace gs::cli
