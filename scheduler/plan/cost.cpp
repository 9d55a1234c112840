#include "plan/cost.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <map>
#include <queue>
#include <set>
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

Estimate EstimateCost(const SweepSpec& spec, const Speed& speed, int workers) {
  Estimate e;
  e.workers = std::max(workers, 1);
  e.speed = speed;
  const double per_s = speed.particle_steps_per_s > 0 ? speed.particle_steps_per_s : NAN;
  const bool steady = spec.shear.steady.on;
  const int discard_lo = steady ? spec.shear.steady.min : spec.shear.cycles_discard;
  const int discard_hi = steady ? spec.shear.steady.max : spec.shear.cycles_discard;
  std::vector<double> lo, hi, prep;
  std::set<std::string> packings;
  for (const dem::JobParams& job : Expand(spec)) {
    const double spc = static_cast<double>(dem::ShearStepsPerCycle(job));
    const double n = job.N;
    const double avg = job.shear.cycles_average;
    lo.push_back(n * spc * (discard_lo + avg));
    hi.push_back(n * spc * (discard_hi + avg));
    if (packings.insert(PrepKey(job)).second) prep.push_back(n * kPreparationStepsEstimate);
  }
  e.jobs = static_cast<std::int64_t>(lo.size());
  e.preparations = static_cast<std::int64_t>(packings.size());
  for (double v : lo) e.shear_particle_steps.lo += v;
  for (double v : hi) e.shear_particle_steps.hi += v;
  for (double v : prep) e.preparation_particle_steps += v;
  e.particle_steps = {e.shear_particle_steps.lo + e.preparation_particle_steps,
                      e.shear_particle_steps.hi + e.preparation_particle_steps};
  e.cpu_hours = {e.particle_steps.lo / per_s / 3600, e.particle_steps.hi / per_s / 3600};
  auto seconds = [per_s](std::vector<double> v) {
    for (double& d : v) d /= per_s;
    return v;
  };
  const double prep_wall = Makespan(seconds(prep), e.workers);
  e.wall_seconds = {prep_wall + Makespan(seconds(lo), e.workers),
                    prep_wall + Makespan(seconds(hi), e.workers)};
  return e;
}

json EstimateJson(const Estimate& e) {
  return {{"jobs", e.jobs},
          {"preparations", e.preparations},
          {"shear_particle_steps", RangeJson(e.shear_particle_steps)},
          {"preparation_particle_steps", e.preparation_particle_steps},
          {"particle_steps", RangeJson(e.particle_steps)},
          {"cpu_hours", RangeJson(e.cpu_hours)},
          {"wall_seconds", RangeJson(e.wall_seconds)},
          {"workers", e.workers},
          {"speed",
           {{"particle_steps_per_s", e.speed.particle_steps_per_s}, {"source", e.speed.source}}}};
}

std::string FormatEstimate(const Estimate& e) {
  const json j = EstimateJson(e);
  std::string out;
  out += "jobs            " + std::to_string(e.jobs) + " shear jobs\n";
  out += "preparations    " + std::to_string(e.preparations) + " packings, shared by those jobs\n";
  out += "particle-steps  " + RangeText(j["particle_steps"], Number) + " (shear " +
         RangeText(j["shear_particle_steps"], Number) + " exact" +
         (e.shear_particle_steps.lo != e.shear_particle_steps.hi ? ", cycles_discard auto: min..max"
                                                                 : "") +
         "; preparations ~" + Number(e.preparation_particle_steps) + ", estimated)\n";
  out += "CPU-hours       " + RangeText(j["cpu_hours"], Number) + "\n";
  out += "wall time       " + RangeText(j["wall_seconds"], Seconds) + " on " +
         std::to_string(e.workers) + " worker" + (e.workers == 1 ? "" : "s") + "\n";
  out += "engine speed    " + Number(e.speed.particle_steps_per_s) +
         " particle-steps/s per core (" + e.speed.source + ")\n";
  return out;
}

std::string FormatEstimateLine(const json& e) {
  if (!e.is_object() || !e.contains("cpu_hours")) return "";
  return "estimate: " + std::to_string(e.value("jobs", 0LL)) + " jobs, " +
         RangeText(e["particle_steps"], Number) + " particle-steps, " +
         RangeText(e["cpu_hours"], Number) + " CPU-h, " + RangeText(e["wall_seconds"], Seconds) +
         " on " + std::to_string(e.value("workers", 1)) + " workers";
}

}  // namespace gs::plan
