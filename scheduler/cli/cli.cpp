#include "cli/cli.h"

#include <algorithm>
#include <csignal>
#include <exception>
#include <iostream>
#include <optional>
#include <string_view>
#include <vector>

#include "cli/commands.h"
#include "dem/version.h"
#include "graph/graph.h"

#ifndef GS_VERSION
#define GS_VERSION "unknown"
#endif

namespace gs::cli {
namespace {

// Edits between a and b, a swap of neighbours counting one ("stauts" is one from "status").
std::size_t EditDistance(std::string_view a, std::string_view b) {
  std::vector<std::vector<std::size_t>> d(a.size() + 1, std::vector<std::size_t>(b.size() + 1));
  for (std::size_t i = 0; i <= a.size(); ++i) d[i][0] = i;
  for (std::size_t j = 0; j <= b.size(); ++j) d[0][j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t cost = a[i - 1] == b[j - 1] ? 0 : 1;
      d[i][j] = std::min({d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + cost});
      if (i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1]) {
        d[i][j] = std::min(d[i][j], d[i - 2][j - 2] + 1);
      }
    }
  }
  return d[a.size()][b.size()];
}

// The candidate nearest to `word`, or "" when none is near (at most a third of it differs, or
// `word` begins it: "--worker" -> "--workers").
std::string Nearest(std::string_view word, const std::vector<std::string>& candidates) {
  std::string best;
  std::size_t best_distance = word.size() / 3 + 1;
  for (const std::string& c : candidates) {
    const std::size_t dist = c.rfind(word, 0) == 0 ? 1 : EditDistance(word, c);
    if (dist < best_distance || (dist == best_distance && best.empty())) {
      best = c;
      best_distance = dist;
    }
  }
  return best_distance <= word.size() / 3 + 1 ? best : "";
}

std::vector<std::string> SubcommandNames(CLI::App& app) {
  std::vector<std::string> out;
  for (const CLI::App* sub : app.get_subcommands({})) out.push_back(sub->get_name());
  return out;
}

std::vector<std::string> LongOptionNames(const CLI::App& cmd) {
  std::vector<std::string> out;
  for (const CLI::Option* o : cmd.get_options()) {
    for (const std::string& name : o->get_lnames()) out.push_back("--" + name);
  }
  return out;
}

void PrintVersion() {
  std::cout << "grainsweep " << GS_VERSION << " (engine " << dem::EngineVersion() << ", commit "
            << dem::EngineCommit() << ")\n";
}

// `grainsweep runn ...`: the word, and the command it probably meant.
int UnknownCommand(CLI::App& app, const std::string& word) {
  std::cerr << "grainsweep: unknown command '" << word << "'";
  const std::string near = Nearest(word, SubcommandNames(app));
  if (!near.empty()) std::cerr << "; did you mean '" << near << "'?";
  std::cerr << "\nThe commands: ";
  const auto names = SubcommandNames(app);
  for (std::size_t i = 0; i < names.size(); ++i) std::cerr << (i ? ", " : "") << names[i];
  std::cerr << ". grainsweep help COMMAND says more.\n";
  return 2;
}

// Arguments CLI11 did not expect: an unknown option gets the nearest option of its command.
int Unexpected(CLI::App& app, const CLI::ParseError& e) {
  CLI::App* cmd = &app;
  for (CLI::App* sub : app.get_subcommands()) cmd = sub;
  const std::string prefix = "grainsweep" + (cmd == &app ? "" : " " + cmd->get_name()) + ": ";
  std::vector<std::string> extras = cmd->remaining();
  if (extras.empty()) extras = app.remaining();
  for (const std::string& arg : extras) {
    if (!arg.starts_with('-')) continue;
    const std::string name = arg.substr(0, arg.find('='));
    std::cerr << prefix << "unknown option " << name;
    const std::string near = Nearest(name, LongOptionNames(*cmd));
    if (!near.empty()) std::cerr << "; did you mean " << near << "?";
    std::cerr << "\n(grainsweep help " << (cmd == &app ? "" : cmd->get_name())
              << " lists its options)\n";
    return 2;
  }
  std::cerr << prefix << e.what() << "\n";
  return 2;
}

// "an integer" for an option of integers, "a number" for one of reals.
std::string KindOfValue(const CLI::Option* o) {
  const std::string type = o == nullptr ? "" : o->get_type_name();
  if (type.find("INT") != std::string::npos) return "an integer";
  if (type.find("FLOAT") != std::string::npos || type.find("POSITIVE") != std::string::npos) {
    return "a number";
  }
  return "a valid value";
}

// ": its description" of the option `name` of cmd, or "".
std::string Described(const CLI::App& cmd, const std::string& name) {
  const CLI::Option* o = cmd.get_option_no_throw(name);
  return o == nullptr || o->get_description().empty() ? "" : " (" + o->get_description() + ")";
}

