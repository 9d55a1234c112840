#include "pool/refine.h"

#include <cstdio>
#include <map>
#include <string>

#include "graph/graph.h"

namespace gs::pool {
namespace {

using nlohmann::json;

std::string RoundReason(int round, const std::string& why) {
  std::string text = "refine round ";
  text.append(std::to_string(round)).append(": ").append(why);
  return text;
}

// "beta' 0.98 ± 0.015, beta'' 1.1 ± 0.27" (n/a for an exponent not fitted).
std::string Exponents(const json& entry) {
  std::string out;
  for (const auto& [key, name] :
       {std::pair{"beta_prime", "beta'"}, {"beta_double_prime", "beta''"}}) {
    const json e = entry.value(key, json::object());
    char text[96];
    if (e.is_object() && e.value("value", json()).is_number() &&
        e.value("error", json()).is_number()) {
      std::snprintf(text, sizeof text, "%s %.4g ± %.2g", name, e["value"].get<double>(),
                    e["error"].get<double>());
    } else {
      std::snprintf(text, sizeof text, "%s n/a", name);
    }
    if (!out.empty()) out += ", ";
    out += text;
  }
  return out;
}

}  // namespace

base::Result<std::optional<RefineStep>> PlanRefineStep(store::Store& store,
                                                       const store::Campaign& campaign,
                                                       const store::FitGroup& group,
                                                       std::int64_t fit_jobs) {
  auto spec = ParseSweepSpecText(campaign.spec_json);
  if (!spec.ok() || !spec.value.refine) return std::optional<RefineStep>();
  auto rounds = store.RefineRounds(campaign.id);
  if (!rounds.ok()) return rounds.status();
  RefineStep step;
  step.round.campaign_id = campaign.id;
  step.round.group_key = store::GroupKey(group.mu, group.omega_hat_over_2pi, group.N);
  step.round.fit_jobs = fit_jobs;
  step.share = RefineShare(spec.value, group.mu, group.omega_hat_over_2pi, group.N);
  for (const store::RefineRound& r : *rounds) {
    if (r.group_key != step.round.group_key) continue;
    step.added_before += r.jobs_added;
    step.rounds_before += r.jobs_added > 0 ? 1 : 0;
    step.round.round = r.round;
    step.decided = r.fit_jobs == fit_jobs ? std::optional<store::RefineRound>(r) : std::nullopt;
  }
  ++step.round.round;
  if (!step.decided) {
    const int seeds = std::max<int>(1, static_cast<int>(spec.value.seeds.size()));
    const std::int64_t left = std::max<std::int64_t>(0, step.share - step.added_before);
    step.ask =
        RefineAsk{spec.value.refine->target_beta_prime, spec.value.refine->target_beta_double_prime,
                  spec.value.refine->batch, static_cast<int>(left), seeds};
  }
  step.spec = std::move(spec.value);
  return std::optional<RefineStep>(std::move(step));
}

base::Status StoreFitWithRound(store::Store& store, const RefineStep& step, json entry,
                               store::FitRow row) {
  const RefineSpec& refine = *step.spec.refine;
  json summary = {{"target_error",
                   {{"beta_prime", refine.target_beta_prime},
                    {"beta_double_prime", refine.target_beta_double_prime}}},
                  {"max_jobs", step.share},
                  {"jobs", step.round.fit_jobs},
                  {"adding", json::array()}};
  const json plan = entry.value("refine_plan", json::object());
  entry.erase("refine_plan");
  if (step.decided) {
    summary["round"] = step.decided->round;
    summary["rounds"] = step.rounds_before;
    summary["jobs_added"] = step.added_before;
    summary["done"] = !step.decided->why_done.empty();
    summary["why_done"] = step.decided->why_done;
    entry["refine"] = summary;
    row.fit_json = entry.dump();
    return store.StoreFit(row);
  }
  store::RefineRound round = step.round;
  round.exponents = Exponents(entry);
  std::vector<dem::JobParams> points;
  std::vector<std::string> reasons;
  const json add = plan.value("add", json::array());
  for (const json& a : add) {
    if (!a.is_object() || !a.value("pressure_hat", json()).is_number() ||
        !a.value("gamma0_eff", json()).is_number()) {
      continue;
    }
    const std::string reason = RoundReason(round.round, a.value("reason", std::string()));
    // A packing: one job with its new seed at an existing amplitude; an amplitude: every seed.
    std::vector<std::uint64_t> seeds = step.spec.seeds;
    if (a.value("seed", json()).is_number_unsigned()) seeds = {a["seed"].get<std::uint64_t>()};
    for (std::uint64_t seed : seeds) {
      points.push_back(JobOf(step.spec, row.N, seed, a["pressure_hat"].get<double>(), row.mu,
                             row.omega_hat_over_2pi, a["gamma0_eff"].get<double>()));
      reasons.push_back(reason);
    }
    json adding = {
        {"pressure_hat", a["pressure_hat"]}, {"gamma0_eff", a["gamma0_eff"]}, {"reason", reason}};
    if (a.contains("seed")) adding["seed"] = a["seed"];
    summary["adding"].push_back(std::move(adding));
  }
  const bool done = points.empty();
  if (done) {
    round.why_done = plan.value("why_done", std::string());
    if (round.why_done.empty()) {
      round.why_done = plan.is_object() && plan.contains("done") ? "no gap left to split"
                                                                 : "the fit proposed nothing";
    }
  }
  std::vector<store::NewJob> jobs = graph::JobsOfPoints(points);
  std::map<std::string, std::string> reasons_by_key;
  std::size_t shear = 0;
  for (const store::NewJob& j : jobs) {
    if (j.kind == store::JobKind::kShear) reasons_by_key[j.key] = reasons[shear++];
  }
  summary["round"] = round.round;
  summary["rounds"] = step.rounds_before + (done ? 0 : 1);
  summary["jobs_added"] = step.added_before + static_cast<std::int64_t>(points.size());
  summary["done"] = done;
  summary["why_done"] = round.why_done;
  entry["refine"] = summary;
  row.fit_json = entry.dump();
  auto written = store.StoreFitAndRound(row, round, jobs, reasons_by_key);
  return written.status();
}

}  // namespace gs::pool
