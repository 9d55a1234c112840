#include "service/views.h"

#include <cmath>
#include <cstdio>

#include "pool/pool.h"

namespace gs::service {
namespace {

nlohmann::json Opt(const std::optional<double>& v) {
  if (!v || !std::isfinite(*v)) return nullptr;
  return *v;
}

nlohmann::json ParsedOrText(const std::string& text) {
  auto doc = nlohmann::json::parse(text, nullptr, false);
  if (doc.is_discarded()) return text;
  return doc;
}

}  // namespace

nlohmann::json CountsJson(const store::JobCounts& k) {
  return {{"total", k.total()}, {"pending", k.pending}, {"running", k.running},
          {"done", k.done},     {"failed", k.failed},   {"cancelled", k.cancelled}};
}

nlohmann::json CampaignJson(const store::CampaignSummary& s) {
  return {{"id", s.campaign.id},
          {"name", s.campaign.name},
          {"state", s.state},
          {"cancelled", s.campaign.cancelled},
          {"archived", s.campaign.archived},
          {"created_at", s.campaign.created_at},
          {"updated_at", s.campaign.updated_at},
          {"progress", s.progress},
          {"eta_s", Opt(s.eta_s)},
          {"jobs", CountsJson(s.counts)},
          {"shear_jobs", CountsJson(s.shear_counts)}};
}

nlohmann::json JobJson(const store::Job& j) {
  nlohmann::json out = {
      {"id", j.id},
      {"kind", store::KindName(j.kind)},
      {"key", j.key},
      {"state", store::StateName(j.state)},
      {"params", ParsedOrText(j.params_json)},
      {"progress", j.progress},
      {"stage", j.stage},
      {"attempts", j.attempts},
      {"max_attempts", j.max_attempts},
      {"interruptions", j.interruptions},
      {"error", j.error.empty() ? nlohmann::json(nullptr) : nlohmann::json(j.error)},
      {"prep_job_id", j.prep_job_id ? nlohmann::json(*j.prep_job_id) : nlohmann::json(nullptr)},
      {"lease_owner",
       j.lease_owner.empty() ? nlohmann::json(nullptr) : nlohmann::json(j.lease_owner)},
      {"lease_expires_at", j.state == store::JobState::kRunning ? nlohmann::json(j.lease_expires_at)
                                                                : nlohmann::json(nullptr)},
      {"steps_per_s", j.steps_per_s},
      {"eta_s", Opt(j.eta_s)},
      {"checkpoint", j.checkpoint.empty() ? nlohmann::json(nullptr) : nlohmann::json(j.checkpoint)},
      {"created_at", j.created_at},
      {"started_at", Opt(j.started_at)},
      {"finished_at", Opt(j.finished_at)},
      {"run_seconds", j.run_seconds},
      {"result_sha256",
       j.result_sha256.empty() ? nlohmann::json(nullptr) : nlohmann::json(j.result_sha256)}};
  // A job run by a worker process shows where: its Slurm job and node.
  out["slurm_job"] = nullptr;
  out["node"] = nullptr;
  if (j.state == store::JobState::kRunning) {
    if (auto place = pool::PlaceOfWorker(j.lease_owner)) {
      if (!place->slurm_job.empty()) out["slurm_job"] = place->slurm_job;
      out["node"] = place->node;
    }
  }
  return out;
}

nlohmann::json ResultRowJson(const store::ResultRow& r) {
  if (!pool::ResultIsConsistent(r)) {
    // One of the two copies was damaged in the database, and nothing tells which: serve neither.
    return {{"job_id", r.job_id},
            {"key", r.key},
            {"params", ParsedOrText(r.params_json)},
            {"storage_modulus", nullptr},
            {"loss_modulus", nullptr},
            {"result", nullptr},
            {"integrity_error",
             "the stored result does not match its digest, or its moduli disagree with it (a "
             "damaged database?); grainsweep verify --repair records it again"}};
  }
  const store::ResultColumns& c = r.columns;
  return {{"job_id", r.job_id},
          {"key", r.key},
          {"params", ParsedOrText(r.params_json)},
          {"storage_modulus", Opt(c.storage_modulus)},
          {"loss_modulus", Opt(c.loss_modulus)},
          {"storage_modulus_err", Opt(c.storage_modulus_err)},
          {"loss_modulus_err", Opt(c.loss_modulus_err)},
          {"storage_modulus_h1", Opt(c.storage_modulus_h1)},
          {"loss_modulus_h1", Opt(c.loss_modulus_h1)},
          {"phi_mean", Opt(c.phi_mean)},
          {"z_mean", Opt(c.z_mean)},
          {"mu_macro", Opt(c.mu_macro)},
          {"coupled_stress_ratio_max", Opt(c.coupled_stress_ratio_max)},
          {"result", ParsedOrText(r.result_json)}};
}

nlohmann::json ExtendResultJson(const store::ExtendResult& r) {
  return {{"id", r.campaign_id},
          {"jobs", r.jobs_total},
          {"jobs_added", r.jobs_added},
          {"jobs_new", r.jobs_new},
          {"jobs_requeued", r.jobs_requeued},
          {"shear_jobs_added", r.shear_jobs_added},
          {"shear_jobs_done_already", r.shear_jobs_done_already},
          {"groups_changed", r.groups_changed}};
}

std::string FormatDuration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  long s = std::lround(seconds);
  char buf[64];
  if (s >= 86400) {
    std::snprintf(buf, sizeof buf, "%ldd%02ldh", s / 86400, (s % 86400) / 3600);
  } else if (s >= 3600) {
    std::snprintf(buf, sizeof buf, "%ldh%02ldm", s / 3600, (s % 3600) / 60);
  } else if (s >= 60) {
    std::snprintf(buf, sizeof buf, "%ldm%02lds", s / 60, s % 60);
  } else {
    std::snprintf(buf, sizeof buf, "%lds", s);
  }
  return buf;
}

