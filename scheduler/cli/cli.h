// The grainsweep command line as a library: the shipped binary (main.cpp) runs it with the
// engine, and test binaries may run the same commands with another job runner.
#pragma once

#include <functional>
#include <string>

#include "pool/job_runner.h"

namespace gs::cli {

struct Hooks {
  // The runner of the workers of `run` and `serve`.
  std::function<pool::JobRunner()> runner = pool::EngineRunner;
  // "" for the engine. Anything else names another runner: job keys and campaign identities are
  // then namespaced by it (graph::SetKeyNamespace), so that its results never pass for the
  // engine's.
  std::string runner_version;
};

// `grainsweep fit`'s exit status when no group of the table could be fitted (grainsweep worker
// exits 3 when its daemon stays out of reach).
inline constexpr int kNothingFitted = 4;

// Parses argv and runs one subcommand; returns the exit status: 0 success, 2 bad usage or
// invalid input, 1 a runtime failure; kNothingFitted from fit, 3 from worker (see above).
int Main(int argc, char** argv, const Hooks& hooks = {});

}  // namespace gs::cli
