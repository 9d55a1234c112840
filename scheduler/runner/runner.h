// The job runner: one job, from its spec to its files. It takes (job spec, data paths,
// checkpoint policy) and nothing else — no database, no threads — so that the worker threads
// of `serve`/`run`, `grainsweep simulate` and a cluster worker process run the same code.
#pragma once

#include <atomic>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>

#include "base/status.h"
#include "dem/protocol_params.h"

namespace gs {

struct JobPaths {
  std::string job_dir;       // DATA/jobs/<job-key>: job.h5, result.json, checkpoint(.prev)
  std::string prepared_dir;  // DATA/prepared: <prep-key>.h5, shared between jobs
};

struct CheckpointPolicy {
  double every_seconds = 120;  // wall-clock cadence of checkpoints (and at cancel)
};

struct JobProgress {
  std::string stage;    // "growth", "compression", "shear"
  double fraction = 0;  // 0..1 of the whole job
  int cycle = 0;        // current shear cycle (1-based), 0 before the shear
  double steps_per_s = 0;
  double eta_s = 0;
};

struct RunControl {
  const std::atomic<bool>* cancel = nullptr;         // when set true: checkpoint, return kAborted
  std::function<void(const JobProgress&)> progress;  // called about once a second
  bool resume = true;  // continue from job_dir's checkpoint if there is a good one
};

// Runs the job: loads DATA/prepared/<prep-key>.h5 or prepares it (and saves it), shears,
// writes job.h5 and result.json atomically, and returns the content of result.json.
// Failures (relaxation cap, NaN, blow-up, I/O) come back as a Status naming the reason.
base::Result<nlohmann::json> RunJob(const dem::JobParams& job, const JobPaths& paths,
                                    const CheckpointPolicy& policy, const RunControl& control);

// Only the preparation: makes DATA/prepared/<prep-key>.h5 if it is not there yet.
base::Status RunPreparation(const dem::JobParams& job, const JobPaths& paths,
                            const CheckpointPolicy& policy, const RunControl& control);

}  // namespace gs