std::string FormatCampaignLine(const store::CampaignSummary& s) {
  char buf[512];
  std::snprintf(buf, sizeof buf, "%lld  %-20s %-10s %lld/%lld done  %5.1f%%  ETA %s",
                static_cast<long long>(s.campaign.id), s.campaign.name.c_str(), s.state.c_str(),
                static_cast<long long>(s.counts.done), static_cast<long long>(s.counts.total()),
                100.0 * s.progress, s.eta_s ? FormatDuration(*s.eta_s).c_str() : "-");
  std::string line = buf;
  if (s.counts.failed > 0) line += "  failed " + std::to_string(s.counts.failed);
  if (s.counts.cancelled > 0) line += "  cancelled " + std::to_string(s.counts.cancelled);
  return line;
}

std::string MetricsText(const store::JobCounts& k, std::int64_t queue_depth,
                        double stored_steps_per_s, const std::optional<pool::PoolMetrics>& pool,
                        const nlohmann::json& executor) {
  std::string out;
  auto line = [&out](const std::string& text) { out += text + "\n"; };
  auto num = [](double v) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.9g", v);
    return std::string(buf);
  };
  line("# HELP grainsweep_jobs Jobs in the store by state.");
  line("# TYPE grainsweep_jobs gauge");
  for (store::JobState s :
       {store::JobState::kPending, store::JobState::kRunning, store::JobState::kDone,
        store::JobState::kFailed, store::JobState::kCancelled}) {
    line(std::string("grainsweep_jobs{state=\"") + store::StateName(s) + "\"} " +
         std::to_string(k.Of(s)));
  }
  line("# HELP grainsweep_queue_depth Pending jobs that could start now.");
  line("# TYPE grainsweep_queue_depth gauge");
  line("grainsweep_queue_depth " + std::to_string(queue_depth));
  line("# HELP grainsweep_steps_per_second Engine steps per second over running jobs.");
  line("# TYPE grainsweep_steps_per_second gauge");
  line("grainsweep_steps_per_second " +
       num(pool ? std::max(pool->steps_per_s, 0.0) : stored_steps_per_s));
  if (pool) {
    line("# HELP grainsweep_workers Worker threads.");
    line("# TYPE grainsweep_workers gauge");
    line("grainsweep_workers " + std::to_string(pool->workers));
    line("# HELP grainsweep_workers_busy Worker threads running a job.");
    line("# TYPE grainsweep_workers_busy gauge");
    line("grainsweep_workers_busy " + std::to_string(pool->busy));
    line("# HELP grainsweep_worker_cpu_seconds_total CPU time of the worker threads.");
    line("# TYPE grainsweep_worker_cpu_seconds_total counter");
    line("grainsweep_worker_cpu_seconds_total " + num(pool->worker_cpu_s));
    line(
        "# HELP grainsweep_scheduler_cpu_seconds_total CPU time of everything else in the "
        "process (store, heartbeats, HTTP).");
    line("# TYPE grainsweep_scheduler_cpu_seconds_total counter");
    line("grainsweep_scheduler_cpu_seconds_total " + num(pool->scheduler_cpu_s));
    line("# HELP grainsweep_process_cpu_seconds_total CPU time of the process.");
    line("# TYPE grainsweep_process_cpu_seconds_total counter");
    line("grainsweep_process_cpu_seconds_total " + num(pool->process_cpu_s));
    line("# HELP grainsweep_pool_jobs_total Jobs finished by this process, by outcome.");
    line("# TYPE grainsweep_pool_jobs_total counter");
    line("grainsweep_pool_jobs_total{outcome=\"done\"} " + std::to_string(pool->jobs_done));
    line("grainsweep_pool_jobs_total{outcome=\"attempt_failed\"} " +
         std::to_string(pool->attempts_failed));
    line("grainsweep_pool_jobs_total{outcome=\"cancelled\"} " +
         std::to_string(pool->jobs_cancelled));
    line("grainsweep_pool_jobs_total{outcome=\"released\"} " + std::to_string(pool->jobs_released));
  }
  if (executor.is_object() && executor.value("kind", std::string()) == "slurm") {
    const nlohmann::json pilots = executor.value("pilots", nlohmann::json::object());
    auto count = [](const nlohmann::json& o, const char* key) {
      return std::to_string(o.value(key, std::int64_t{0}));
    };
    line("# HELP grainsweep_slurm_queue_known 1 when the last squeue answered, else 0.");
    line("# TYPE grainsweep_slurm_queue_known gauge");
    line(std::string("grainsweep_slurm_queue_known ") +
         (executor.value("queue_known", false) ? "1" : "0"));
    line("# HELP grainsweep_slurm_pilots This daemon's pilots in Slurm's queue, by state.");
    line("# TYPE grainsweep_slurm_pilots gauge");
    line("grainsweep_slurm_pilots{state=\"pending\"} " + count(pilots, "pending"));
    line("grainsweep_slurm_pilots{state=\"running\"} " + count(pilots, "running"));
    line("# HELP grainsweep_slurm_pilots_total Pilots submitted and cancelled since start.");
    line("# TYPE grainsweep_slurm_pilots_total counter");
    line("grainsweep_slurm_pilots_total{action=\"submitted\"} " + count(executor, "submitted"));
    line("grainsweep_slurm_pilots_total{action=\"cancelled\"} " + count(executor, "cancelled"));
    line(
        "# HELP grainsweep_slurm_jobs_given_back_total Jobs given back because their pilot "
        "stopped running, since start.");
    line("# TYPE grainsweep_slurm_jobs_given_back_total counter");
    line("grainsweep_slurm_jobs_given_back_total " + count(executor, "given_back"));
    line(
        "# HELP grainsweep_slurm_launch_failures_total Pilots Slurm ran that never called in "
        "within the bound (cancelled and replaced), since start.");
    line("# TYPE grainsweep_slurm_launch_failures_total counter");
    line("grainsweep_slurm_launch_failures_total " + count(executor, "launch_failures"));
    line("# HELP grainsweep_slurm_failed_calls_total Slurm commands that failed, since start.");
    line("# TYPE grainsweep_slurm_failed_calls_total counter");
    const nlohmann::json failed = executor.value("failed_calls", nlohmann::json::object());
    for (const char* command : {"sbatch", "squeue", "scancel", "sacct"}) {
      line(std::string("grainsweep_slurm_failed_calls_total{command=\"") + command + "\"} " +
           count(failed, command));
    }
    line(
        "# HELP grainsweep_slurm_pilot_states This daemon's pilots by Slurm's state and the "
        "daemon's (never_called_in, working, idle, gone).");
    line("# TYPE grainsweep_slurm_pilot_states gauge");
    const auto states = executor.find("pilot_states");
    if (states != executor.end() && states->is_object()) {
      for (auto it = states->begin(); it != states->end(); ++it) {
        const std::string& pair = it.key();
        const std::size_t slash = pair.find('/');
        if (slash == std::string::npos || !it->is_number_integer()) continue;
        line("grainsweep_slurm_pilot_states{slurm=\"" + pair.substr(0, slash) + "\",daemon=\"" +
             pair.substr(slash + 1) + "\"} " + std::to_string(it->get<std::int64_t>()));
      }
    }
  }
  return out;
}

}  // namespace gs::service
