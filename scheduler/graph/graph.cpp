#include "graph/graph.h"

#include <algorithm>
#include <cstring>
#include <optional>
#include <set>
#include <thread>
#include <unordered_map>
#include <unordered_set>

#include "base/sha256.h"
#include "base/thread_annotations.h"

namespace gs::graph {

using store::ExtendResult;
using store::JobKind;
using store::JobPoint;
using store::NewJob;
using store::Store;
using store::SubmitResult;

namespace {

std::string& KeyNamespaceStorage() {
  static std::string runner_version;
  return runner_version;
}

}  // namespace

void SetKeyNamespace(std::string runner_version) {
  KeyNamespaceStorage() = std::move(runner_version);
}

const std::string& KeyNamespace() {
  return KeyNamespaceStorage();
}

std::string NamespacedKey(const std::string& key) {
  const std::string& ns = KeyNamespace();
  return ns.empty() ? key : base::Sha256Hex(ns + ":" + key);
}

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
  static_assert(sizeof(dem::ShearParams) == 48,
                "dem::ShearParams changed: list every field in ProtocolMemoKey");
  std::string k = PrepMemoKey(p);
  const dem::ShearParams& q = p.shear;
  for (int v :
       {q.cycles_discard, q.cycles_average, q.samples_per_cycle, q.angular_bins, q.snapshots}) {
    AppendBytes(k, v);
  }
  for (int v : {q.steady.on ? 1 : 0, q.steady.min, q.steady.max}) AppendBytes(k, v);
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

// What the jobs of one protocol share: the stored protocol JSON and the canonical text.
struct ProtocolTexts {
  std::string json;
  CanonicalProtocolText canonical;
};

// Per-thread memo of the keys and texts that many jobs share.
struct Memo {
  std::unordered_map<std::string, std::string> prep_keys;
  std::unordered_map<std::string, ProtocolTexts> protocols;
};

void FillJobs(const std::vector<dem::JobParams>& shear, std::vector<NewJob>& out, std::size_t begin,
              std::size_t end, Memo& memo) {
  for (std::size_t i = begin; i < end; ++i) {
    const dem::JobParams& p = shear[i];
    NewJob& job = out[i - begin];
    job.kind = JobKind::kShear;
    auto [proto, proto_added] = memo.protocols.try_emplace(ProtocolMemoKey(p));
    if (proto_added) proto->second = {ProtocolJson(p), CanonicalProtocolOf(p)};
    job.key = NamespacedKey(JobKey(p, proto->second.canonical));
    job.protocol_json = proto->second.json;
    auto [prep, prep_added] = memo.prep_keys.try_emplace(PrepMemoKey(p));
    if (prep_added) prep->second = NamespacedKey(PrepKey(p));
    job.prep_key = prep->second;
    job.point = {p.N,          static_cast<std::int64_t>(p.seed),
                 p.mu,         p.pressure_hat,
                 p.gamma0_eff, p.omega_hat_over_2pi};
  }
}

// `shear` preceded by the preparation jobs they name, each once, in order of first use.
std::vector<NewJob> WithPreparations(std::vector<NewJob> shear) {
  std::vector<NewJob> out;
  out.reserve(shear.size() + 4);
  std::unordered_set<std::string> preps;
  for (const NewJob& job : shear) {
    if (!preps.insert(job.prep_key).second) continue;
    NewJob prep = job;
    prep.kind = JobKind::kPrep;
    prep.key = job.prep_key;
    prep.prep_key.clear();
    out.push_back(std::move(prep));
  }
  out.insert(out.end(), std::make_move_iterator(shear.begin()),
             std::make_move_iterator(shear.end()));
  return out;
}

// The jobs of an expansion in chunks, computed ahead by background threads (content keys are
// hashes of canonical JSON, the costly part of a large submission) and handed out in order.
// Each chunk holds the preparation jobs its shear jobs need, before them.
class JobChunks {
 public:
  JobChunks(const std::vector<dem::JobParams>& shear, std::size_t chunk)
      : shear_(shear), chunk_(chunk), count_((shear.size() + chunk - 1) / chunk), ready_(count_) {
    const std::size_t threads =
        std::clamp<std::size_t>(count_, 1, std::max(1u, std::thread::hardware_concurrency()));
    for (std::size_t t = 0; t < threads; ++t) threads_.emplace_back([this] { Work(); });
  }
  ~JobChunks() {
    {
      base::MutexLock lock(mu_);
      stop_ = true;
    }
    cv_.NotifyAll();
    for (auto& t : threads_) t.join();
  }
  // The next chunk in order; empty after the last.
  std::vector<NewJob> Next() {
    base::MutexLock lock(mu_);
    if (taken_ == count_) return {};
    while (!ready_[taken_].has_value()) cv_.Wait(mu_);
    std::vector<NewJob> out = std::move(*ready_[taken_]);
    ready_[taken_].reset();
    ++taken_;
    cv_.NotifyAll();
    return out;
  }

