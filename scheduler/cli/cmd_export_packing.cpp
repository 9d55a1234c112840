// grainsweep export-packing JOB_OR_FILE --format lammps -o FILE: a prepared packing, or the state
// in a job's checkpoint, as a LAMMPS data file (dem/lammps_data.h), so that LAMMPS can continue it.
#include <fstream>
#include <iostream>
#include <memory>
#include <string>

#include "base/durable_file.h"
#include "cli/commands.h"
#include "cli/shared.h"
#include "dem/lammps_data.h"
#include "runner/runner.h"
#include "spec/spec.h"

namespace gs::cli {
namespace {

struct ExportPackingOptions {
  std::string source;
  std::string format = "lammps";
  std::string out;
  std::string data = "grainsweep-data";
};

bool IsKey(const std::string& s) {
  return s.size() == 64 && s.find_first_not_of("0123456789abcdef") == std::string::npos;
}

// A job spec or a preparation key names a packing in DATA/prepared; anything else is a file.
base::Result<std::string> StatePath(const ExportPackingOptions& o, std::string* title) {
  if (o.source.ends_with(".json")) {
    auto text = base::ReadWholeFile(o.source);
    if (!text.ok()) return text.status();
    const auto job = ParseJobSpecText(*text);
    if (!job.ok()) return base::Status::InvalidArgument(FormatProblems(job.problems));
    const std::string key = PrepKey(job.value);
    *title = "grainsweep prepared packing " + key;
    return o.data + "/prepared/" + key + ".state";
  }
  if (IsKey(o.source) && !base::FileExists(o.source)) {
    *title = "grainsweep prepared packing " + o.source;
    return o.data + "/prepared/" + o.source + ".state";
  }
  *title = "grainsweep state of " + o.source;
  return o.source;
}

int RunExportPacking(const ExportPackingOptions& o) {
  std::string title;
  auto path = StatePath(o, &title);
  if (!path.ok()) {
    std::cerr << "grainsweep export-packing: " << path.status().message() << "\n";
    return path.status().code() == base::StatusCode::kInvalidArgument ? 2 : 1;
  }
  auto world = ReadStoredWorld(*path);
  if (!world.ok()) {
    std::cerr << "grainsweep export-packing: " << *path << ": " << world.status().message() << "\n";
    return world.status().code() == base::StatusCode::kNotFound ? 2 : 1;
  }
  const std::string text = dem::FormatLammpsData(dem::LammpsDataOfWorld(*world, title));
  if (o.out.empty() || o.out == "-") {
    std::cout << text;
    return 0;
  }
  const std::string tmp = o.out + ".tmp";
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    f << text;
    if (!f.flush()) {
      std::cerr << "grainsweep export-packing: cannot write " << tmp << "\n";
      return 1;
    }
  }
  if (auto s = base::RenameDurably(tmp, o.out); !s.ok()) {
    std::cerr << "grainsweep export-packing: " << s.message() << "\n";
    return 1;
  }
  return 0;
}

}  // namespace

void AddExportPackingCommand(CLI::App& app, int& exit_code) {
  auto [cmd, o] = AddCommand<ExportPackingOptions>(
      app, "export-packing", "a prepared packing or a checkpoint's state as a LAMMPS data file",
      exit_code, RunExportPacking);
  cmd->add_option("JOB_OR_FILE", o->source,
                  "a job spec or a preparation key (its packing in DATA/prepared), a prepared "
                  ".state file or a job's checkpoint")
      ->required();
  cmd->add_option("--format", o->format, "output format")
      ->check(CLI::IsMember({"lammps"}))
      ->capture_default_str();
  cmd->add_option("-o,--out,--lammps", o->out,
                  "output file (default: standard output); --lammps FILE is DESIGN.md's form");
  cmd->add_option("--data", o->data, "data directory of a job spec's packing")
      ->capture_default_str();
}

}  // namespace gs::cli
