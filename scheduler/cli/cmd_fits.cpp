// grainsweep fits ID: the fits of a campaign's groups, from the database or a server.
#include <iostream>
#include <memory>
#include <optional>
#include <string>

#include "cli/campaigns.h"
#include "cli/commands.h"
#include "cli/shared.h"
#include "fit/fit.h"
#include "pool/fits.h"
#include "service/fits.h"

namespace gs::cli {
namespace {

using nlohmann::json;

int Fits(std::int64_t id, bool as_json, const Target& t) {
  json out;
  int rc = Show(
      "fits", t, "/api/campaigns/" + std::to_string(id) + "/fits",
      [&](store::Store& s) -> base::Result<json> {
        // Complete groups whose final fit was never stored get it now, once.
        auto fitted = pool::FitCompleteGroups(s, CampaignFitter(), id);
        if (!fitted.ok()) return fitted.status();
        return service::CampaignFitsJson(s, id, CampaignFitter());
      },
      out);
  if (rc != 0) return rc;
  PrintFits(out, as_json);
  return 0;
}

}  // namespace

void AddFitsCommand(CLI::App& app, int& exit_code) {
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

}  // namespace gs::cli
