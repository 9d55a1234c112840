// A campaign's export read a page at a time (service/export.h): its shear jobs by id, each
// with its stored result when done, one short read transaction per page.
#include "store/store.h"
#include "store/store_internal.h"

namespace gs::store {

base::Result<std::vector<ExportRow>> Store::CampaignExportPage(std::int64_t campaign_id,
                                                               std::int64_t after_job_id,
                                                               std::int64_t limit) {
  // The job columns, then the result's (NULL unless done), as DoneJobs reads them.
  static const JobSql sql("SELECT ",
                          ", r.result_json, r.storage_modulus, r.loss_modulus, "
                          "r.storage_modulus_err, r.loss_modulus_err, r.storage_modulus_h1, "
                          "r.loss_modulus_h1, r.phi_mean, r.z_mean, r.mu_macro, "
                          "r.coupled_stress_ratio_max, r.result_sha256 FROM campaign_jobs cj "
                          "JOIN jobs j ON j.id = cj.job_id "
                          "LEFT JOIN results r ON r.job_id = j.id AND j.state = 'done' "
                          "WHERE cj.campaign_id = ?1 AND cj.job_id > ?2 AND j.kind = 'shear' "
                          "ORDER BY cj.job_id LIMIT ?3");
  return impl_->Read([&](Connection& c) -> base::Result<std::vector<ExportRow>> {
    GS_RETURN_IF_ERROR(LoadCampaign(c, campaign_id).status());
    Stmt q(c, sql.c_str());
    return q.Bind(campaign_id).Bind(after_job_id).Bind(limit).Rows([](const Stmt& s) {
      ExportRow row;
      row.job = ReadJob(s);
      if (!s.IsNull(30)) {
        ResultRow r;
        r.job_id = row.job.id;
        r.key = row.job.key;
        r.params_json = row.job.params_json;
        r.point = row.job.point;
        r.result_json = s.Text(30);
        r.columns = ReadResultColumns(s, 31);
        r.result_sha256 = s.Text(41);
        row.result = std::move(r);
      }
      return row;
    });
  });
}

}  // namespace gs::store
