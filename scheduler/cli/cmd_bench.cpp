// grainsweep bench [--n 1000,4000,16000] [--steps S]: single-thread engine throughput on the
// production geometry (a prepared packing under walls at P ~ 4e-3, mu = 1, oscillatory shear).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <numbers>
#include <string>
#include <vector>

#include "base/durable_file.h"
#include "cli/commands.h"
#include "cli/shared.h"
#include "dem/scenes.h"

namespace gs::cli {
namespace {

struct BenchOptions {
  std::vector<int> n = {1000, 4000, 16000};
  long steps = 20000;
  double pressure_hat = 4e-3;
  std::string cache_dir;  // keeps prepared packings between runs (the preparation is untimed)
};

base::Result<dem::World> Prepared(const BenchOptions& o, int n, double* l0) {
  const std::string path = o.cache_dir.empty()
                               ? ""
                               : o.cache_dir + "/bench_N" + std::to_string(n) + "_P" +
                                     std::to_string(o.pressure_hat) + ".world";
  if (!path.empty()) {
    if (auto raw = base::ReadFramedFile(path, "GSBENCH1"); raw.ok() && raw->size() > 8) {
      std::memcpy(l0, raw->data(), 8);
      auto cached = dem::World::Load(std::string_view(*raw).substr(8));
      if (cached.ok()) return cached;  // else an older engine's state: prepare afresh
    }
  }
  auto w = dem::MakePreparedPacking(n, o.pressure_hat, 1, l0);
  if (w.ok() && !path.empty()) {
    std::string payload(reinterpret_cast<const char*>(l0), 8);
    payload += w->Save();
    if (base::MakeDirectories(o.cache_dir).ok())
      (void)base::WriteFramedFile(path, "GSBENCH1", payload);
  }
  return w;
}

int RunBench(const BenchOptions& o) {
  for (int n : o.n) {
    if (n < 16 || n % 4 != 0) {
      std::fprintf(stderr, "grainsweep bench: --n: %d is not a multiple of 4 >= 16\n", n);
      return 2;
    }
  }
  for (int n : o.n) {
    double l0 = 0;
    const auto t_prep = std::chrono::steady_clock::now();
    auto w = Prepared(o, n, &l0);
    if (!w.ok()) {
      std::fprintf(stderr, "grainsweep bench: preparation failed: %s\n",
                   w.status().ToString().c_str());
      return 1;
    }
    const double prep_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t_prep).count();
    w->SetFriction(1.0);
    dem::Drive d;
    d.on = true;
    d.amplitude = 0.05 * l0 / 2;  // strain amplitude 0.05, period 1000: the LAMMPS deck's
    d.omega = 2 * std::numbers::pi / 1000.0;
    d.start_step = w->step_count();
    w->SetDrive(d);
    w->Step(2000);
    const std::int64_t rebuilds0 = w->neighbor_rebuilds();
    const auto t0 = std::chrono::steady_clock::now();
    w->Step(o.steps);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const dem::Observables obs = w->Measure();
    std::printf(
        "N=%d particle_steps_per_s=%.3e timesteps_per_s=%.1f contacts_per_particle=%.2f "
        "pressure=%.4g rebuilds=%lld pairs_per_particle=%.2f prep_s=%.1f\n",
        n, static_cast<double>(n) * static_cast<double>(o.steps) / s,
        static_cast<double>(o.steps) / s, obs.z, -0.5 * (obs.sigma_xx + obs.sigma_yy),
        static_cast<long long>(w->neighbor_rebuilds() - rebuilds0),
        static_cast<double>(w->neighbor_pairs()) / n, prep_s);
    std::fflush(stdout);
  }
  return 0;
}

}  // namespace

void AddBenchCommand(CLI::App& app, int& exit_code) {
  auto [cmd, opts] = AddCommand<BenchOptions>(
      app, "bench", "engine throughput (particle-steps per second)", exit_code, RunBench);
  cmd->add_option("--n", opts->n, "system sizes")->delimiter(',');
  cmd->add_option("--steps", opts->steps, "timed steps per size")->check(IntegerIn(1, 1000000000));
  cmd->add_option("--pressure", opts->pressure_hat, "confining pressure P/kn");
  cmd->add_option("--cache", opts->cache_dir, "directory keeping prepared packings between runs");
}

}  // namespace gs::cli
