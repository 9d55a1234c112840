// The grainsweep binary: one subcommand per job (cli/commands.h). Exit status 0 success,
// 2 bad usage or invalid input, 1 runtime failure.
#include <exception>
#include <iostream>

#include "cli/commands.h"

int main(int argc, char** argv) {
  CLI::App app{"grainsweep: oscillatory-shear sweeps of 2D granular packings"};
  app.require_subcommand(1);
  app.fallthrough(false);
  int exit_code = 0;
  gs::cli::AddSimulateCommand(app, exit_code);
  gs::cli::AddBenchCommand(app, exit_code);
  gs::cli::AddFitCommand(app, exit_code);
  gs::cli::AddCampaignCommands(app, exit_code);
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
