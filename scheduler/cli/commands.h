// The subcommands of the grainsweep binary, one registration function each.
//
// Each Add*Command registers its subcommand(s) on `app`; when the subcommand runs, its callback
// stores the process exit status in `exit_code`: 0 success, 2 bad usage or invalid input
// (message on stderr naming the field), 1 runtime failure.
#pragma once

#include <CLI/CLI.hpp>

#include "cli/cli.h"

namespace gs::cli {

void AddSimulateCommand(CLI::App& app, int& exit_code);  // cmd_simulate.cpp
void AddBenchCommand(CLI::App& app, int& exit_code);     // cmd_bench.cpp
void AddPlanCommand(CLI::App& app, int& exit_code);      // cmd_plan.cpp
void AddFitCommand(CLI::App& app, int& exit_code);       // cmd_fit.cpp
// The campaign commands; run and serve work with hooks.runner.
void AddRunCommand(CLI::App& app, int& exit_code, const Hooks& hooks);    // cmd_run.cpp
void AddServeCommand(CLI::App& app, int& exit_code, const Hooks& hooks);  // cmd_serve.cpp
void AddSubmitCommand(CLI::App& app, int& exit_code);                     // cmd_submit.cpp
void AddStatusCommand(CLI::App& app, int& exit_code);                     // cmd_status.cpp
void AddControlCommands(CLI::App& app, int& exit_code);       // cancel, resume: cmd_control.cpp
void AddFitsCommand(CLI::App& app, int& exit_code);           // cmd_fits.cpp
void AddVerifyCommand(CLI::App& app, int& exit_code);         // cmd_verify.cpp
void AddExportCommand(CLI::App& app, int& exit_code);         // cmd_export.cpp
void AddExtendCommand(CLI::App& app, int& exit_code);         // cmd_extend.cpp
void AddExportPackingCommand(CLI::App& app, int& exit_code);  // cmd_export_packing.cpp
void AddFiguresCommand(CLI::App& app, int& exit_code);        // cmd_figures.cpp
// worker: a daemon's jobs over HTTP, run with hooks.runner
void AddWorkerCommand(CLI::App& app, int& exit_code, const Hooks& hooks);  // cmd_worker.cpp

}  // namespace gs::cli