// CLI11's refusals said in this program's words: a missing argument or value, a value of the
// wrong kind, two options that exclude each other.
std::string InOurWords(const CLI::App& cmd, const CLI::ParseError& e) {
  const std::string what = e.what();
  if (dynamic_cast<const CLI::RequiredError*>(&e) != nullptr) {
    const std::size_t at = what.find(" is required");
    if (at != std::string::npos) {
      const std::string name = what.substr(0, at);
      return name + " is missing" + Described(cmd, name);
    }
  }
  if (dynamic_cast<const CLI::ArgumentMismatch*>(&e) != nullptr) {
    const std::string name = what.substr(0, what.find(':'));
    if (what.find(" missing") != std::string::npos) {
      return name + " needs a value" + Described(cmd, name);
    }
    return name + ": more values than it takes" + Described(cmd, name);
  }
  if (dynamic_cast<const CLI::ConversionError*>(&e) != nullptr) {
    const std::string prefix = "Could not convert: ";
    const std::size_t eq = what.find(" = ");
    if (what.rfind(prefix, 0) == 0 && eq != std::string::npos) {
      const std::string name = what.substr(prefix.size(), eq - prefix.size());
      return name + ": '" + what.substr(eq + 3) + "' is not " +
             KindOfValue(cmd.get_option_no_throw(name)) + Described(cmd, name);
    }
  }
  if (dynamic_cast<const CLI::ExcludesError*>(&e) != nullptr) {
    const std::size_t at = what.find(" excludes ");
    if (at != std::string::npos) {
      return what.substr(0, at) + " and " + what.substr(at + 10) + " cannot go together: give one";
    }
  }
  return what;
}

// A refused command line: the message, and where to read more. Exit status 2.
int Refused(CLI::App& app, const CLI::ParseError& e) {
  const CLI::App* cmd = &app;
  for (const CLI::App* sub : app.get_subcommands()) cmd = sub;
  const std::string name = cmd == &app ? "" : cmd->get_name();
  std::cerr << "grainsweep" << (name.empty() ? "" : " " + name) << ": " << InOurWords(*cmd, e)
            << "\n(grainsweep help " << name << " says more)\n";
  return 2;
}

void AddCommands(CLI::App& app, int& exit_code, const Hooks& hooks) {
  app.require_subcommand(1);
  app.fallthrough(false);
  AddSimulateCommand(app, exit_code);
  AddBenchCommand(app, exit_code);
  AddPlanCommand(app, exit_code);
  AddFitCommand(app, exit_code);
  AddRunCommand(app, exit_code, hooks);
  AddServeCommand(app, exit_code, hooks);
  AddSubmitCommand(app, exit_code);
  AddStatusCommand(app, exit_code);
  AddControlCommands(app, exit_code);
  AddFitsCommand(app, exit_code);
  AddVerifyCommand(app, exit_code);
  AddExportCommand(app, exit_code);
  AddExtendCommand(app, exit_code);
  AddExportPackingCommand(app, exit_code);
  AddFiguresCommand(app, exit_code);
  AddWorkerCommand(app, exit_code, hooks);
  app.footer(
      "Exit status: 0 success; 2 bad usage or invalid input (the message names the field or "
      "option); 1 a runtime failure (a database, a file, the network); fit: " +
      std::to_string(kNothingFitted) +
      " when no group of the table could be fitted; worker: 3 when its daemon stayed out of "
      "reach.\ngrainsweep help COMMAND says more of each command.\n");
}

// What is answered before CLI11 parses anything: no command, --version, help [COMMAND], and a
// misspelt command. Returns the exit status, or nullopt to parse.
std::optional<int> AnswerBeforeParsing(CLI::App& app, int argc, char** argv) {
  const std::vector<std::string> names = SubcommandNames(app);
  if (argc < 2) {
    std::cerr << app.help() << "\ngrainsweep: a command is required\n";
    return 2;
  }
  const std::string first = argv[1];
  if (first == "--version" || first == "-V" || first == "version") {
    PrintVersion();
    return 0;
  }
  if (first == "help") {
    if (argc < 3) {
      std::cout << app.help();
      return 0;
    }
    const std::string what = argv[2];
    if (std::find(names.begin(), names.end(), what) == names.end()) {
      return UnknownCommand(app, what);
    }
    std::cout << app.get_subcommand(what)->help();
    return 0;
  }
  if (!first.starts_with('-') && std::find(names.begin(), names.end(), first) == names.end()) {
    return UnknownCommand(app, first);
  }
  return std::nullopt;
}

// Parses and runs the command (its callback sets exit_code); parse errors exit 2.
int Parse(CLI::App& app, int argc, char** argv, const int& exit_code) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::ExtrasError& e) {
    return Unexpected(app, e);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() != 0) return Refused(app, e);
    return app.exit(e);  // --help
  } catch (const std::exception& e) {
    std::cerr << "grainsweep: " << e.what() << "\n";
    return 1;
  }
  return exit_code;
}

}  // namespace

int Main(int argc, char** argv, const Hooks& hooks) {
  // Past a file size limit a write then fails with EFBIG, reported like a full disk, instead of
  // killing the process.
  std::signal(SIGXFSZ, SIG_IGN);
  graph::SetKeyNamespace(hooks.runner_version);
  CLI::App app{"grainsweep: oscillatory-shear sweeps of 2D granular packings", "grainsweep"};
  int exit_code = 0;
  AddCommands(app, exit_code, hooks);
  if (auto answered = AnswerBeforeParsing(app, argc, argv)) return *answered;
  return Parse(app, argc, argv, exit_code);
}

}  // namespace gs::cli
