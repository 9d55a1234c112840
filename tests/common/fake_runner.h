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
//
// A resumed job says so through control.notice ("resumed from checkpoint at step K of N"), as the
// real runner does, and its progress starts at step K + 1: a test can tell a resume from a
// restart from zero, which the result (the same either way) cannot.
#pragma once

#include <atomic>
#include <chrono>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "base/thread_annotations.h"
#include "dem/protocol_params.h"
#include "pool/job_runner.h"

namespace gs::pool {

inline constexpr const char* kFakeEngineVersion = "fake-test-runner";

// A gate that holds a fake runner's shear jobs "running" until the test opens it, in place of a
// job made long enough to outlast the test: each shear job stops after its first step (its first
// checkpoint written, job_dir/gate.reached created) and waits there until the gate opens, or
// returns kAborted at a cancel. A test waits on reached() (or on gate.reached) instead of
// guessing how long a job takes. With `open_file`, the gate also opens when that file exists:
// how a test opens the gate of a grainsweep-fake process (GRAINSWEEP_FAKE_GATE, fake_main.cpp).
class FakeGate {
 public:
  FakeGate() = default;
  explicit FakeGate(std::string open_file) : open_file_(std::move(open_file)) {}
  FakeGate(const FakeGate&) = delete;
  FakeGate& operator=(const FakeGate&) = delete;

  void Open() GS_EXCLUDES(mu_);
  int reached() const { return reached_.load(); }  // jobs that ever arrived at the gate
  int held() const { return held_.load(); }        // jobs waiting at it now

  // Waits at the gate: true once it is open, false at a cancel.
  bool Pass(const std::atomic<bool>* cancel) GS_EXCLUDES(mu_);

 private:
  bool IsOpen() GS_REQUIRES(mu_);

  const std::string open_file_;
  base::Mutex mu_;
  base::CondVar cv_;
  bool open_ GS_GUARDED_BY(mu_) = false;
  std::atomic<int> reached_{0}, held_{0};
};

struct FakeRunnerOptions {
  FakeRunnerOptions() = default;
  FakeRunnerOptions(std::chrono::milliseconds d, int s, std::shared_ptr<FakeGate> g = nullptr)
      : duration(d), steps(s), gate(std::move(g)) {}
  std::chrono::milliseconds duration{200};
  int steps = 4;
  std::shared_ptr<FakeGate> gate;  // null: no gate, jobs run through
};
// With options.gate, shear jobs wait at the gate after their first step (FakeGate).
JobRunner FakeRunner(FakeRunnerOptions options = {});

// The deterministic result the fake runner gives for `job` (a smooth G'(P, gamma0), G''(...)).
nlohmann::json FakeResult(const dem::JobParams& job);

}  // namespace gs::pool
