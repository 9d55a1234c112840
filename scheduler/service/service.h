// The campaign and job operations of grainsweep, in one place for every front end: the HTTP API
// (api/server.h maps each route to one of these), and the command line with --db (cli/). Each
// takes the store it works on, knows nothing of HTTP or terminals, and answers with a value or a
// base::Status: kInvalidArgument (bad input, the field named), kNotFound (no such campaign, job
// or file), kAlreadyExists / kFailedPrecondition (a state that forbids it, a file that does not
// match its checksum), kResourceExhausted (the store busy or full), anything else a failure.
//
// The JSON documents are those of DESIGN.md §2, built by service/views.h; the fits of a
// campaign are service/fits.h, its table (CSV, JSON, HDF5) service/export.h. What runs the jobs
// is the pool (pool/): this module reads and changes the store, and the caller tells the pool
// when something changed (WorkerPool::Notify).
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "base/contained_file.h"
#include "base/status.h"
#include "pool/pool.h"
#include "spec/spec.h"
#include "store/store.h"

namespace gs::service {

// ---- campaigns ------------------------------------------------------------------------------

// Stores the campaign of a validated spec (graph::SubmitSpec): the same name and spec give the
// same campaign, not a second one (`created` false). A new campaign whose name another one has
// (with another spec) gets `warning` saying which, and that extend grows that one instead.
base::Result<store::SubmitResult> Submit(store::Store& store, const SweepSpec& spec,
                                         int max_attempts = 3);
// {"id", "created", "jobs", "jobs_new"}, and "warning" when there is one
nlohmann::json SubmittedJson(const store::SubmitResult& submitted);

// Grows campaign `id` to the grid of `spec` (graph::ExtendSpec); kInvalidArgument naming the
// field when the spec differs from the campaign's in more than its grid.
base::Result<store::ExtendResult> Extend(store::Store& store, std::int64_t id,
                                         const SweepSpec& spec, int max_attempts = 3);

// Cancel: pending jobs will not run, running ones stop at their next checkpoint. Resume: failed
// and cancelled jobs are pending again. kFailedPrecondition when the campaign's state forbids
// it; `reason` goes into the jobs' events. CampaignStatus says what the campaign is afterwards.
base::Status Cancel(store::Store& store, std::int64_t id, const std::string& reason);
base::Status Resume(store::Store& store, std::int64_t id, const std::string& reason);
// Archive: the campaign leaves the listings (CampaignList without `archived`), its jobs and
// results kept, for they may be another campaign's too; Unarchive lists it again.
// kFailedPrecondition when it already is (or is not) archived.
base::Status Archive(store::Store& store, std::int64_t id, const std::string& reason);
base::Status Unarchive(store::Store& store, std::int64_t id, const std::string& reason);

// The status of campaign `id` (CampaignJson) with "refine": null without "refine" in its spec,
// else the spec's refine object with "rounds" and "jobs_added" (rounds that added jobs, and their
// jobs), "groups" [{"group", "round", "rounds", "jobs_added", "fit_jobs", "done", "why_done"}]
// and "latest" [{"job_id", "round", "reason"}] (the last jobs refinement added); and the status
// of every campaign: {"campaigns": [...]}.
base::Result<nlohmann::json> CampaignStatus(store::Store& store, std::int64_t id);
// The list holds the campaigns not archived, or (`archived` true) the archived ones only.
base::Result<nlohmann::json> CampaignList(store::Store& store, bool archived = false);

// For a reader of the database that holds no job itself (`status --db`): "running_unheld", the
// campaign's running jobs held by no live process (a serve or run killed with kill -9 keeps its
// leases until a pool on the database reclaims them), and "eta_s" null unless a live process
// holds one of them.
void AddHolders(store::Store& store, nlohmann::json& campaign);

// A page of the campaign's jobs (JobJson each), in id order, of one state or all:
// {"campaign_id", "total", "offset", "limit", "jobs"}. kInvalidArgument unless 1 <= limit <= 1000.
struct JobsQuery {
  std::optional<store::JobState> state;
  std::int64_t offset = 0;
  std::int64_t limit = 100;
};
base::Result<nlohmann::json> CampaignJobs(store::Store& store, std::int64_t id,
                                          const JobsQuery& query);

// The campaign's results, a ResultRowJson each: {"campaign_id", "results"}.
base::Result<nlohmann::json> CampaignResults(store::Store& store, std::int64_t id);

// ---- jobs -----------------------------------------------------------------------------------

// JobJson of job `id` with "campaigns" (the ids holding it), "added_by_refine" [{"campaign_id",
// "round", "reason"}] (why a refine round added it) and "events" [{"at", "from", "to", "reason",
// "owner"}].
base::Result<nlohmann::json> JobStatus(store::Store& store, std::int64_t id);
// The files recorded with job `id`: {"job_id", "files": [{"name", "path", "sha256", "bytes"}]}.
base::Result<nlohmann::json> JobFiles(store::Store& store, std::int64_t id);

// Job `id`'s recorded file `name`, opened where the job's key puts it (pool::ExpectedFiles: inside
// data_dir, no link followed, a regular file of bounded size, read by a deadline, as
// base::ContainedFile does) once its bytes match the SHA-256 and size recorded with its result.
// `path` names the open file itself (/proc/self/fd/N), so that whoever reads it next reads what
// was checked, whatever is renamed meanwhile; it is valid while `file` lives. kNotFound when it
// is not recorded or missing (or no data directory is known), kFailedPrecondition naming both
// digests when it does not match, kInvalidArgument for a link or a file of another kind in its
// place: a damaged or foreign file is never read.
struct VerifiedFile {
  base::ContainedFile file;
  std::string path;
};
base::Result<VerifiedFile> VerifiedJobFile(store::Store& store, const std::string& data_dir,
                                           std::int64_t id, const std::string& name);
// What cycles_discard "auto" chose for job `id` (service/discard.h, DiscardOfResult), from its
// verified result.json: {"cycles_discarded": null, "steady_state": null} when the job is not a
// finished shear job or its file cannot be trusted.
nlohmann::json JobDiscard(store::Store& store, const std::string& data_dir, std::int64_t id);
// What the status page draws from a finished shear job's verified job.h5 (runner/job_plots.h),
// with "job_id": the stress-strain loops, and the packing of snapshot `index`.
base::Result<nlohmann::json> JobLoop(store::Store& store, const std::string& data_dir,
                                     std::int64_t id);
base::Result<nlohmann::json> JobSnapshot(store::Store& store, const std::string& data_dir,
                                         std::int64_t id, int index);

// ---- the process ----------------------------------------------------------------------------

struct HealthOptions {
  // A file system with fewer free bytes than this (statvfs f_bavail: what a process without
  // root may still write) counts as full: 64 MiB, a few jobs' files.
  std::uint64_t min_free_bytes = std::uint64_t{64} << 20;
};

// {"status": "ok" | "degraded", "problems": [{"what", "reason", "since"}] (empty when ok),
// "schema_version", "workers" (null without a pool), "owner" (with one), "executor": `executor`
// (where the jobs run and how that stands; null: {"kind": "threads"})}. A problem is live now:
//   "data_disk": the pool's data directory's file system has less than min_free_bytes free, or
//     an episode of attempts that failed finding it full is going on (pool::NoSpaceFailures);
//   "database": a write found the database full (store::WriteHealth) in the last 5 minutes
//     and none has grown it since, or its file system has less than min_free_bytes free;
//   "executor": a Slurm executor that does not know its queue or whose last cycle failed.
// "reason" says it in words a user acts on; "since" (Unix seconds) is when it began: the first
// failure of the episode, or when this process first saw the file system low or the executor
// failing (statvfs and the executor's snapshot have no history). Cheap: two statvfs calls and a
// few counters, no scan of the database.
base::Result<nlohmann::json> Health(store::Store& store, const pool::WorkerPool* pool,
                                    nlohmann::json executor = nullptr,
                                    const HealthOptions& options = {});
// The Prometheus text of /metrics (MetricsText): the store's counts, the pool's when given, and
// the executor's (as in Health) when it is Slurm; then the health of Health():
// grainsweep_health_degraded 0|1, grainsweep_problem{what} 0|1 for each kind,
// grainsweep_data_disk_free_bytes and grainsweep_database_disk_free_bytes (when statvfs
// answers), grainsweep_store_write_failures_total{reason="full"}, and with a pool
// grainsweep_jobs_failed_resource_exhausted_total and
// grainsweep_jobs_failed_no_space_total.
base::Result<std::string> Metrics(store::Store& store, const pool::WorkerPool* pool,
                                  const nlohmann::json& executor = nullptr,
                                  const HealthOptions& options = {});

}  // namespace gs::service
