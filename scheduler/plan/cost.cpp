#include "plan/cost.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <map>
#include <queue>
#include <set>
#include <tuple>
#include <vector>

#include "dem/protocol.h"

namespace gs::plan {
namespace {

using nlohmann::json;

// Longest first onto the least loaded of `workers`; returns the last finish.
double Makespan(std::vector<double> durations, int workers) {
  std::sort(durations.begin(), durations.end(), std::greater<>());
  std::priority_queue<double, std::vector<double>, std::greater<>> load;
  for (int w = 0; w < workers; ++w) load.push(0.0);
  double end = 0;
  for (double d : durations) {
    const double start = load.top();
    load.pop();
    load.push(start + d);
    end = std::max(end, start + d);
  }
  return end;
}

json RangeJson(const Range& r) {
  return {{"lo", r.lo}, {"hi", r.hi}};
}

std::string Seconds(double s) {
  char buf[64];
  if (!std::isfinite(s)) return "?";
  if (s >= 86400) {
    std::snprintf(buf, sizeof buf, "%.1f d", s / 86400);
  } else if (s >= 3600) {
    std::snprintf(buf, sizeof buf, "%dh%02dm", static_cast<int>(s / 3600),
                  static_cast<int>(s / 60) % 60);
  } else if (s >= 60) {
    std::snprintf(buf, sizeof buf, "%dm%02ds", static_cast<int>(s / 60), static_cast<int>(s) % 60);
  } else {
    std::snprintf(buf, sizeof buf, "%.0fs", s);
  }
  return buf;
}

std::string Number(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.3g", v);
  return buf;
}

std::string RangeText(const json& r, const std::function<std::string(double)>& f) {
  const double lo = r.value("lo", 0.0), hi = r.value("hi", 0.0);
  return lo == hi ? f(lo) : f(lo) + ".." + f(hi);
}

}  // namespace

double JobMemoryBytes(int largest_n, int loops) {
  return kJobMemoryBaseBytes +
         std::max(loops, 1) * kJobMemoryPerGrainBytes * static_cast<double>(largest_n);
}

Estimate EstimateCost(const SweepSpec& spec, const Speed& speed, int workers) {
  Estimate e;
  e.workers = std::max(workers, 1);
  e.speed = speed;
  const double per_s = speed.particle_steps_per_s > 0 ? speed.particle_steps_per_s : NAN;
  const bool steady = spec.shear.steady.on;
  e.discard_auto = steady;
  const int discard_lo = steady ? spec.shear.steady.min : spec.shear.cycles_discard;
  const int discard_hi = steady ? spec.shear.steady.max : spec.shear.cycles_discard;
  std::vector<double> lo, hi, prep, refine_hi, refine_prep;
  std::set<std::string> packings;
  std::set<std::tuple<double, double, int>> groups;
  for (const dem::JobParams& job : Expand(spec)) {
    const double spc = static_cast<double>(dem::ShearStepsPerCycle(job));
    const double n = job.N;
    e.largest_n = std::max(e.largest_n, job.N);
    const double avg = job.shear.cycles_average;
    lo.push_back(n * spc * (discard_lo + avg));
    hi.push_back(n * spc * (discard_hi + avg));
    if (packings.insert(PrepKey(job)).second) prep.push_back(n * kPreparationStepsEstimate);
    if (groups.insert({job.mu, job.omega_hat_over_2pi, job.N}).second) {
      const int share = RefineShare(spec, job.mu, job.omega_hat_over_2pi, job.N);
      refine_hi.insert(refine_hi.end(), static_cast<std::size_t>(share), hi.back());
      refine_prep.insert(refine_prep.end(), static_cast<std::size_t>(share),
                         n * kPreparationStepsEstimate);
    }
  }
  e.jobs = static_cast<std::int64_t>(lo.size());
  e.memory_bytes_per_job = JobMemoryBytes(e.largest_n);
  e.refine_jobs_max = static_cast<std::int64_t>(refine_hi.size());
  e.refine_preparations_max = static_cast<std::int64_t>(refine_prep.size());
  double refine_prep_steps = 0;
  for (double v : refine_prep) refine_prep_steps += v;
  for (double v : refine_hi) e.refine_particle_steps_max += v;
  hi.insert(hi.end(), refine_hi.begin(), refine_hi.end());
  e.preparations = static_cast<std::int64_t>(packings.size());
  for (double v : lo) e.shear_particle_steps.lo += v;
  for (double v : hi) e.shear_particle_steps.hi += v;
  for (double v : prep) e.preparation_particle_steps += v;
  e.particle_steps = {e.shear_particle_steps.lo + e.preparation_particle_steps,
                      e.shear_particle_steps.hi + e.preparation_particle_steps + refine_prep_steps};
  e.cpu_hours = {e.particle_steps.lo / per_s / 3600, e.particle_steps.hi / per_s / 3600};
  auto seconds = [per_s](std::vector<double> v) {
    for (double& d : v) d /= per_s;
    return v;
  };
  const double prep_wall = Makespan(seconds(prep), e.workers);
  std::vector<double> prep_hi = prep;
  prep_hi.insert(prep_hi.end(), refine_prep.begin(), refine_prep.end());
  e.wall_seconds = {prep_wall + Makespan(seconds(lo), e.workers),
                    Makespan(seconds(prep_hi), e.workers) + Makespan(seconds(hi), e.workers)};
  return e;
}

json EstimateJson(const Estimate& e) {
  return {{"jobs", e.jobs},
          {"refine_jobs_max", e.refine_jobs_max},
          {"refine_preparations_max", e.refine_preparations_max},
          {"preparations", e.preparations},
          {"shear_particle_steps", RangeJson(e.shear_particle_steps)},
          {"preparation_particle_steps", e.preparation_particle_steps},
          {"particle_steps", RangeJson(e.particle_steps)},
          {"cpu_hours", RangeJson(e.cpu_hours)},
          {"wall_seconds", RangeJson(e.wall_seconds)},
          {"workers", e.workers},
          {"largest_n", e.largest_n},
          {"memory_bytes_per_job", e.memory_bytes_per_job},
          {"speed",
           {{"particle_steps_per_s", e.speed.particle_steps_per_s}, {"source", e.speed.source}}}};
}

std::string FormatEstimate(const Estimate& e) {
  const json j = EstimateJson(e);
  std::string out;
  out += "jobs            " + std::to_string(e.jobs) + " shear jobs";
  if (e.refine_jobs_max > 0) {
    out += ", and refine may add up to " + std::to_string(e.refine_jobs_max) +
           " (new amplitudes, or new packings at existing ones: " +
           Number(e.refine_particle_steps_max) + " particle-steps, and up to " +
           std::to_string(e.refine_preparations_max) +
           " preparations for the packings; the ranges below include them)";
  }
  out += "\n";
  out += "preparations    " + std::to_string(e.preparations) + " packings, shared by those jobs\n";
  out += "particle-steps  " + RangeText(j["particle_steps"], Number) + " (shear " +
         RangeText(j["shear_particle_steps"], Number) + " exact" +
         (e.discard_auto ? ", cycles_discard auto: min..max" : "") + "; preparations ~" +
         Number(e.preparation_particle_steps) + ", estimated)\n";
  out += "CPU-hours       " + RangeText(j["cpu_hours"], Number) + "\n";
  out += "wall time       " + RangeText(j["wall_seconds"], Seconds) + " on " +
         std::to_string(e.workers) + " worker" + (e.workers == 1 ? "" : "s") + "\n";
  out += "memory          " + std::to_string(std::lround(e.memory_bytes_per_job / 1e6)) +
         " MB per job at N = " + std::to_string(e.largest_n) +
         " (a Slurm pilot of K loops: " + std::to_string(std::lround(kJobMemoryBaseBytes / 1e6)) +
         " MB + K x " + std::to_string(std::lround(kJobMemoryPerGrainBytes * e.largest_n / 1e6)) +
         " MB; --slurm-mem with headroom)\n";
  out += "engine speed    " + Number(e.speed.particle_steps_per_s) +
         " particle-steps/s per core (" + e.speed.source + ")\n";
  return out;
}

std::string FormatEstimateLine(const json& e) {
  if (!e.is_object() || !e.contains("cpu_hours")) return "";
  const long long refine = e.value("refine_jobs_max", 0LL);
  return "estimate: " + std::to_string(e.value("jobs", 0LL)) + " jobs" +
         (refine > 0 ? " (+ up to " + std::to_string(refine) + " by refine)" : std::string()) +
         ", " + RangeText(e["particle_steps"], Number) + " particle-steps, " +
         RangeText(e["cpu_hours"], Number) + " CPU-h, " + RangeText(e["wall_seconds"], Seconds) +
         " on " + std::to_string(e.value("workers", 1)) + " workers";
}

}  // namespace gs::plan
