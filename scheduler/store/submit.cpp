#include "store/submit.h"

#include <algorithm>
#include <cstring>
#include <thread>
#include <unordered_map>
#include <unordered_set>

namespace gs::store {
namespace {

template <class T>
void AppendBytes(std::string& out, const T& v) {
  char buf[sizeof(T)];
  std::memcpy(buf, &v, sizeof(T));
  out.append(buf, sizeof(T));
}

// Everything PrepKey can depend on (N, seed, P, mu, the preparation settings), as bytes: jobs
// that agree on all of it have the same preparation, so its key is computed once.
std::string PrepMemoKey(const dem::JobParams& p) {
  static_assert(sizeof(dem::PreparationParams) == 11 * 8,
                "dem::PreparationParams changed: list every field in PrepMemoKey");
  std::string k;
  AppendBytes(k, p.N);
  AppendBytes(k, p.seed);
  AppendBytes(k, p.mu);
  AppendBytes(k, p.pressure_hat);
  const dem::PreparationParams& q = p.prep;
  for (double v : {q.phi_ini, q.growth_increment, q.growth_vn_tol, q.compress_vn_rel_tol,
                   q.compress_wall_speed_tol, q.mu_growth, q.mu_compression, q.dt}) {
    AppendBytes(k, v);
  }
  for (std::int64_t v : {q.growth_relax_cap, q.compress_window, q.compress_step_cap}) {
    AppendBytes(k, v);
  }
  return k;
}

// Everything but the point, as bytes: jobs that agree on it have the same protocol JSON.
std::string ProtocolMemoKey(const dem::JobParams& p) {
  static_assert(sizeof(dem::ShearParams) == 32,
                "dem::ShearParams changed: list every field in ProtocolMemoKey");
  std::string k = PrepMemoKey(p);
  const dem::ShearParams& q = p.shear;
  for (int v : {q.cycles_discard, q.cycles_average, q.samples_per_cycle, q.angular_bins,
                q.snapshots}) {
    AppendBytes(k, v);
  }
  AppendBytes(k, q.dt);
  return k;
}

// The flat job spec without the point (the store keeps the point in columns).
std::string ProtocolJson(const dem::JobParams& p) {
  nlohmann::json spec = JobToJson(p);
  for (const char* key : {"N", "seed", "mu", "pressure_hat", "gamma0_eff", "omega_hat_over_2pi"}) {
    spec.erase(key);
  }
  return spec.dump();
}

void FillJobs(const std::vector<dem::JobParams>& shear, std::vector<NewJob>& out, std::size_t begin,
              std::size_t end) {
  std::unordered_map<std::string, std::string> prep_keys, protocols;
  for (std::size_t i = begin; i < end; ++i) {
    const dem::JobParams& p = shear[i];
    NewJob& job = out[i];
    job.kind = JobKind::kShear;
    job.key = JobKey(p);
    auto [it, added] = prep_keys.try_emplace(PrepMemoKey(p));
    if (added) it->second = PrepKey(p);
    job.prep_key = it->second;
    auto [proto, proto_added] = protocols.try_emplace(ProtocolMemoKey(p));
    if (proto_added) proto->second = ProtocolJson(p);
    job.protocol_json = proto->second;
    job.point = {p.N,          static_cast<std::int64_t>(p.seed),
                 p.mu,         p.pressure_hat,
                 p.gamma0_eff, p.omega_hat_over_2pi};
  }
}

}  // namespace

std::vector<NewJob> JobsOfSpec(const SweepSpec& spec) {
  const std::vector<dem::JobParams> shear = Expand(spec);
  std::vector<NewJob> jobs(shear.size());
  // Content keys are hashes of canonical JSON: spread them over the cores for large grids.
  const std::size_t threads = std::clamp<std::size_t>(
      shear.size() / 5000, 1, std::max(1u, std::thread::hardware_concurrency()));
  std::vector<std::thread> pool;
  const std::size_t chunk = (shear.size() + threads - 1) / threads;
  for (std::size_t t = 1; t < threads; ++t) {
    pool.emplace_back(FillJobs, std::cref(shear), std::ref(jobs), std::min(t * chunk, shear.size()),
                      std::min((t + 1) * chunk, shear.size()));
  }
  FillJobs(shear, jobs, 0, std::min(chunk, shear.size()));
  for (auto& t : pool) t.join();

  // One preparation job per distinct PrepKey, in order of first use, before the shear jobs.
  std::vector<NewJob> out;
  out.reserve(jobs.size() + 16);
  std::unordered_set<std::string> seen;
  for (const NewJob& job : jobs) {
    if (!seen.insert(job.prep_key).second) continue;
    NewJob prep = job;
    prep.kind = JobKind::kPrep;
    prep.key = job.prep_key;
    prep.prep_key.clear();
    out.push_back(std::move(prep));
  }
  out.insert(out.end(), std::make_move_iterator(jobs.begin()), std::make_move_iterator(jobs.end()));
  return out;
}

std::string CanonicalSpec(const SweepSpec& spec) {
  return spec.source.dump();
}

dem::Result<SubmitResult> SubmitSpec(Store& store, const SweepSpec& spec, int max_attempts) {
  return store.SubmitCampaign(spec.name, CanonicalSpec(spec), spec.source.dump(2), JobsOfSpec(spec),
                              max_attempts);
}

}  // namespace gs::store
