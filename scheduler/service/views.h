// JSON views of the store's rows, shared by `grainsweep status/fits --json` and the HTTP API,
// and the Prometheus text of /metrics. Pure functions of their arguments.
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "pool/pool.h"
#include "store/store.h"

namespace gs::service {

// {"id","name","state","cancelled","created_at","progress","eta_s","jobs":{"total","pending",
//  "running","done","failed","cancelled"},"shear_jobs":{...}}
nlohmann::json CampaignJson(const store::CampaignSummary& summary);
nlohmann::json CountsJson(const store::JobCounts& counts);

// {"id","kind","key","state","params":{...},"progress","stage","attempts","max_attempts",
//  "interruptions","error","prep_job_id","lease_owner","lease_expires_at","steps_per_s","eta_s",
//  "checkpoint","created_at","started_at","finished_at","run_seconds","result_sha256"}
// (result_sha256: SHA-256 of the job's result.json as recorded, null until done), and where a
// worker process runs it: "slurm_job", "node" (pool::PlaceOfWorker).
nlohmann::json JobJson(const store::Job& job);

// {"job_id","key","params":{...},"result":{...}} plus the indexed moduli (and their errors,
// "storage_modulus_err", "loss_modulus_err") at the top level.
// A row whose indexed moduli disagree with its stored result (the database was damaged) has
// them and "result" null and says so in "integrity_error": no number is served from it.
nlohmann::json ResultRowJson(const store::ResultRow& row);

// {"id","jobs","jobs_added","jobs_new","jobs_requeued","shear_jobs_added",
//  "shear_jobs_done_already","groups_changed"}: what extending a campaign did.
nlohmann::json ExtendResultJson(const store::ExtendResult& result);

// One line per campaign: "id name state done/total progress% ETA".
std::string FormatCampaignLine(const store::CampaignSummary& summary);
std::string FormatDuration(double seconds);

// Prometheus text exposition: jobs by state, queue depth, steps/s, CPU seconds; with an
// `executor` of kind "slurm" (executor::SnapshotJson), whether the queue answers, the pilots by
// state and the counts since the daemon started.
std::string MetricsText(const store::JobCounts& counts, std::int64_t queue_depth,
                        double stored_steps_per_s, const std::optional<pool::PoolMetrics>& pool,
                        const nlohmann::json& executor = nullptr);

}  // namespace gs::service
