// grainsweep-fake: the grainsweep command line with the fake runner (common/fake_runner.h) in
// place of the engine, for end-to-end tests that need many quick jobs with checkpoints.
// GRAINSWEEP_FAKE_RUNNER_MS sets the time of each job (default 300 ms); GRAINSWEEP_FAKE_GATE a
// file that shear jobs wait for after their first step (FakeRunner's gate). Test-only: the
// shipped grainsweep binary has no fake runner and reads no such variable.
#include <algorithm>
#include <chrono>
#include <cstdlib>

#include "cli/cli.h"
#include "common/fake_runner.h"

int main(int argc, char** argv) {
  gs::cli::Hooks hooks;
  hooks.runner = [] {
    gs::pool::FakeRunnerOptions o;
    const char* ms = std::getenv("GRAINSWEEP_FAKE_RUNNER_MS");
    o.duration = std::chrono::milliseconds(ms ? std::max(1L, std::atol(ms)) : 300L);
    o.steps = 5;
    const char* gate = std::getenv("GRAINSWEEP_FAKE_GATE");
    return gs::pool::FakeRunner(o, gate ? gate : "");
  };
  hooks.runner_version = gs::pool::kFakeEngineVersion;
  return gs::cli::Main(argc, argv, hooks);
}
