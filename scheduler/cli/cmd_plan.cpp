// grainsweep plan SPEC.json [--workers W] [--data DIR] [--json]: what the spec will cost before
// it runs (plan/cost.h), at this machine's measured engine speed (plan/speed.h).
#include <iostream>
#include <optional>
#include <thread>

#include "cli/commands.h"
#include "cli/shared.h"
#include "plan/cost.h"
#include "plan/speed.h"
#include "spec/spec.h"

namespace gs::cli {
namespace {

struct PlanOptions {
  std::string spec_file;
  int workers = 0;  // 0: the cores, as run and serve
  std::string data = kDefaultData;
  bool json = false;
};

int RunPlan(const PlanOptions& o) {
  const std::optional<SweepSpec> spec = LoadSpec("plan", o.spec_file);
  if (!spec) return 2;
  const int workers = o.workers > 0
                          ? o.workers
                          : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  const plan::Speed speed = plan::MeasuredSpeed(o.data);
  if (!(speed.particle_steps_per_s > 0)) {
    std::cerr << "grainsweep plan: no engine speed: " << speed.source << "\n";
    return 1;
  }
  const plan::Estimate e = plan::EstimateCost(*spec, speed, workers);
  if (o.json) {
    std::cout << plan::EstimateJson(e).dump(2) << "\n";
  } else {
    std::cout << "plan of " << spec->name << "\n" << plan::FormatEstimate(e);
  }
  return 0;
}

}  // namespace

void AddPlanCommand(CLI::App& app, int& exit_code) {
  auto [cmd, o] = AddCommand<PlanOptions>(
      app, "plan", "jobs, particle-steps, CPU-hours and wall time of a spec, before running it",
      exit_code, RunPlan);
  cmd->add_option("spec", o->spec_file, "sweep spec (JSON)")->required();
  cmd->add_option("--workers", o->workers, "workers of the wall time (default: the cores)")
      ->check(IntegerIn(1, 1'000'000));
  cmd->add_option("--data", o->data,
                  "data directory that keeps the measured engine speed (if it exists)");
  cmd->add_flag("--json", o->json, "JSON output");
}

}  // namespace gs::cli
