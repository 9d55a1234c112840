// Results and files: what a done job left (its result row and recorded artifacts), read per
// campaign, per fit group, or for checking the files.
#include "base/sha256.h"
#include "store/store.h"
#include "store/store_internal.h"

namespace gs::store {

base::Status WriteResult(Store::Connection& c, double now, std::int64_t id,
                         const std::string& result_json, const ResultColumns& r) {
  Stmt ins(c,
           "INSERT OR REPLACE INTO results (job_id, result_json, storage_modulus, "
           "loss_modulus, storage_modulus_err, loss_modulus_err, storage_modulus_h1, "
           "loss_modulus_h1, phi_mean, z_mean, mu_macro, coupled_stress_ratio_max, "
           "created_at, result_sha256) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)");
  ins.Bind(id).Bind(result_json).Bind(r.storage_modulus).Bind(r.loss_modulus);
  ins.Bind(r.storage_modulus_err).Bind(r.loss_modulus_err).Bind(r.storage_modulus_h1);
  ins.Bind(r.loss_modulus_h1).Bind(r.phi_mean).Bind(r.z_mean).Bind(r.mu_macro);
  return ins.Bind(r.coupled_stress_ratio_max).Bind(now).Bind(base::Sha256Hex(result_json)).Run();
}

base::Status ReplaceArtifacts(Store::Connection& c, double now, std::int64_t id,
                              const std::vector<Artifact>& files) {
  {
    Stmt del(c, "DELETE FROM artifacts WHERE job_id = ?");
    GS_RETURN_IF_ERROR(del.Bind(id).Run());
  }
  for (const Artifact& f : files) {
    Stmt ins(c,
             "INSERT OR REPLACE INTO artifacts (job_id, name, path, sha256, bytes, created_at) "
             "VALUES (?, ?, ?, ?, ?, ?)");
    GS_RETURN_IF_ERROR(
        ins.Bind(id).Bind(f.name).Bind(f.path).Bind(f.sha256).Bind(f.bytes).Bind(now).Run());
  }
  return base::Status::Ok();
}

base::Status DropResult(Store::Connection& c, std::int64_t id) {
  for (const char* sql :
       {"DELETE FROM results WHERE job_id = ?", "DELETE FROM artifacts WHERE job_id = ?"}) {
    Stmt st(c, sql);
    GS_RETURN_IF_ERROR(st.Bind(id).Run());
  }
  return base::Status::Ok();
}

namespace {

#define GS_RESULT_COLUMNS                                                                \
  "j.id, j.key, j.params_json, j.n, j.seed, j.mu, j.pressure_hat, j.gamma0_eff, "        \
  "j.omega_hat_over_2pi, r.result_json, r.storage_modulus, r.loss_modulus, "             \
  "r.storage_modulus_err, r.loss_modulus_err, r.storage_modulus_h1, r.loss_modulus_h1, " \
  "r.phi_mean, r.z_mean, r.mu_macro, r.coupled_stress_ratio_max, "                       \
  "(SELECT json FROM protocols WHERE id = j.protocol_id), r.result_sha256 "

ResultRow ReadResult(const Stmt& s) {
  ResultRow r;
  r.job_id = s.Int(0);
  r.key = s.Text(1);
  r.params_json = s.Text(2);
  r.point = {s.Int32(3), s.Int(4), s.Real(5), s.Real(6), s.Real(7), s.Real(8)};
  r.result_json = s.Text(9);
  r.columns = ReadResultColumns(s, 10);
  if (r.params_json.empty()) r.params_json = AssembleJobSpec(r.point, s.Text(20));
  r.result_sha256 = s.Text(21);
  return r;
}

// A done job with its result columns (after the job columns, as DoneJobs selects them).
DoneJob ReadDoneJob(const Stmt& q) {
  DoneJob d;
  d.job = ReadJob(q);
  if (!q.IsNull(30)) d.result_json = q.Text(30);
  d.columns = ReadResultColumns(q, 31);
  d.result_sha256 = q.Text(41);
  return d;
}

// The recorded files of the done jobs (of `campaign`, or all), added to theirs in `jobs`.
base::Status AttachArtifacts(Store::Connection& c, std::optional<std::int64_t> campaign,
                             std::vector<DoneJob>& jobs) {
  std::unordered_map<std::int64_t, std::size_t> index;
  for (std::size_t i = 0; i < jobs.size(); ++i) index[jobs[i].job.id] = i;
  Stmt q(c,
         "SELECT a.job_id, a.name, a.path, a.sha256, a.bytes FROM artifacts a "
         "JOIN jobs j ON j.id = a.job_id WHERE j.state = 'done' AND (?1 IS NULL OR EXISTS "
         "(SELECT 1 FROM campaign_jobs cj WHERE cj.campaign_id = ?1 AND cj.job_id = j.id)) "
         "ORDER BY a.job_id, a.name");
  q.Bind(campaign);
  while (q.Step()) {
    auto it = index.find(q.Int(0));
    if (it == index.end()) continue;
    jobs[it->second].files.push_back({q.Text(1), q.Text(2), q.Text(3), q.Int(4)});
  }
  return q.status();
}

}  // namespace

base::Result<std::vector<ResultRow>> Store::CampaignResults(std::int64_t campaign_id) {
  static constexpr const char* kSql =
      "SELECT " GS_RESULT_COLUMNS
      "FROM campaign_jobs cj JOIN jobs j ON j.id = cj.job_id JOIN results r ON r.job_id = "
      "j.id WHERE cj.campaign_id = ?1 AND j.state = 'done' ORDER BY j.id";
  return impl_->Read([&](Connection& c) { return CampaignRows(c, campaign_id, kSql, ReadResult); });
}

base::Result<std::vector<FitGroup>> Store::CampaignGroups(std::int64_t campaign_id) {
  static constexpr const char* kSql =
      "SELECT j.mu, j.omega_hat_over_2pi, j.n, j.pressure_hat, j.state, COUNT(*) FROM "
      "campaign_jobs cj JOIN jobs j ON j.id = cj.job_id WHERE cj.campaign_id = ? AND "
      "j.kind = 'shear' GROUP BY j.mu, j.omega_hat_over_2pi, j.n, j.pressure_hat, j.state "
      "ORDER BY j.mu, j.omega_hat_over_2pi, j.n, j.pressure_hat";
  struct GroupState {
    double mu, omega;
    int n;
    double pressure_hat;
    std::string state;
    std::int64_t jobs;
  };
  auto rows = impl_->Read([&](Connection& c) {
    return CampaignRows(c, campaign_id, kSql, [](const Stmt& q) {
      return GroupState{q.Real(0), q.Real(1), q.Int32(2), q.Real(3), q.Text(4), q.Int(5)};
    });
  });
  if (!rows.ok()) return rows.status();
  std::vector<FitGroup> out;
  for (const GroupState& r : *rows) {
    if (out.empty() || out.back().mu != r.mu || out.back().omega_hat_over_2pi != r.omega ||
        out.back().N != r.n) {
      out.push_back(FitGroup{r.mu, r.omega, r.n, {}, {}});
    }
    FitGroup& g = out.back();
    AddToCounts(g.counts, r.state, r.jobs);
    if (g.pressures.empty() || g.pressures.back().pressure_hat != r.pressure_hat) {
      g.pressures.push_back({r.pressure_hat, {}});
    }
    AddToCounts(g.pressures.back().counts, r.state, r.jobs);
  }
  return out;
}

base::Result<JobCounts> Store::GroupCounts(std::int64_t campaign_id, double mu,
                                           double omega_hat_over_2pi, int n) {
  return impl_->Read([&](Connection& c) -> base::Result<JobCounts> {
    Stmt q(c,
           "SELECT j.state, COUNT(*) FROM jobs j INDEXED BY jobs_by_group WHERE j.mu = ?2 AND "
           "j.omega_hat_over_2pi = ?3 AND j.n = ?4 AND j.kind = 'shear' AND EXISTS (SELECT 1 "
           "FROM campaign_jobs cj WHERE cj.campaign_id = ?1 AND cj.job_id = j.id) "
           "GROUP BY j.state");
    q.Bind(campaign_id).Bind(mu).Bind(omega_hat_over_2pi).Bind(n);
    JobCounts out;
    while (q.Step()) AddToCounts(out, q.Text(0), q.Int(1));
    GS_RETURN_IF_ERROR(q.status());
    return out;
  });
}

base::Result<std::vector<ResultRow>> Store::GroupResults(std::int64_t campaign_id, double mu,
                                                         double omega_hat_over_2pi, int n) {
  return impl_->Read([&](Connection& c) {
    Stmt q(c, "SELECT " GS_RESULT_COLUMNS
              "FROM jobs j INDEXED BY jobs_by_group JOIN results r ON r.job_id = j.id "
              "WHERE j.mu = ?2 AND j.omega_hat_over_2pi = ?3 AND j.n = ?4 AND j.kind = 'shear' "
              "AND j.state = 'done' AND EXISTS (SELECT 1 FROM campaign_jobs cj "
              "WHERE cj.campaign_id = ?1 AND cj.job_id = j.id) ORDER BY j.id");
    return q.Bind(campaign_id).Bind(mu).Bind(omega_hat_over_2pi).Bind(n).Rows(ReadResult);
  });
}

base::Result<std::vector<DoneJob>> Store::DoneJobs(std::optional<std::int64_t> campaign) {
  return impl_->Read([&](Connection& c) -> base::Result<std::vector<DoneJob>> {
    if (campaign) GS_RETURN_IF_ERROR(LoadCampaign(c, *campaign).status());
    static const JobSql sql("SELECT ",
                            ", r.result_json, r.storage_modulus, r.loss_modulus, "
                            "r.storage_modulus_err, r.loss_modulus_err, r.storage_modulus_h1, "
                            "r.loss_modulus_h1, r.phi_mean, r.z_mean, r.mu_macro, "
                            "r.coupled_stress_ratio_max, r.result_sha256 FROM jobs j "
                            "LEFT JOIN results r "
                            "ON r.job_id = j.id WHERE j.state = 'done' AND (?1 IS NULL OR EXISTS "
                            "(SELECT 1 FROM campaign_jobs cj WHERE cj.campaign_id = ?1 "
                            "AND cj.job_id = j.id)) ORDER BY j.id");
    auto jobs = [&] {
      Stmt q(c, sql.c_str());
      return q.Bind(campaign).Rows(ReadDoneJob);
    }();
    if (!jobs.ok()) return jobs.status();
    GS_RETURN_IF_ERROR(AttachArtifacts(c, campaign, *jobs));
    return jobs;
  });
}

base::Result<std::vector<Artifact>> Store::JobArtifacts(std::int64_t id) {
  return impl_->Read([&](Connection& c) -> base::Result<std::vector<Artifact>> {
    {
      Stmt job(c, "SELECT 1 FROM jobs WHERE id = ?");
      auto found = job.Bind(id).IntOr(0);
      if (!found.ok()) return found.status();
      if (*found == 0)
        return base::Status::NotFound("job " + std::to_string(id) + " does not exist");
    }
    Stmt q(c, "SELECT name, path, sha256, bytes FROM artifacts WHERE job_id = ? ORDER BY name");
    return q.Bind(id).Rows([](const Stmt& r) {
      return Artifact{r.Text(0), r.Text(1), r.Text(2), r.Int(3)};
    });
  });
}

}  // namespace gs::store
