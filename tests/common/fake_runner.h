// A fast deterministic stand-in for the job runner, for tests only: it is never linked into the
// shipped grainsweep binary. Each job takes `duration` split into `steps` steps, writes
// job_dir/checkpoint (the step reached) after each step and resumes from it, honours cancel, and
// returns a result computed from the job's parameters only, so that an interrupted and an
// uninterrupted run give identical results. It leaves the files the real runner does, where it
// does (a shear job's result.json, job.h5 and manifest; a preparation's prepared/<prep key>.state
// and .h5), so that a daemon checks its reports as it checks the engine's (job.h5 and the
// packing are a few bytes of text, not HDF5). Preparations also write job_dir/prepared.done.
//
// Its results say "engine_version": kFakeEngineVersion, and a binary that runs
// it submits under graph::SetKeyNamespace(kFakeEngineVersion) (tests/common/fake_main.cpp), so
// that no fake result can ever be reused as the engine's.
#pragma once

#include <chrono>
#include <nlohmann/json.hpp>

#include "dem/protocol_params.h"
#include "pool/job_runner.h"

namespace gs::pool {

inline constexpr const char* kFakeEngineVersion = "fake-test-runner";

struct FakeRunnerOptions {
  std::chrono::milliseconds duration{200};
  int steps = 4;
};
JobRunner FakeRunner(FakeRunnerOptions options = {});

// The deterministic result the fake runner gives for `job` (a smooth G'(P, gamma0), G''(...)).
nlohmann::json FakeResult(const dem::JobParams& job);

}  // namespace gs::pool
