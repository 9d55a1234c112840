#include "store/submit.h"

#include <unordered_set>

namespace gs::store {

std::vector<NewJob> JobsOfSpec(const SweepSpec& spec) {
  const std::vector<dem::JobParams> shear = Expand(spec);
  std::vector<NewJob> preps, out;
  std::unordered_set<std::string> prep_keys;
  out.reserve(shear.size());
  for (const dem::JobParams& p : shear) {
    NewJob job;
    job.kind = JobKind::kShear;
    job.key = JobKey(p);
    job.prep_key = PrepKey(p);
    job.params_json = JobToJson(p).dump();
    job.point = {p.N,          static_cast<std::int64_t>(p.seed),
                 p.mu,         p.pressure_hat,
                 p.gamma0_eff, p.omega_hat_over_2pi};
    if (prep_keys.insert(job.prep_key).second) {
      NewJob prep = job;
      prep.kind = JobKind::kPrep;
      prep.key = job.prep_key;
      prep.prep_key.clear();
      preps.push_back(std::move(prep));
    }
    out.push_back(std::move(job));
  }
  preps.insert(preps.end(), std::make_move_iterator(out.begin()),
               std::make_move_iterator(out.end()));
  return preps;
}

std::string CanonicalSpec(const SweepSpec& spec) {
  return spec.source.dump();
}

dem::Result<SubmitResult> SubmitSpec(Store& store, const SweepSpec& spec, int max_attempts) {
  return store.SubmitCampaign(spec.name, CanonicalSpec(spec), spec.source.dump(2), JobsOfSpec(spec),
                              max_attempts);
}

}  // namespace gs::store
