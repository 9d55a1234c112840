#include "common/fake_runner.h"

#include <chrono>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <system_error>
#include <thread>

#include "base/sha256.h"
#include "runner/job_files.h"
#include "spec/spec.h"

namespace gs::pool {
namespace {

namespace fs = std::filesystem;

base::Status WriteAtomically(const fs::path& path, const std::string& text) {
  std::error_code ec;
  fs::create_directories(path.parent_path(), ec);
  if (ec)
    return base::Status::IOError("create " + path.parent_path().string() + ": " + ec.message());
  fs::path tmp = path;
  tmp += ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out << text;
    out.flush();
    if (!out) return base::Status::IOError("write " + tmp.string());
  }
  fs::rename(tmp, path, ec);
  if (ec) return base::Status::IOError("rename " + tmp.string() + ": " + ec.message());
  return base::Status::Ok();
}

int ReadCheckpoint(const fs::path& path) {
  std::ifstream in(path);
  int step = 0;
  if (in >> step && step >= 0) return step;
  return 0;
}

// Runs `steps` steps of `duration / steps` each, checkpointing after each; with `gate`, waits
// at it after the first step.
base::Status FakeSteps(const JobPaths& paths, const RunControl& control,
                       const FakeRunnerOptions& options, const char* stage, FakeGate* gate) {
  const fs::path checkpoint = fs::path(paths.job_dir) / "checkpoint";
  const int steps = std::max(1, options.steps);
  int step = control.resume ? std::min(ReadCheckpoint(checkpoint), steps) : 0;
  if (step > 0 && control.notice) {
    control.notice("resumed from checkpoint at step " + std::to_string(step) + " of " +
                   std::to_string(steps));
  }
  const auto per_step = options.duration / steps;
  while (step < steps) {
    if (gate && step == 1) {
      GS_RETURN_IF_ERROR(WriteAtomically(fs::path(paths.job_dir) / "gate.reached", "1\n"));
      if (!gate->Pass(control.cancel)) {
        return base::Status::Aborted("cancelled at step " + std::to_string(step));
      }
    }
    if (control.cancel && control.cancel->load()) {
      return base::Status::Aborted("cancelled at step " + std::to_string(step));
    }
    // Sleep in slices so that a cancel is seen quickly.
    const auto until = std::chrono::steady_clock::now() + per_step;
    while (std::chrono::steady_clock::now() < until) {
      if (control.cancel && control.cancel->load()) break;
      std::this_thread::sleep_for(std::min<std::chrono::steady_clock::duration>(
          std::chrono::milliseconds(5), until - std::chrono::steady_clock::now()));
    }
    if (control.cancel && control.cancel->load()) {
      return base::Status::Aborted("cancelled at step " + std::to_string(step));
    }
    ++step;
    GS_RETURN_IF_ERROR(WriteAtomically(checkpoint, std::to_string(step) + "\n"));
    if (control.progress) {
      JobProgress p;
      p.stage = stage;
      p.fraction = static_cast<double>(step) / steps;
      p.steps_per_s = 1000.0;
      p.eta_s = std::chrono::duration<double>(per_step * (steps - step)).count();
      control.progress(p);
    }
  }
  return base::Status::Ok();
}

// A small deterministic perturbation in [-1, 1] from the parameters.
double Jitter(const dem::JobParams& job) {
  std::uint64_t h = 1469598103934665603ull;
  auto mix = [&h](std::uint64_t v) {
    h ^= v;
    h *= 1099511628211ull;
  };
  mix(job.seed);
  mix(static_cast<std::uint64_t>(job.N));
  mix(static_cast<std::uint64_t>(std::llround(std::log(job.pressure_hat) * 1e6)));
  mix(static_cast<std::uint64_t>(std::llround(std::log(job.gamma0_eff) * 1e6)));
  return static_cast<double>(h % 2001) / 1000.0 - 1.0;
}

}  // namespace

void FakeGate::Open() {
  base::MutexLock l(mu_);
  open_ = true;
  cv_.NotifyAll();
}

bool FakeGate::IsOpen() {
  if (!open_ && !open_file_.empty()) {
    std::error_code ec;
    open_ = fs::exists(open_file_, ec);
  }
  return open_;
}

bool FakeGate::Pass(const std::atomic<bool>* cancel) {
  ++reached_;
  ++held_;
  base::MutexLock l(mu_);
  // A cancel is an atomic, not a notification, and the file is no notification either: look at
  // both every few milliseconds.
  while (!IsOpen() && !(cancel && cancel->load())) cv_.WaitFor(mu_, std::chrono::milliseconds(5));
  --held_;
  return IsOpen();
}

