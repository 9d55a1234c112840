// contact.lever_arm in the job and sweep specs, and in the job's identity.
#include <gtest/gtest.h>

#include <string>

#include "spec/spec.h"

namespace gs {
namespace {

constexpr const char* kJob =
    R"({"N": 512, "seed": 1, "mu": 1.0, "pressure_hat": 2e-3, "gamma0_eff": 2e-5,
        "omega_hat_over_2pi": 1e-3, "protocol": {"cycles_discard": 3, "cycles_average": 3,
        "dt": 0.05})";

std::string Job(const std::string& extra) {
  return std::string(kJob) + extra + "}";
}

// The default JobParams' key of the first release (also pinned by Keys.AreStableAcrossReleases),
// and examples/job.json's, whose canonical text carries no "contact" field.
constexpr const char* kDefaultJobKey =
    "10cb46c34c5768a2e508c5c40199d9cfc0167b1efe3ccd602d084a1cd767f41f";
constexpr const char* kExampleJobKey =
    "b3f190d8665301cd8f661a49e01e9ecd40e8859c8e2899685a54f8bb321076ba";

TEST(LeverArmSpec, DefaultKeysAreThoseOfBeforeTheField) {
  const auto plain = ParseJobSpec(Job(""));
  const auto radius = ParseJobSpec(Job(R"(, "contact": {"lever_arm": "radius"})"));
  const auto empty = ParseJobSpec(Job(R"(, "contact": {})"));
  ASSERT_TRUE(plain.ok() && radius.ok() && empty.ok());
  EXPECT_EQ(JobKey(plain.value), kExampleJobKey);
  EXPECT_EQ(JobKey(radius.value), kExampleJobKey);
  EXPECT_EQ(JobKey(empty.value), kExampleJobKey);
  EXPECT_EQ(CanonicalJob(plain.value).count("contact"), 0u);
  nlohmann::json base = JobToJson(dem::JobParams{});
  base["contact"] = {{"lever_arm", "radius"}};
  const auto explicit_default = ParseJobSpec(base);
  ASSERT_TRUE(explicit_default.ok()) << FormatProblems(explicit_default.problems);
  EXPECT_EQ(JobKey(explicit_default.value), kDefaultJobKey);
  EXPECT_EQ(JobToJson(plain.value).count("contact"), 0u);
}

TEST(LeverArmSpec, ContactPointIsAnotherJobButSharesAFrictionlessPacking) {
  const auto radius = ParseJobSpec(Job(""));
  const auto point = ParseJobSpec(Job(R"(, "contact": {"lever_arm": "contact_point"})"));
  ASSERT_TRUE(radius.ok() && point.ok());
  EXPECT_EQ(point.value.lever_arm, dem::LeverArm::kContactPoint);
  EXPECT_NE(JobKey(point.value), JobKey(radius.value));
  EXPECT_EQ(CanonicalJob(point.value)["contact"]["lever_arm"], "contact_point");
  EXPECT_EQ(CanonicalJobText(point.value, CanonicalProtocolOf(point.value)),
            CanonicalDump(CanonicalJob(point.value)));
  EXPECT_EQ(PrepKey(point.value), PrepKey(radius.value));
  dem::JobParams rough = point.value, rough_radius = radius.value;
  rough.prep.mu_growth = rough_radius.prep.mu_growth = 0.5;
  EXPECT_NE(PrepKey(rough), PrepKey(rough_radius));
  const auto back = ParseJobSpec(JobToJson(point.value));
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(JobKey(back.value), JobKey(point.value));
}

TEST(LeverArmSpec, BadValuesAreNamed) {
  const auto bad = ParseJobSpec(Job(R"(, "contact": {"lever_arm": "rim"})"));
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.problems[0].field, "contact.lever_arm");
  EXPECT_NE(bad.problems[0].reason.find("contact_point"), std::string::npos);
  const auto unknown = ParseJobSpec(Job(R"(, "contact": {"arm": "radius"})"));
  ASSERT_FALSE(unknown.ok());
  EXPECT_NE(unknown.problems[0].field.find("contact"), std::string::npos);
  EXPECT_FALSE(ParseJobSpec(Job(R"(, "contact": {"lever_arm": 1})")).ok());
}

TEST(LeverArmSpec, SweepSpecGivesEveryJobTheArm) {
  const auto spec = ParseSweepSpec(R"({"name": "arm", "grid": {"pressure_hat": [1e-3, 2e-3],
      "gamma0_eff": [1e-3], "omega_hat_over_2pi": [1e-3], "mu": [1.0]},
      "system": {"N": 64, "seeds": [1]}, "contact": {"lever_arm": "contact_point"}})");
  ASSERT_TRUE(spec.ok()) << FormatProblems(spec.problems);
  const auto jobs = Expand(spec.value);
  ASSERT_EQ(jobs.size(), 2u);
  for (const auto& j : jobs) EXPECT_EQ(j.lever_arm, dem::LeverArm::kContactPoint);
}

}  // namespace
}  // namespace gs