 private:
  void Work() {
    Memo memo;
    for (;;) {
      std::size_t i = 0;
      {
        base::MutexLock lock(mu_);
        // Stay at most a few chunks ahead of the consumer.
        while (!(stop_ || next_ >= count_ || next_ < taken_ + kAhead)) cv_.Wait(mu_);
        if (stop_ || next_ >= count_) return;
        i = next_++;
      }
      const std::size_t begin = i * chunk_, end = std::min(begin + chunk_, shear_.size());
      std::vector<NewJob> shear(end - begin);
      FillJobs(shear_, shear, begin, end, memo);
      std::vector<NewJob> out = WithPreparations(std::move(shear));
      base::MutexLock lock(mu_);
      ready_[i] = std::move(out);
      cv_.NotifyAll();
    }
  }

  static constexpr std::size_t kAhead = 8;
  const std::vector<dem::JobParams>& shear_;
  const std::size_t chunk_, count_;
  base::Mutex mu_;
  base::CondVar cv_;
  std::vector<std::optional<std::vector<NewJob>>> ready_ GS_GUARDED_BY(mu_);
  std::size_t next_ GS_GUARDED_BY(mu_) = 0;   // the next chunk to compute
  std::size_t taken_ GS_GUARDED_BY(mu_) = 0;  // chunks handed out
  bool stop_ GS_GUARDED_BY(mu_) = false;
  std::vector<std::thread> threads_;
};

constexpr std::size_t kChunk = 4096;

}  // namespace

std::vector<NewJob> JobsOfSpec(const SweepSpec& spec) {
  const std::vector<dem::JobParams> shear = Expand(spec);
  std::vector<NewJob> preps, jobs;
  jobs.reserve(shear.size());
  std::unordered_set<std::string> seen;
  if (!shear.empty()) {
    JobChunks chunks(shear, kChunk);
    for (std::vector<NewJob> c = chunks.Next(); !c.empty(); c = chunks.Next()) {
      for (NewJob& job : c) {
        if (job.kind == JobKind::kPrep) {
          if (seen.insert(job.key).second) preps.push_back(std::move(job));
        } else {
          jobs.push_back(std::move(job));
        }
      }
    }
  }
  preps.insert(preps.end(), std::make_move_iterator(jobs.begin()),
               std::make_move_iterator(jobs.end()));
  return preps;
}

std::vector<NewJob> JobsOfPoints(const std::vector<dem::JobParams>& shear) {
  std::vector<NewJob> jobs(shear.size());
  Memo memo;
  FillJobs(shear, jobs, 0, shear.size(), memo);
  return WithPreparations(std::move(jobs));
}

std::string CanonicalSpec(const SweepSpec& spec) {
  const std::string& ns = KeyNamespace();
  return ns.empty() ? spec.source.dump() : ns + ":" + spec.source.dump();
}

