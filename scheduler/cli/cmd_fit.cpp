// grainsweep fit TABLE.csv [--json]: the collapse fit of a table of moduli (gs::fit). Exits
// kNothingFitted (cli.h) when no group could be fitted, the table printed all the same.
#include <iostream>
#include <memory>
#include <string>

#include "cli/commands.h"
#include "cli/shared.h"
#include "fit/fit.h"

namespace gs::cli {
namespace {

struct FitCommandOptions {
  std::string table;
  bool json = false;
  double beta_min = 0.5, beta_max = 2.0;
  double relative_error = 0.05;
};

// No group, or none but cannot_fit ones.
bool NothingFitted(const nlohmann::json& groups) {
  if (!groups.is_array()) return true;
  for (const nlohmann::json& g : groups) {
    if (!g.is_object() || g.value("status", std::string()) != "cannot_fit") return false;
  }
  return true;
}

int RunFit(const FitCommandOptions& o) {
  if (!(o.beta_min < o.beta_max)) {
    std::cerr << "grainsweep fit: --beta-min must be below --beta-max\n";
    return 2;
  }
  auto points = fit::ReadModuliCsv(o.table, o.relative_error);
  if (!points.ok()) {
    std::cerr << "grainsweep fit: " << points.status().message() << "\n";
    return points.status().code() == base::StatusCode::kIOError ? 1 : 2;
  }
  fit::FitOptions options;
  options.beta_min = o.beta_min;
  options.beta_max = o.beta_max;
  options.default_relative_error = o.relative_error;
  nlohmann::json groups = fit::FitGroups(*points, options);
  if (o.json) {
    std::cout << groups.dump(2) << "\n";
  } else {
    std::cout << fit::FormatFitTable(groups);
  }
  if (NothingFitted(groups)) {
    std::cerr << "grainsweep fit: nothing could be fitted in " << o.table
              << " (each group's reason is above)\n";
    return kNothingFitted;
  }
  return 0;
}

}  // namespace

void AddFitCommand(CLI::App& app, int& exit_code) {
  auto [cmd, o] = AddCommand<FitCommandOptions>(app, "fit", "collapse fit of a table of moduli",
                                                exit_code, RunFit);
  cmd->add_option("TABLE.csv", o->table,
                  "columns pressure_hat,gamma0_eff,storage_modulus,loss_modulus; optionally "
                  "mu,omega_hat_over_2pi,N,storage_modulus_err,loss_modulus_err")
      ->required();
  cmd->add_flag("--json", o->json, "JSON output (a list of fit groups)");
  cmd->footer("Exit status " + std::to_string(kNothingFitted) +
              " when no group could be fitted (the table still says why), 2 for a table it "
              "cannot read as moduli, 1 when the file cannot be read.");
  cmd->add_option("--beta-min", o->beta_min, "lower end of the beta scan")->capture_default_str();
  cmd->add_option("--beta-max", o->beta_max, "upper end of the beta scan")->capture_default_str();
  cmd->add_option("--relative-error", o->relative_error,
                  "relative error assumed for points without an error column")
      ->check(PositiveReal())
      ->capture_default_str();
}

}  // namespace gs::cli
