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

#include "spec/sha256.h"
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

// Runs `steps` steps of `duration / steps` each, checkpointing after each.
base::Status FakeSteps(const JobPaths& paths, const RunControl& control,
                       const FakeRunnerOptions& options, const char* stage) {
  const fs::path checkpoint = fs::path(paths.job_dir) / "checkpoint";
  const int steps = std::max(1, options.steps);
  int step = control.resume ? ReadCheckpoint(checkpoint) : 0;
  const auto per_step = options.duration / steps;
  while (step < steps) {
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
  r["fake"] = true;
  return r;
}

JobRunner FakeRunner(FakeRunnerOptions options) {
  JobRunner r;
  r.prepare = [options](const dem::JobParams&, const JobPaths& paths, const CheckpointPolicy&,
                        const RunControl& control) -> base::Result<JobOutput> {
    GS_RETURN_IF_ERROR(FakeSteps(paths, control, options, "compression"));
    GS_RETURN_IF_ERROR(WriteAtomically(fs::path(paths.job_dir) / "prepared.done", "ok\n"));
    return JobOutput{};
  };
  r.shear = [options](const dem::JobParams& job, const JobPaths& paths, const CheckpointPolicy&,
                      const RunControl& control) -> base::Result<JobOutput> {
    const fs::path result_path = fs::path(paths.job_dir) / "result.json";
    const nlohmann::json result = FakeResult(job);
    const std::string text = result.dump(2) + "\n";
    auto done = [&] {
      return JobOutput{result,
                       {{"result.json", result_path.string(), Sha256Hex(text),
                         static_cast<std::uint64_t>(text.size())}}};
    };
    if (control.resume && fs::exists(result_path)) {
      std::ifstream in(result_path);
      std::stringstream found;
      found << in.rdbuf();
      if (found.str() == text) return done();
    }
    GS_RETURN_IF_ERROR(FakeSteps(paths, control, options, "shear"));
    GS_RETURN_IF_ERROR(WriteAtomically(result_path, text));
    return done();
  };
  return r;
}

}  // namespace gs::pool
