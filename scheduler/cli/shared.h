// What several subcommands share: where a command's campaigns are (a database or a server), how
// a database is opened by a command that only reads, and exit statuses.
#pragma once

#include <CLI/CLI.hpp>
#include <memory>
#include <optional>
#include <string>

#include "api/client.h"
#include "base/status.h"
#include "pool/fits.h"
#include "spec/spec.h"
#include "store/store.h"

namespace gs::cli {

// Where every command looks for the database and the data directory unless told.
inline constexpr const char* kDefaultDb = "grainsweep.db";
inline constexpr const char* kDefaultData = "grainsweep-data";

// A subcommand and the options it parses into: once they are parsed, exit_code = run(*options).
// The caller adds the subcommand's options to `cmd`.
template <class Options>
struct Command {
  CLI::App* cmd;
  std::shared_ptr<Options> options;
};
template <class Options>
Command<Options> AddCommand(CLI::App& app, const std::string& name, const std::string& description,
                            int& exit_code, int (*run)(const Options&)) {
  auto options = std::make_shared<Options>();
  CLI::App* cmd = app.add_subcommand(name, description);
  cmd->callback([options, run, &exit_code] { exit_code = run(*options); });
  return {cmd, options};
}

struct Target {
  std::string server;  // http://host:port, or "" for the database
  std::string db = kDefaultDb;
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

// The text of a spec file; on failure prints "grainsweep CMD: cannot read PATH" and returns
// nullopt (exit 2).
std::optional<std::string> ReadSpecText(const std::string& cmd, const std::string& path);
// Reads and parses SPEC.json; on problems prints them (naming the fields) and returns nullopt
// (exit 2). text_out, if given, receives the file's text.
std::optional<SweepSpec> LoadSpec(const std::string& cmd, const std::string& path,
                                  std::string* text_out = nullptr);

// Exit status of a Status: invalid input and unknown ids 2, everything else 1.
int ExitStatusOf(const base::Status& s);
// Exit status of an HTTP reply's status code.
int ExitStatusOfHttp(int status);
// Prints "grainsweep CMD: message" on stderr and returns ExitStatusOf(s).
int Report(const std::string& cmd, const base::Status& s);

}  // namespace gs::cli