nlohmann::json FakeResult(const dem::JobParams& job) {
  const double p = job.pressure_hat;
  const double x = job.gamma0_eff / p;
  const double g_res = 0.26 + 1.49 * std::sqrt(p);
  const double wiggle = 1.0 + 0.01 * Jitter(job);
  const double storage = wiggle * g_res / (1.0 + x / 1.5);
  const double loss = wiggle * g_res * 0.3 * x / (1.0 + x * x);
  nlohmann::json r = GridPointJson(job);
  r["storage_modulus"] = storage;
  r["loss_modulus"] = loss;
  r["storage_modulus_h1"] = storage * 0.99;
  r["loss_modulus_h1"] = loss * 0.99;
  r["phi_mean"] = 0.845;
  r["z_mean"] = 4.0;
  r["mu_macro"] = std::hypot(storage, loss) * job.gamma0_eff / p;
  r["coupled_stress_ratio_max"] = 0.01;
  r["engine_version"] = kFakeEngineVersion;
  return r;
}

namespace {

// The file of `name` at `path` as the runner reports it, after writing `text` there.
base::Result<OutputFile> WriteOutput(const std::string& name, const fs::path& path,
                                     const std::string& text) {
  GS_RETURN_IF_ERROR(WriteAtomically(path, text));
  return OutputFile{name, path.string(), base::Sha256Hex(text),
                    static_cast<std::uint64_t>(text.size())};
}

// result.json, job.h5 (bytes standing in for HDF5: nobody parses a fake's) and the manifest,
// as the real runner leaves them (runner/job_files.h), so that a daemon checks a fake worker's
// report as it checks a real one.
base::Result<JobOutput> FakeShearFiles(const JobPaths& paths, const nlohmann::json& result) {
  const fs::path dir(paths.job_dir);
  const std::string key = dir.filename().string();
  auto json_file = WriteOutput("result.json", dir / "result.json", result.dump(2) + "\n");
  if (!json_file.ok()) return json_file.status();
  auto h5 = WriteOutput("job.h5", dir / "job.h5", "fake job.h5 of " + key + "\n");
  if (!h5.ok()) return h5.status();
  Manifest m{key, kFakeEngineVersion, {*json_file, *h5}};
  GS_RETURN_IF_ERROR(WriteManifest((dir / "manifest").string(), m));
  auto manifest = DigestFile("manifest", (dir / "manifest").string());
  if (!manifest.ok()) return manifest.status();
  return JobOutput{result, {*json_file, *h5, *manifest}};
}

}  // namespace

JobRunner FakeRunner(FakeRunnerOptions options) {
  JobRunner r;
  r.prepare = [options](const dem::JobParams& job, const JobPaths& paths, const CheckpointPolicy&,
                        const RunControl& control) -> base::Result<JobOutput> {
    GS_RETURN_IF_ERROR(FakeSteps(paths, control, options, "compression", nullptr));
    GS_RETURN_IF_ERROR(WriteAtomically(fs::path(paths.job_dir) / "prepared.done", "ok\n"));
    // Where the real runner leaves a packing: prepared/<prep key>.state and .h5.
    const fs::path stem = fs::path(paths.prepared_dir) / PrepKey(job);
    auto state = WriteOutput("prepared.state", stem.string() + ".state", "fake packing\n");
    if (!state.ok()) return state.status();
    auto h5 = WriteOutput("prepared.h5", stem.string() + ".h5", "fake packing h5\n");
    if (!h5.ok()) return h5.status();
    return JobOutput{nlohmann::json(), {*state, *h5}};
  };
  r.shear = [options](const dem::JobParams& job, const JobPaths& paths, const CheckpointPolicy&,
                      const RunControl& control) -> base::Result<JobOutput> {
    const fs::path result_path = fs::path(paths.job_dir) / "result.json";
    nlohmann::json result = FakeResult(job);
    result["job_key"] = fs::path(paths.job_dir).filename().string();
    const std::string text = result.dump(2) + "\n";
    if (control.resume && fs::exists(result_path)) {
      std::ifstream in(result_path);
      std::stringstream found;
      found << in.rdbuf();
      if (found.str() == text) return FakeShearFiles(paths, result);
    }
    GS_RETURN_IF_ERROR(FakeSteps(paths, control, options, "shear", options.gate.get()));
    return FakeShearFiles(paths, result);
  };
  return r;
}

}  // namespace gs::pool
