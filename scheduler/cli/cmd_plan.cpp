// grainsweep plan SPEC.json [--workers W] [--data DIR] [--json]: what the spec will cost before
// it runs (plan/cost.h), at this machine's measured engine speed (plan/speed.h).
#include <fstream>
#include <iostream>
#include <sstream>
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
  std::string data = "grainsweep-data";
  bool json = false;
};

int RunPlan(const PlanOptions& o) {
  std::ifstream in(o.spec_file, std::ios::binary);
  if (!in) {
    std::cerr << "grainsweep plan: cannot read " << o.spec_file << "\n";
    return 2;
  }
  std::stringstream text;
  text << in.rdbuf();
  auto spec = ParseSweepSpecText(text.str());
  if (!spec.ok()) {
    std::cerr << "grainsweep plan: invalid sweep spec " << o.spec_file << ":\n";
    for (const Problem& p : spec.problems) {
      std::cerr << "  " << (p.field.empty() ? "(document)" : p.field) << ": " << p.reason << "\n";
    }
    return 2;
  }
  const int workers = o.workers > 0
                          ? o.workers
                          : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  const plan::Speed speed = plan::MeasuredSpeed(o.data);
  if (!(speed.particle_steps_per_s > 0)) {
    std::cerr << "grainsweep plan: no engine speed: " << speed.source << "\n";
    return 1;
  }
  const plan::Estimate e = plan::EstimateCost(spec.value, speed, workers);
  if (o.json) {
    std::cout << plan::EstimateJson(e).dump(2) << "\n";
  } else {
    std::cout << "plan of " << spec.value.name << "\n" << plan::FormatEstimate(e);
  }
  return 0;
}

}  // namespace

void AddPlanCommand(CLI::App& app, int& exit_code) {
  auto o = std::make_shared<PlanOptions>();
  CLI::App* cmd = app.add_subcommand(
      "plan", "jobs, particle-steps, CPU-hours and wall time of a spec, before running it");
  cmd->add_option("spec", o->spec_file, "sweep spec (JSON)")->required();
  cmd->add_option("--workers", o->workers, "workers of the wall time (default: the cores)")
      ->check(IntegerIn(1, 1'000'000));
  cmd->add_option("--data", o->data,
                  "data directory that keeps the measured engine speed (if it exists)");
  cmd->add_flag("--json", o->json, "JSON output");
  cmd->callback([o, &exit_code] { exit_code = RunPlan(*o); });
}

}  // namespace gs::cli
