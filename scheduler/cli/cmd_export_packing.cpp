// grainsweep export-packing JOB --format lammps -o FILE: a prepared packing, or the state in a
// job's checkpoint, as a LAMMPS data file (dem/lammps_data.h), so that LAMMPS can continue it.
// JOB is a job id (the job's packing, its parameters read from --db or --server), a job spec, a
// preparation key, or a .state file or checkpoint.
#include <fstream>
#include <iostream>
#include <memory>
#include <string>

#include "api/client.h"
#include "base/durable_file.h"
#include "cli/commands.h"
#include "cli/shared.h"
#include "dem/lammps_data.h"
#include "runner/runner.h"
#include "spec/spec.h"
#include "store/store.h"

namespace gs::cli {
namespace {

struct ExportPackingOptions {
  std::string source;
  std::string format = "lammps";
  std::string out;
  std::string data = kDefaultData;
  Target target;  // where a job id's parameters are
};

bool IsJobId(const std::string& s) {
  return !s.empty() && s.size() <= 18 && s.find_first_not_of("0123456789") == std::string::npos;
}

// The parameters of job `id`, from the database or the server.
base::Result<dem::JobParams> JobParamsOf(const Target& t, std::int64_t id) {
  std::string params_json;
  if (!t.server.empty()) {
    auto client = ClientOf(t);
    if (!client.ok()) return client.status();
    auto reply = (*client)->Get("/api/jobs/" + std::to_string(id));
    if (!reply.ok()) return reply.status();
    if (reply->status == 404) {
      return base::Status::NotFound("job " + std::to_string(id) + " does not exist on " + t.server);
    }
    if (reply->status != 200) return base::Status::IOError(api::ReplyError(*reply));
    params_json = reply->json.value("params", nlohmann::json()).dump();
  } else {
    auto opened = OpenExistingStore(t.db);
    if (!opened.ok()) return opened.status();
    auto job = (*opened)->GetJob(id);
    if (!job.ok()) {
      if (job.status().code() != base::StatusCode::kNotFound) return job.status();
      return base::Status::NotFound("job " + std::to_string(id) + " does not exist in " + t.db);
    }
    params_json = job->params_json;
  }
  auto params = ParseJobSpecText(params_json);
  if (!params.ok()) {
    return base::Status::Corruption("job " + std::to_string(id) +
                                    ": its stored parameters do not parse");
  }
  return params.value;
}

bool IsKey(const std::string& s) {
  return s.size() == 64 && s.find_first_not_of("0123456789abcdef") == std::string::npos;
}

// A job spec or a preparation key names a packing in DATA/prepared; anything else is a file.
base::Result<std::string> StatePath(const ExportPackingOptions& o, std::string* title) {
  if (IsJobId(o.source) && !base::FileExists(o.source)) {
    auto params = JobParamsOf(o.target, std::stoll(o.source));
    if (!params.ok()) return params.status();
    const std::string key = PrepKey(*params);
    *title = "grainsweep prepared packing " + key + " (job " + o.source + ")";
    return o.data + "/prepared/" + key + ".state";
  }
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

// What a failed read of `path` means: a packing not prepared yet, a file that is not there,
// or the reader's reason.
std::string WhyNoWorld(const ExportPackingOptions& o, const std::string& path,
                       const base::Status& s) {
  if (s.code() != base::StatusCode::kNotFound) return path + ": " + s.message();
  if (path != o.source) {
    return o.source + ": its packing is not prepared yet (no " + path +
           "): run or simulate it first, or give --data the data directory it was run with";
  }
  return "no file " + o.source +
         " (JOB is a job id, a job spec, a preparation key, a .state file or a checkpoint)";
}

int RunExportPacking(const ExportPackingOptions& o) {
  std::string title;
  auto path = StatePath(o, &title);
  if (!path.ok()) {
    return Report("export-packing", path.status());
  }
  auto world = ReadStoredWorld(*path);
  if (!world.ok()) {
    std::cerr << "grainsweep export-packing: " << WhyNoWorld(o, *path, world.status()) << "\n";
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
  cmd->add_option("JOB", o->source,
                  "a job id (with --db or --server: the job's packing in DATA/prepared), a job "
                  "spec or a preparation key (the same), a prepared .state file or a job's "
                  "checkpoint")
      ->required();
  cmd->add_option("--format", o->format, "output format")
      ->check(CLI::IsMember({"lammps"}))
      ->capture_default_str();
  cmd->add_option("-o,--out,--lammps", o->out,
                  "output file (default: standard output); --lammps FILE is DESIGN.md's form");
  cmd->add_option("--data", o->data, "data directory of a job's packing")->capture_default_str();
  AddTargetOptionsTo(cmd, o->target);
}

}  // namespace gs::cli
