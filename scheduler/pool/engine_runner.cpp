#include <filesystem>
#include <system_error>

#include "pool/job_runner.h"
#include "spec/spec.h"

namespace gs::pool {

namespace fs = std::filesystem;

JobRunner EngineRunner() {
  return {RunPreparation, RunJob};
}

JobPaths PathsOf(const std::string& data_dir, const std::string& job_key) {
  return {(fs::path(data_dir) / "jobs" / job_key).string(),
          (fs::path(data_dir) / "prepared").string()};
}

RunResult RunStoredJob(const JobRunner& runner, bool is_prep, const std::string& params_json,
                       const JobPaths& paths, const CheckpointPolicy& policy,
                       const RunControl& control) {
  RunResult out;
  auto params = ParseJobSpecText(params_json);
  if (!params.ok()) {
    out.status = base::Status::InvalidArgument("stored parameters do not parse: " +
                                               FormatProblems(params.problems));
    return out;
  }
  std::error_code ec;
  fs::create_directories(paths.job_dir, ec);
  if (!ec) fs::create_directories(paths.prepared_dir, ec);
  if (ec) {
    out.status = base::Status::IOError("create " + paths.job_dir + ": " + ec.message());
    return out;
  }
  try {
    auto r = (is_prep ? runner.prepare : runner.shear)(params.value, paths, policy, control);
    out.status = r.status();
    if (r.ok()) out.output = std::move(r).value();
  } catch (const std::exception& e) {
    out.status = base::Status::Internal(std::string("exception: ") + e.what());
  } catch (...) {
    out.status = base::Status::Internal("unknown exception");
  }
  return out;
}

}  // namespace gs::pool
