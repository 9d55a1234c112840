#include "cli/cli.h"

#include <csignal>
#include <exception>
#include <iostream>

#include "cli/commands.h"
#include "store/submit.h"

namespace gs::cli {

int Main(int argc, char** argv, const Hooks& hooks) {
  // Past a file size limit a write then fails with EFBIG, reported like a full disk, instead of
  // killing the process.
  std::signal(SIGXFSZ, SIG_IGN);
  store::SetKeyNamespace(hooks.runner_version);
  CLI::App app{"grainsweep: oscillatory-shear sweeps of 2D granular packings"};
  app.require_subcommand(1);
  app.fallthrough(false);
  int exit_code = 0;
  AddSimulateCommand(app, exit_code);
  AddBenchCommand(app, exit_code);
  AddFitCommand(app, exit_code);
  AddCampaignCommands(app, exit_code, hooks);
  AddVerifyCommand(app, exit_code);
  AddExportCommand(app, exit_code);
  AddExtendCommand(app, exit_code);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  } catch (const std::exception& e) {
    std::cerr << "grainsweep: " << e.what() << "\n";
    return 1;
  }
  return exit_code;
}

}  // namespace gs::cli
