// plan/cost.h against a hand computation, and the estimate cache of the server's views.
#include <gtest/gtest.h>

#include "common/hand_plan_spec.h"
#include "plan/cost.h"
#include "plan/estimates.h"
#include "spec/spec.h"

namespace gs::plan {
namespace {

// 24 shear jobs at N = 64, 4 packings, 2000 steps a period (tests/common/hand_plan_spec.h).
constexpr const char* kSpec = gs::testing::kHandPlanSpec;

SweepSpec Parse(const std::string& text) {
  auto spec = ParseSweepSpecText(text);
  EXPECT_TRUE(spec.ok()) << FormatProblems(spec.problems);
  return spec.value;
}

TEST(Plan, CountsAndStepsMatchAHandComputation) {
  const Speed speed{1e6, "fixed for the test"};
  const Estimate e = EstimateCost(Parse(kSpec), speed, 2);
  EXPECT_EQ(e.jobs, 24);
  EXPECT_EQ(e.preparations, 4);
  const double shear = 24.0 * 64 * 2000 * (1 + 2);
  EXPECT_EQ(e.shear_particle_steps.lo, shear);
  EXPECT_EQ(e.shear_particle_steps.hi, shear);
  const double prep = 4.0 * 64 * kPreparationStepsEstimate;
  EXPECT_EQ(e.preparation_particle_steps, prep);
  EXPECT_DOUBLE_EQ(e.cpu_hours.lo, (shear + prep) / 1e6 / 3600);
  // Four equal preparations on two workers, then twelve shear jobs on each.
  EXPECT_DOUBLE_EQ(e.wall_seconds.lo,
                   2 * 64 * kPreparationStepsEstimate / 1e6 + 12 * 64 * 2000.0 * 3 / 1e6);
  EXPECT_EQ(EstimateJson(e)["speed"]["source"], "fixed for the test");
}

TEST(Plan, MemoryPerJobFollowsTheLargestNAndPilotsScaleByTheirLoops) {
  const Estimate e = EstimateCost(Parse(kSpec), {1e6, "test"}, 2);
  EXPECT_EQ(e.largest_n, 64);
  EXPECT_DOUBLE_EQ(e.memory_bytes_per_job, kJobMemoryBaseBytes + 64 * kJobMemoryPerGrainBytes);
  EXPECT_DOUBLE_EQ(EstimateJson(e)["memory_bytes_per_job"].get<double>(), e.memory_bytes_per_job);
  // N = 4000, as the seed's grid: 22 MB + 7.6 MB a loop.
  EXPECT_DOUBLE_EQ(JobMemoryBytes(4000, 8), 22e6 + 8 * 7.6e6);
  EXPECT_NE(FormatEstimate(e).find("memory          22 MB per job at N = 64"), std::string::npos)
      << FormatEstimate(e);
}

TEST(Plan, CyclesDiscardAutoGivesTheRangeMinToMax) {
  std::string text = kSpec;
  text.replace(text.find("\"cycles_discard\": 1"), 19,
               R"("cycles_discard": "auto", "cycles_discard_min": 4, "cycles_discard_max": 6)");
  const Estimate e = EstimateCost(Parse(text), {1e6, "test"}, 3);
  EXPECT_EQ(e.shear_particle_steps.lo, 24.0 * 64 * 2000 * (4 + 2));
  EXPECT_EQ(e.shear_particle_steps.hi, 24.0 * 64 * 2000 * (6 + 2));
  EXPECT_LT(e.wall_seconds.lo, e.wall_seconds.hi);
  EXPECT_NE(FormatEstimate(e).find(".."), std::string::npos) << FormatEstimate(e);
}

// Refine's max_jobs raise the hi of every figure by what that many of the groups' jobs cost, and
// by a preparation each (any of them may be a new packing); 7 among the two fit groups (mu 1 and
// 0.5) is 4 + 3, all of one price here.
TEST(Plan, RefineRaisesTheUpperEndByItsBudget) {
  std::string text = kSpec;
  text.insert(text.rfind('}'), R"(, "refine": {"target_error": 0.02, "max_jobs": 7})");
  const SweepSpec spec = Parse(text);
  EXPECT_EQ(RefineShare(spec, 1.0, 0.01, 64), 4);
  EXPECT_EQ(RefineShare(spec, 0.5, 0.01, 64), 3);
  EXPECT_EQ(RefineShare(spec, 0.5, 0.02, 64), 0) << "not a group of the spec";
  const Estimate e = EstimateCost(spec, {1e6, "test"}, 1);
  const Estimate plain = EstimateCost(Parse(kSpec), {1e6, "test"}, 1);
  EXPECT_EQ(e.jobs, 24);
  EXPECT_EQ(e.refine_jobs_max, 7);
  EXPECT_EQ(e.refine_preparations_max, 7);
  const double job = 64 * 2000.0 * 3, packing = 64 * kPreparationStepsEstimate;
  EXPECT_EQ(e.shear_particle_steps.lo, plain.shear_particle_steps.lo);
  EXPECT_EQ(e.shear_particle_steps.hi, plain.shear_particle_steps.hi + 7 * job);
  EXPECT_EQ(e.particle_steps.lo, plain.particle_steps.lo);
  EXPECT_DOUBLE_EQ(e.particle_steps.hi, plain.particle_steps.hi + 7 * (job + packing));
  EXPECT_DOUBLE_EQ(e.cpu_hours.hi, plain.cpu_hours.hi + 7 * (job + packing) / 1e6 / 3600);
  EXPECT_DOUBLE_EQ(e.wall_seconds.hi, plain.wall_seconds.hi + 7 * (job + packing) / 1e6);
  EXPECT_EQ(e.wall_seconds.lo, plain.wall_seconds.lo);
  const std::string text_out = FormatEstimate(e);
  EXPECT_NE(text_out.find("refine may add up to 7"), std::string::npos) << text_out;
  EXPECT_NE(text_out.find("up to 7 preparations for the packings"), std::string::npos) << text_out;
  EXPECT_EQ(text_out.find("cycles_discard auto"), std::string::npos) << text_out;
  EXPECT_NE(FormatEstimateLine(EstimateJson(e)).find("+ up to 7 by refine"), std::string::npos);
}

TEST(Plan, OneWorkerTakesTheSumAndManyTheLongestJob) {
  const SweepSpec spec = Parse(kSpec);
  const Estimate one = EstimateCost(spec, {1e6, "test"}, 1);
  EXPECT_DOUBLE_EQ(one.wall_seconds.lo, one.particle_steps.lo / 1e6);
  const Estimate many = EstimateCost(spec, {1e6, "test"}, 1000);
  EXPECT_DOUBLE_EQ(many.wall_seconds.lo, (64 * kPreparationStepsEstimate + 64 * 2000.0 * 3) / 1e6);
}

TEST(Plan, TheCacheCallsAFakeSpeedOnceAndFollowsTheSpec) {
  int calls = 0;
  EstimateCache cache(
      [&calls] {
        ++calls;
        return Speed{2e6, "fake"};
      },
      2);
  const nlohmann::json a = cache.Of(1, kSpec);
  ASSERT_TRUE(a.is_object());
  EXPECT_EQ(a["jobs"], 24);
  EXPECT_EQ(cache.Of(1, kSpec), a);
  std::string bigger = kSpec;
  bigger.replace(bigger.find("[1.0, 0.5]"), 10, "[1.0, 0.5, 0.1]");
  EXPECT_EQ(cache.Of(1, bigger)["jobs"], 36);  // extended: the spec changed
  EXPECT_TRUE(cache.Of(2, "not a spec").is_null());
  EXPECT_EQ(calls, 1);
  EXPECT_TRUE(EstimateCache(nullptr, 2).Of(1, kSpec).is_null());
}

}  // namespace
}  // namespace gs::plan
