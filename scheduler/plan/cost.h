// What a sweep spec costs before it runs: jobs, shared preparations, particle-steps, CPU-hours
// at a measured engine speed (plan/speed.h), and the wall time on W workers.
//
// Exact: the shear jobs and their particle-steps, sum over jobs of N x steps per period x
// (discarded + averaged cycles), the period in whole steps as the engine makes it
// (dem::ShearStepsPerCycle). With cycles_discard "auto" the discarded cycles lie between
// cycles_discard_min and _max, so every figure is a range lo..hi (lo = hi otherwise).
// Estimated: a preparation relaxes until it converges, so its steps are not known before;
// each counts kPreparationStepsEstimate steps of its N grains.
// With "refine" the rounds add up to max_jobs more shear jobs, each costing what its group's jobs
// cost (spec.h RefineShare): they raise every figure's hi, not its lo (refinement may add none),
// and the wall time's hi counts them as if they ran beside the grid's jobs, although a round
// waits for its group's fit. A refine job may be a new packing (a new seed at an existing
// amplitude, fit/refine.h) rather than a new amplitude: the hi also counts one preparation for
// each of them (refine_preparations_max), the most they can need, whichever the rule picks.
// CPU-hours = particle-steps / speed / 3600. Wall time: preparations first, then the shear jobs,
// each list placed longest first on the least loaded of W workers (one job per worker, as the
// pool runs them).
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>

#include "plan/speed.h"
#include "spec/spec.h"

namespace gs::plan {

// Steps of one preparation: the demo's five N = 512 packings here took growth 6 100 and
// compression 50 000 - 170 000 steps, 138 000 in all on average.
inline constexpr double kPreparationStepsEstimate = 140'000;

// Memory of one job (one worker loop), from the largest N of the spec: the peak resident size of
// `grainsweep simulate` measured at N = 512, 2000 and 8000 (22.9, 25.4 and 37.2 MB) is
// 22 MB + 1.9 kB per grain to within 0.3 MB. A pilot of K loops is one process: the base once,
// the per-grain part K times.
inline constexpr double kJobMemoryBaseBytes = 22e6;
inline constexpr double kJobMemoryPerGrainBytes = 1.9e3;
double JobMemoryBytes(int largest_n, int loops = 1);

struct Range {
  double lo = 0, hi = 0;
};

struct Estimate {
  std::int64_t jobs = 0;                     // shear jobs of the grid
  std::int64_t refine_jobs_max = 0;          // shear jobs refine may add
  std::int64_t refine_preparations_max = 0;  // preparations its new packings may need
  std::int64_t preparations = 0;             // prepared packings, each shared by its shear jobs
  Range shear_particle_steps;                // exact; hi with refine's jobs
  double refine_particle_steps_max = 0;      // of those, refine's
  bool discard_auto = false;                 // cycles_discard "auto": lo..hi spans min..max
  double preparation_particle_steps = 0;     // estimate
  Range particle_steps;                      // both
  Range cpu_hours;
  Range wall_seconds;
  int workers = 1;
  int largest_n = 0;                // the spec's largest system.N
  double memory_bytes_per_job = 0;  // JobMemoryBytes(largest_n)
  Speed speed;
};

// workers >= 1; speed.particle_steps_per_s > 0.
Estimate EstimateCost(const SweepSpec& spec, const Speed& speed, int workers);

// {"jobs", "refine_jobs_max", "refine_preparations_max", "preparations", "shear_particle_steps":
// {"lo", "hi"}, "preparation_particle_steps",
//  "particle_steps": {...}, "cpu_hours": {...}, "wall_seconds": {...}, "workers",
//  "largest_n", "memory_bytes_per_job",
//  "speed": {"particle_steps_per_s", "source"}}
nlohmann::json EstimateJson(const Estimate& e);
// The lines `plan` prints.
std::string FormatEstimate(const Estimate& e);
// One line, for submit and status: "estimate: 70 jobs, 2.1e10 particle-steps, 0.15 CPU-h,
// 4m30s on 2 workers".
std::string FormatEstimateLine(const nlohmann::json& estimate);

}  // namespace gs::plan