base::Result<SubmitResult> SubmitSpec(Store& store, const SweepSpec& spec, int max_attempts) {
  const std::vector<dem::JobParams> shear = Expand(spec);
  if (shear.empty()) return base::Status::InvalidArgument("the spec expands to no jobs");
  // The keys of later chunks are computed while earlier chunks are written.
  JobChunks chunks(shear, kChunk);
  return store.SubmitCampaignBatches(
      spec.name, CanonicalSpec(spec), spec.source.dump(2),
      [&](std::vector<NewJob>& batch) {
        batch = chunks.Next();
        return base::Status::Ok();
      },
      max_attempts);
}

namespace {

// The protocol of a spec with every field written out ("job" where mu_growth or mu_compression
// follow the job's mu), as JobToJson gives it.
nlohmann::json ProtocolOfSpec(const SweepSpec& spec) {
  dem::JobParams p;
  p.prep = spec.prep;
  p.shear = spec.shear;
  nlohmann::json protocol = JobToJson(p)["protocol"];
  if (spec.mu_growth_from_job) protocol["preparation"]["mu_growth"] = "job";
  if (spec.mu_compression_from_job) protocol["preparation"]["mu_compression"] = "job";
  return protocol;
}

std::string Shown(const nlohmann::json& v) {
  return v.is_null() ? "absent" : CanonicalDump(v);
}

// The first field under `path` where a and b differ, as "path: A in campaign ID, B in the spec".
std::optional<std::string> FirstDifference(const std::string& path, const nlohmann::json& a,
                                           const nlohmann::json& b, std::int64_t id) {
  if (a.is_object() && b.is_object()) {
    std::set<std::string> keys;
    for (const auto& [k, v] : a.items()) keys.insert(k);
    for (const auto& [k, v] : b.items()) keys.insert(k);
    for (const std::string& k : keys) {
      auto d = FirstDifference(path + "." + k, a.contains(k) ? a[k] : nlohmann::json(),
                               b.contains(k) ? b[k] : nlohmann::json(), id);
      if (d) return d;
    }
    return std::nullopt;
  }
  if (CanonicalDump(a) == CanonicalDump(b)) return std::nullopt;
  return path + ": " + Shown(a) + " in campaign " + std::to_string(id) + ", " + Shown(b) +
         " in the spec";
}

template <class T>
std::optional<T> FirstMissing(const std::vector<T>& old_values, const std::vector<T>& new_values) {
  for (const T& v : old_values) {
    if (std::find(new_values.begin(), new_values.end(), v) == new_values.end()) return v;
  }
  return std::nullopt;
}

std::string NumberText(double v) {
  return CanonicalDump(nlohmann::json(v));
}

// The first (P, gamma0) point of `old` missing from `spec` when one gives its amplitudes relative
// to the pressure and the other absolute.
std::optional<std::string> MixedAmplitudeProblem(const SweepSpec& old, const SweepSpec& spec,
                                                 const std::string& removed) {
  std::set<std::pair<double, double>> points;
  for (const dem::JobParams& j : Expand(spec)) points.insert({j.pressure_hat, j.gamma0_eff});
  for (const dem::JobParams& j : Expand(old)) {
    if (!points.count({j.pressure_hat, j.gamma0_eff})) {
      return std::string(old.gamma0_over_pressure.empty() ? "grid.gamma0_eff"
                                                          : "grid.gamma0_over_pressure") +
             ": the amplitude " + NumberText(j.gamma0_eff) + " at pressure_hat " +
             NumberText(j.pressure_hat) + removed;
    }
  }
  return std::nullopt;
}

// Where `spec` is another campaign than `old` (campaign `id`): its name, protocol or fit range.
std::optional<std::string> IdentityProblem(const SweepSpec& old, const SweepSpec& spec,
                                           std::int64_t id) {
  if (old.name != spec.name) {
    return "name: \"" + old.name + "\" in campaign " + std::to_string(id) + ", \"" + spec.name +
           "\" in the spec (extend keeps the campaign's name)";
  }
  if (auto d = FirstDifference("protocol", ProtocolOfSpec(old), ProtocolOfSpec(spec), id)) {
    return *d + " (extend adds grid points of the same protocol)";
  }
  if (old.beta_min != spec.beta_min || old.beta_max != spec.beta_max) {
    return "fit.beta_range: [" + NumberText(old.beta_min) + ", " + NumberText(old.beta_max) +
           "] in campaign " + std::to_string(id) + ", [" + NumberText(spec.beta_min) + ", " +
           NumberText(spec.beta_max) + "] in the spec";
  }
  return std::nullopt;
}

// The first point of campaign `id` (spec `old`) that `spec` leaves out; nullopt when none.
std::optional<std::string> RemovedPointProblem(const SweepSpec& old, const SweepSpec& spec,
                                               std::int64_t id) {
  const std::string removed = " of campaign " + std::to_string(id) +
                              " is not in the spec (extend adds points, it never removes any)";
  auto axis = [&](const char* field, const std::vector<double>& a,
                  const std::vector<double>& b) -> std::optional<std::string> {
    if (auto v = FirstMissing(a, b)) return std::string(field) + ": " + NumberText(*v) + removed;
    return std::nullopt;
  };
  if (auto p = axis("grid.pressure_hat", old.pressure_hat, spec.pressure_hat)) return p;
  if (auto p = axis("grid.omega_hat_over_2pi", old.omega_hat_over_2pi, spec.omega_hat_over_2pi)) {
    return p;
  }
  if (auto p = axis("grid.mu", old.mu, spec.mu)) return p;
  if (auto v = FirstMissing(old.N, spec.N)) return "system.N: " + std::to_string(*v) + removed;
  if (auto v = FirstMissing(old.seeds, spec.seeds)) {
    return "system.seeds: " + std::to_string(*v) + removed;
  }
  // The amplitudes, as (P, gamma0) points: either form of the axis may stand in either spec.
  const bool old_relative = !old.gamma0_over_pressure.empty();
  const bool relative = !spec.gamma0_over_pressure.empty();
  if (old_relative == relative) {
    if (old_relative) {
      return axis("grid.gamma0_over_pressure", old.gamma0_over_pressure, spec.gamma0_over_pressure);
    }
    return axis("grid.gamma0_eff", old.gamma0_eff, spec.gamma0_eff);
  }
  return MixedAmplitudeProblem(old, spec, removed);
}

// Why `spec` cannot extend campaign `id` (whose spec is `old`), or nullopt when it can.
std::optional<std::string> ExtendProblem(const SweepSpec& old, const SweepSpec& spec,
                                         std::int64_t id) {
  if (auto p = IdentityProblem(old, spec, id)) return p;
  return RemovedPointProblem(old, spec, id);
}

}  // namespace

base::Result<ExtendResult> ExtendSpec(Store& store, std::int64_t id, const SweepSpec& spec,
                                      int max_attempts) {
  auto campaign = store.GetCampaign(id);
  if (!campaign.ok()) return campaign.status();
  auto old = ParseSweepSpecText(campaign->spec_json);
  if (!old.ok()) {
    return base::Status::Internal("the stored spec of campaign " + std::to_string(id) +
                                  " does not parse: " + FormatProblems(old.problems));
  }
  if (auto problem = ExtendProblem(old.value, spec, id)) {
    return base::Status::InvalidArgument("cannot extend campaign " + std::to_string(id) + ": " +
                                         *problem);
  }
  const std::vector<dem::JobParams> shear = Expand(spec);
  JobChunks chunks(shear, kChunk);
  return store.ExtendCampaign(
      id, CanonicalSpec(spec), spec.source.dump(2),
      [&](std::vector<NewJob>& batch) {
        batch = chunks.Next();
        return base::Status::Ok();
      },
      max_attempts);
}

}  // namespace gs::graph
