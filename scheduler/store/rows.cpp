// Names, keys and the rows the rooms share: how a job, a campaign's counts and a result's
// columns are read back from a statement.
#include <cstdio>
#include <nlohmann/json.hpp>

#include "store/store.h"
#include "store/store_internal.h"

namespace gs::store {

const char* KindName(JobKind kind) {
  return kind == JobKind::kPrep ? "prep" : "shear";
}

const char* StateName(JobState state) {
  switch (state) {
    case JobState::kPending:
      return "pending";
    case JobState::kRunning:
      return "running";
    case JobState::kDone:
      return "done";
    case JobState::kFailed:
      return "failed";
    case JobState::kCancelled:
      return "cancelled";
  }
  return "unknown";
}

std::optional<JobState> ParseState(std::string_view name) {
  for (JobState s : {JobState::kPending, JobState::kRunning, JobState::kDone, JobState::kFailed,
                     JobState::kCancelled}) {
    if (name == StateName(s)) return s;
  }
  return std::nullopt;
}

std::optional<JobKind> ParseKind(std::string_view name) {
  if (name == "prep") return JobKind::kPrep;
  if (name == "shear") return JobKind::kShear;
  return std::nullopt;
}

std::int64_t JobCounts::Of(JobState state) const {
  switch (state) {
    case JobState::kPending:
      return pending;
    case JobState::kRunning:
      return running;
    case JobState::kDone:
      return done;
    case JobState::kFailed:
      return failed;
    case JobState::kCancelled:
      return cancelled;
  }
  return 0;
}

void AddToCounts(JobCounts& counts, std::string_view state, std::int64_t n) {
  if (state == "pending") counts.pending += n;
  if (state == "running") counts.running += n;
  if (state == "done") counts.done += n;
  if (state == "failed") counts.failed += n;
  if (state == "cancelled") counts.cancelled += n;
}

namespace {

std::string FormatDouble(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

}  // namespace

std::string GroupKey(double mu, double omega_hat_over_2pi, int n) {
  return "mu=" + FormatDouble(mu) + ";omega_hat_over_2pi=" + FormatDouble(omega_hat_over_2pi) +
         ";N=" + std::to_string(n);
}

std::string AssembleJobSpec(const JobPoint& point, const std::string& protocol_json) {
  nlohmann::json spec = nlohmann::json::parse(protocol_json, nullptr, false);
  if (!spec.is_object()) spec = nlohmann::json::object();
  spec["N"] = point.N;
  spec["seed"] = static_cast<std::uint64_t>(point.seed);
  spec["mu"] = point.mu;
  spec["pressure_hat"] = point.pressure_hat;
  spec["gamma0_eff"] = point.gamma0_eff;
  spec["omega_hat_over_2pi"] = point.omega_hat_over_2pi;
  return spec.dump();
}

const char* const kJobColumns =
    "j.id, j.kind, j.key, j.params_json, j.prep_job_id, j.n, j.seed, j.mu, j.pressure_hat, "
    "j.gamma0_eff, j.omega_hat_over_2pi, j.state, j.attempts, j.max_attempts, j.interruptions, "
    "j.lease_owner, j.lease_expires_at, j.cancel_requested, j.progress, j.stage, j.steps_per_s, "
    "j.eta_s, j.checkpoint, j.error, j.created_at, j.started_at, j.finished_at, j.run_seconds, "
    "(SELECT json FROM protocols WHERE id = j.protocol_id), "
    "(SELECT sha256 FROM artifacts WHERE job_id = j.id AND name = 'result.json')";

Job ReadJob(const Stmt& s) {
  Job j;
  j.id = s.Int(0);
  j.kind = ParseKind(s.Text(1)).value_or(JobKind::kShear);
  j.key = s.Text(2);
  j.params_json = s.Text(3);
  j.prep_job_id = s.OptInt(4);
  j.point = {s.Int32(5), s.Int(6), s.Real(7), s.Real(8), s.Real(9), s.Real(10)};
  j.state = ParseState(s.Text(11)).value_or(JobState::kPending);
  j.attempts = s.Int32(12);
  j.max_attempts = s.Int32(13);
  j.interruptions = s.Int32(14);
  j.lease_owner = s.Text(15);
  j.lease_expires_at = s.Real(16);
  j.cancel_requested = s.Int(17) != 0;
  j.progress = s.Real(18);
  j.stage = s.Text(19);
  j.steps_per_s = s.Real(20);
  j.eta_s = s.OptReal(21);
  j.checkpoint = s.Text(22);
  j.error = s.Text(23);
  j.created_at = s.Real(24);
  j.started_at = s.OptReal(25);
  j.finished_at = s.OptReal(26);
  j.run_seconds = s.Real(27);
  if (j.params_json.empty()) j.params_json = AssembleJobSpec(j.point, s.Text(28));
  j.result_sha256 = s.Text(29);
  return j;
}

ResultColumns ReadResultColumns(const Stmt& s, int first) {
  ResultColumns c;
  c.storage_modulus = s.OptReal(first);
  c.loss_modulus = s.OptReal(first + 1);
  c.storage_modulus_err = s.OptReal(first + 2);
  c.loss_modulus_err = s.OptReal(first + 3);
  c.storage_modulus_h1 = s.OptReal(first + 4);
  c.loss_modulus_h1 = s.OptReal(first + 5);
  c.phi_mean = s.OptReal(first + 6);
  c.z_mean = s.OptReal(first + 7);
  c.mu_macro = s.OptReal(first + 8);
  c.coupled_stress_ratio_max = s.OptReal(first + 9);
  return c;
}

}  // namespace gs::store
