// Fits: the stored collapse fit of each group of a campaign, and which complete groups need
// one (none stored, or a result newer than it).
#include <map>
#include <nlohmann/json.hpp>

#include "store/store.h"
#include "store/store_internal.h"

namespace gs::store {

namespace {

std::string IdsToJson(const std::vector<std::int64_t>& ids) {
  return nlohmann::json(ids).dump();
}

// The ids of a stored job_ids_json array; what is not an integer in it is skipped.
std::vector<std::int64_t> IdsFromJson(const std::string& text) {
  std::vector<std::int64_t> out;
  const nlohmann::json ids = nlohmann::json::parse(text, nullptr, false);
  if (!ids.is_array()) return out;
  for (const nlohmann::json& id : ids) {
    if (id.is_number_integer()) out.push_back(id.get<std::int64_t>());
  }
  return out;
}

// The columns in the order of FitRow's fields (as CampaignFits selects them).
FitRow ReadFit(const Stmt& q) {
  return FitRow{q.Int(0),   q.Text(1), q.Real(2), q.Real(3),
                q.Int32(4), q.Text(5), q.Text(6), IdsFromJson(q.Text(7)),
                q.Real(8)};
}

// When each stored fit (of `campaign`, or all) was made, by (campaign, group key).
using FittedAt = std::map<std::pair<std::int64_t, std::string>, double>;
base::Result<FittedAt> LoadFittedAt(Store::Connection& c, std::optional<std::int64_t> campaign) {
  FittedAt out;
  Stmt q(c,
         "SELECT campaign_id, group_key, created_at FROM fits WHERE ?1 IS NULL OR "
         "campaign_id = ?1");
  q.Bind(campaign);
  while (q.Step()) out[{q.Int(0), q.Text(1)}] = q.Real(2);
  GS_RETURN_IF_ERROR(q.status());
  return out;
}

}  // namespace

base::Status DropFit(Store::Connection& c, std::int64_t campaign_id, const std::string& group_key) {
  Stmt drop(c, "DELETE FROM fits WHERE campaign_id = ? AND group_key = ?");
  return drop.Bind(campaign_id).Bind(group_key).Run();
}

base::Status WriteFit(Store::Connection& c, double now, const FitRow& fit) {
  {
    Stmt ins(c,
             "INSERT INTO fits (campaign_id, group_key, mu, omega_hat_over_2pi, n, status, "
             "fit_json, job_ids_json, created_at) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9) "
             "ON CONFLICT (campaign_id, group_key) DO UPDATE SET status = ?6, fit_json = ?7, "
             "job_ids_json = ?8, created_at = ?9");
    ins.Bind(fit.campaign_id).Bind(fit.group_key).Bind(fit.mu).Bind(fit.omega_hat_over_2pi);
    ins.Bind(fit.N).Bind(fit.status).Bind(fit.fit_json).Bind(IdsToJson(fit.job_ids)).Bind(now);
    GS_RETURN_IF_ERROR(ins.Run());
  }
  return AddEvent(
      c, now, std::nullopt, fit.campaign_id, nullptr, "fit",
      fit.group_key + ": " + fit.status + " from " + std::to_string(fit.job_ids.size()) + " jobs");
}

base::Status Store::StoreFit(const FitRow& fit) {
  const double now = Now();
  return impl_->Write([&](Connection& c) -> base::Status { return WriteFit(c, now, fit); });
}

base::Result<std::vector<FitRow>> Store::CampaignFits(std::int64_t campaign_id) {
  static constexpr const char* kSql =
      "SELECT campaign_id, group_key, mu, omega_hat_over_2pi, n, status, fit_json, "
      "job_ids_json, created_at FROM fits WHERE campaign_id = ? "
      "ORDER BY mu, omega_hat_over_2pi, n";
  return impl_->Read([&](Connection& c) { return CampaignRows(c, campaign_id, kSql, ReadFit); });
}

base::Result<std::vector<StaleGroup>> Store::GroupsNeedingFit(
    std::optional<std::int64_t> campaign) {
  return impl_->Read([&](Connection& c) -> base::Result<std::vector<StaleGroup>> {
    auto fitted_at = LoadFittedAt(c, campaign);
    if (!fitted_at.ok()) return fitted_at.status();
    Stmt q(c,
           "SELECT cj.campaign_id, j.mu, j.omega_hat_over_2pi, j.n, "
           "TOTAL(j.state IN ('pending', 'running')), TOTAL(j.state = 'done'), "
           "MAX(CASE WHEN j.state = 'done' THEN j.finished_at END) "
           "FROM campaign_jobs cj JOIN jobs j ON j.id = cj.job_id "
           "WHERE j.kind = 'shear' AND (?1 IS NULL OR cj.campaign_id = ?1) "
           "GROUP BY cj.campaign_id, j.mu, j.omega_hat_over_2pi, j.n "
           "ORDER BY cj.campaign_id, j.mu, j.omega_hat_over_2pi, j.n");
    q.Bind(campaign);
    std::vector<StaleGroup> out;
    while (q.Step()) {
      if (q.Real(4) > 0 || q.Real(5) == 0) continue;  // not complete, or nothing done
      const StaleGroup g{q.Int(0), q.Real(1), q.Real(2), q.Int32(3)};
      auto it = fitted_at->find({g.campaign_id, GroupKey(g.mu, g.omega_hat_over_2pi, g.N)});
      if (it != fitted_at->end() && !(it->second < q.Real(6))) continue;
      out.push_back(g);
    }
    GS_RETURN_IF_ERROR(q.status());
    return out;
  });
}

base::Result<std::vector<RefineRound>> Store::RefineRounds(std::int64_t campaign_id) {
  static constexpr const char* kSql =
      "SELECT campaign_id, group_key, round, fit_jobs, jobs_added, why_done, created_at "
      "FROM refine_rounds WHERE campaign_id = ? ORDER BY group_key, round";
  return impl_->Read([&](Connection& c) {
    return CampaignRows(c, campaign_id, kSql, [](const Stmt& q) {
      return RefineRound{q.Int(0), q.Text(1), q.Int32(2), q.Int(3),
                         q.Int(4), q.Text(5), q.Real(6),  {}};
    });
  });
}

namespace {

RefineLink ReadLink(const Stmt& q) {
  return RefineLink{q.Int(0), q.Int(1), q.Int32(2), q.Text(3)};
}

}  // namespace

base::Result<std::vector<RefineLink>> Store::CampaignRefineLinks(std::int64_t campaign_id) {
  static constexpr const char* kSql =
      "SELECT campaign_id, job_id, refine_round, COALESCE(reason, '') FROM campaign_jobs "
      "WHERE campaign_id = ? AND refine_round IS NOT NULL ORDER BY job_id";
  return impl_->Read([&](Connection& c) { return CampaignRows(c, campaign_id, kSql, ReadLink); });
}

base::Result<std::vector<RefineLink>> Store::JobRefineLinks(std::int64_t job_id) {
  return impl_->Read([&](Connection& c) -> base::Result<std::vector<RefineLink>> {
    Stmt q(c,
           "SELECT campaign_id, job_id, refine_round, COALESCE(reason, '') FROM campaign_jobs "
           "WHERE job_id = ? AND refine_round IS NOT NULL ORDER BY campaign_id");
    return q.Bind(job_id).Rows(ReadLink);
  });
}

}  // namespace gs::store
