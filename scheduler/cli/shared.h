// What several subcommands share: where a command's campaigns are (a database or a server), how
// a database is opened by a command that only reads, and exit statuses.
#pragma once

#include <CLI/CLI.hpp>
#include <memory>
#include <string>

#include "api/client.h"
#include "base/status.h"
#include "pool/fits.h"
#include "store/store.h"

namespace gs::cli {

struct Target {
  std::string server;  // http://host:port, or "" for the database
  std::string db = "grainsweep.db";
  std::string token_file;
};

// --server URL | --db FILE, and --token-file F.
void AddTargetOptionsTo(CLI::App* cmd, Target& t);

// The database of a command that only reads: never created. kNotFound "no database at PATH"
// when there is no file there (exit 2).
base::Result<std::unique_ptr<store::Store>> OpenExistingStore(const std::string& path);

// A client of t.server. kInvalidArgument when the URL has no http:// (or https://) scheme,
// saying so; the token file's errors otherwise.
base::Result<std::unique_ptr<api::ApiClient>> ClientOf(const Target& t);

// The fitter of the campaign commands: gs::fit::FitGroups over a group's results.
pool::Fitter CampaignFitter();

// Option checks whose messages say the range plainly: "--workers: 'abc' is not an integer in
// 0..1024". IntegerIn accepts integers in [lo, hi]; PositiveReal any finite number above 0.
CLI::Validator IntegerIn(long long lo, long long hi);
CLI::Validator PositiveReal();
// A finite number in [lo, hi], said as "'x' is not a number in lo..hi".
CLI::Validator RealIn(double lo, double hi);

// Exit status of a Status: invalid input and unknown ids 2, everything else 1.
int ExitStatusOf(const base::Status& s);
// Exit status of an HTTP reply's status code.
int ExitStatusOfHttp(int status);
// Prints "grainsweep CMD: message" on stderr and returns ExitStatusOf(s).
int Report(const std::string& cmd, const base::Status& s);

}  // namespace gs::cli
