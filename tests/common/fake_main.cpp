// grainsweep-fake: the grainsweep command line with the fake runner (common/fake_runner.h) in
// place of the engine, for end-to-end tests that need many quick jobs with checkpoints.
// GRAINSWEEP_FAKE_RUNNER_MS sets the time of each job (default 300 ms); GRAINSWEEP_FAKE_GATE=PATH
// holds every shear job after its first step until PATH exists (FakeGate). Test-only: the
// shipped grainsweep binary has no fake runner and reads no such variable.
#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <memory>

#include "cli/cli.h"
#include "common/fake_runner.h"

int main(int argc, char** argv) {
  gs::cli::Hooks hooks;
  hooks.runner = [] {
    gs::pool::FakeRunnerOptions o;
    const char* ms = std::getenv("GRAINSWEEP_FAKE_RUNNER_MS");
    o.duration = std::chrono::milliseconds(ms ? std::max(1L, std::atol(ms)) : 300L);
    o.steps = 5;
    if (const char* gate = std::getenv("GRAINSWEEP_FAKE_GATE"); gate && *gate) {
      o.gate = std::make_shared<gs::pool::FakeGate>(gate);
    }
    return gs::pool::FakeRunner(o);
  };
  hooks.runner_version = gs::pool::kFakeEngineVersion;
  return gs::cli::Main(argc, argv, hooks);
}
