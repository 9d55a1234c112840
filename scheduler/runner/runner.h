// The job runner: one job, from its spec to its files. It takes (job spec, data paths,
// checkpoint policy) and nothing else — no database, no threads — so that the worker threads
// of `serve`/`run`, `grainsweep simulate` and a cluster worker process run the same code.
//
// Who writes a job's directory. One runner at a time by intent: the store hands a job to one
// owner under a lease. Not by force: a lease can expire while its holder still runs (a stalled
// node, a daemon restart), and the job's next owner then shares the directory with it. Two
// runners of one job are safe because every file is written to a temporary name unique to its
// writer and renamed over the old one (base/durable_file.h), so a reader sees a whole file of one
// of them, and because a job's bits depend only on its spec: both write the same bytes. What a
// runner trusts in the directory: nothing by its name. A checkpoint or prepared state is used
// only when its frame, CRC and job (or prep) key check; finished files only when the manifest
// names this job and every digest matches. The daemon trusts a runner's report no more: it
// re-hashes the files before recording them (pool/remote.h).
#pragma once

#include <atomic>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "base/status.h"
#include "dem/protocol_params.h"
#include "dem/world.h"
#include "runner/job_files.h"

namespace gs {

struct JobPaths {
  std::string job_dir;  // DATA/jobs/<job-key>: job.h5, result.json, manifest, checkpoint(.prev)
  std::string prepared_dir;  // DATA/prepared: <prep-key>.state and .h5, shared between jobs
};

struct CheckpointPolicy {
  // Wall-clock cadence of checkpoints (and one at a cancel or stop): a job that lasts longer than
  // this has a checkpoint, so a node failure costs at most this much of it.
  double every_seconds = 60;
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
  // One line for the job's event log when something the user should know happened: it resumed
  // from a checkpoint (and from where), a damaged checkpoint was set aside and the previous one
  // (or none) used, finished files or a prepared state failed their checks and are recomputed.
  std::function<void(const std::string&)> notice;
  bool resume = true;  // continue from job_dir's checkpoint if there is a good one
  // Files in job_dir that belong to another job (another key): set them aside and start over
  // (false), or refuse with kInvalidArgument naming both keys (true: `simulate --resume`).
  bool refuse_foreign = false;
};

// What a job produced: the content of result.json (shear jobs; null for a preparation) and its
// files with their digests, for the store to record.
struct JobOutput {
  nlohmann::json result;
  std::vector<OutputFile> files;
};

// Runs the job: loads DATA/prepared/<prep-key>.state or prepares it (and saves it), shears,
// writes job.h5, result.json and the manifest atomically, and returns result.json's content.
// A finished job found in job_dir is returned as it is only when its manifest names this job
// and every digest matches (job_files.h); otherwise its files are set aside and it runs again.
// Checkpoints and the prepared state carry their job's key and a CRC: a damaged one is set
// aside (a notice says so) and the previous checkpoint, or the beginning, is used instead.
// Failures (relaxation cap, NaN, blow-up, I/O) come back as a Status naming the reason.
base::Result<JobOutput> RunJob(const dem::JobParams& job, const JobPaths& paths,
                               const CheckpointPolicy& policy, const RunControl& control);

// Only the preparation: makes DATA/prepared/<prep-key>.state and .h5 unless a good state is
// there already. The output lists both files.
base::Result<JobOutput> RunPreparation(const dem::JobParams& job, const JobPaths& paths,
                                       const CheckpointPolicy& policy, const RunControl& control);

// For tests that need a job to start from a state made by hand: replaces the world of the job's
// prepared state (made by RunPreparation) by `world`, keeping its key, box length and step
// counts, and writes it as the preparation does.
base::Status ReplacePreparedWorld(const dem::JobParams& job, const JobPaths& paths,
                                  const dem::World& world);

// The engine world in a stored file: a prepared packing (DATA/prepared/<prep-key>.state) or a
// job's checkpoint (its preparation or shear at that moment). kNotFound when absent,
// kCorruption when damaged or neither.
base::Result<dem::World> ReadStoredWorld(const std::string& path);

}  // namespace gs
