// What the campaign commands (run, serve, submit, status, cancel, resume, fits) share: their
// database, the stop signals of the processes that work (run, serve), and the campaign lines
// the listings print.
#pragma once

#include <CLI/CLI.hpp>
#include <functional>
#include <memory>
#include <string>

#include "base/status.h"
#include "cli/shared.h"
#include "nlohmann/json.hpp"
#include "store/store.h"

namespace gs::cli {

// `write`: the command changes the database, so a file it could only read is refused here, by
// name, rather than failing at every write later.
// A command that only reads (`write` false) never creates the database: "no database at PATH".
base::Result<std::unique_ptr<store::Store>> OpenStore(const std::string& path, bool write);

// The store of a command that will write results (run, serve): refused when SQLite finds the
// file damaged, so that no number is served or added from a database that lost pages.
base::Result<std::unique_ptr<store::Store>> OpenCheckedStore(const std::string& path);

// SIGTERM, SIGINT and SIGHUP (a closed terminal or ssh session) all take the orderly path:
// running jobs write a checkpoint and go back to pending. StopRequested() says one came.
void InstallStopHandlers();
bool StopRequested();

// The refit at start-up of run and serve: fits stored by a binary with other fitting rules.
void RefitStaleFits(store::Store& store);

// Seconds between a job's checkpoints, for run and serve (and worker, cmd_worker.cpp).
void AddCheckpointOption(CLI::App* cmd, double& seconds);

// GET `path` from the server, or compute `local` from the database; returns the exit status.
int Show(const std::string& cmd, const Target& t, const std::string& path,
         const std::function<base::Result<nlohmann::json>(store::Store&)>& local,
         nlohmann::json& out);

void PrintFits(const nlohmann::json& fits, bool as_json);
// The campaign table of status, cancel and resume: its header, and one campaign's line.
void PrintCampaignHeader();
void PrintCampaignLine(const nlohmann::json& c);

}  // namespace gs::cli
