#include "spec/spec.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <functional>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "base/sha256.h"
#include "dem/steady_state.h"
#include "dem/version.h"

namespace gs {
namespace {

using nlohmann::json;

const char* const kGoodSpec = R"({"name": "quick-mu1",
 "grid": {"pressure_hat": [2e-4, 5e-4], "gamma0_eff": {"logspace": {"from": 1e-5, "to": 1.0, "num": 11}},
          "omega_hat_over_2pi": [1e-3], "mu": [1.0]},
 "system": {"N": 512, "seeds": [1]},
 "protocol": {"cycles_discard": 2, "cycles_average": 3, "dt": 0.05},
 "fit": {"beta_range": [0.5, 2.0]}})";

const char* const kGoodJob = R"({"N": 512, "seed": 1, "mu": 1.0, "pressure_hat": 2e-3,
 "gamma0_eff": 1e-3, "omega_hat_over_2pi": 1e-3,
 "protocol": {"cycles_discard": 2, "cycles_average": 3, "dt": 0.05}})";

json Good() {
  return json::parse(kGoodSpec);
}

// The good spec with one change, as text. A null value removes the field.
std::string With(const std::string& pointer, const json& value) {
  json doc = Good();
  const json::json_pointer p(pointer);
  if (value.is_null()) {
    doc.at(p.parent_pointer()).erase(p.back());
  } else {
    doc[p] = value;
  }
  return doc.dump();
}
const json kRemove = nullptr;

std::string Replace(std::string text, const std::string& from, const std::string& to) {
  const std::size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  return text.replace(at, from.size(), to);
}

std::string Fields(const std::vector<Problem>& problems) {
  return FormatProblems(problems);
}

std::vector<dem::JobParams> ExpandText(const std::string& text, const SpecLimits& limits = {}) {
  const auto spec = ParseSweepSpec(text, limits);
  EXPECT_TRUE(spec.ok()) << Fields(spec.problems);
  return Expand(spec.value);
}

// ---- bad sweep specs ---------------------------------------------------------------------

struct BadSpec {
  std::string name;
  std::string text;
  std::string field;  // the one problem expected, by its path
};

std::vector<BadSpec> BadSpecs() {
  const std::string space = "/grid/gamma0_eff/logspace";
  const std::string ratio_grid = [] {
    json doc = Good();
    doc["grid"].erase("gamma0_eff");
    doc["grid"]["gamma0_over_pressure"] = {1.0, 1e5};
    return doc.dump();
  }();
  return {
      {"unknown_top_level_field", With("/foo", 1), "foo"},
      {"unknown_grid_field", With("/grid/muu", json::array({1})), "grid.muu"},
      {"unknown_system_field", With("/system/n", 512), "system.n"},
      {"unknown_preparation_field", With("/protocol/preparation/phi", 0.3),
       "protocol.preparation.phi"},
      {"unknown_logspace_field", With(space + "/step", 2), "grid.gamma0_eff.logspace.step"},
      {"unknown_fit_field", With("/fit/beta", 1), "fit.beta"},
      {"name_missing", With("/name", kRemove), "name"},
      {"name_empty", With("/name", ""), "name"},
      {"name_too_long", With("/name", std::string(201, 'x')), "name"},
      {"name_not_a_string", With("/name", 5), "name"},
      {"name_with_control_character", With("/name", "a\tb"), "name"},
      {"grid_missing", With("/grid", kRemove), "grid"},
      {"grid_not_an_object", With("/grid", json::array()), "grid"},
      {"axis_as_string", With("/grid/mu", "1.0"), "grid.mu"},
      {"axis_empty", With("/grid/mu", json::array()), "grid.mu"},
      {"axis_value_nan_string", With("/grid/mu", json::array({"NaN"})), "grid.mu[0]"},
      {"axis_value_boolean", With("/grid/mu", json::array({true})), "grid.mu[0]"},
      {"mu_negative", With("/grid/mu", json::array({-0.5})), "grid.mu[0]"},
      {"mu_too_large", With("/grid/mu", json::array({101})), "grid.mu[0]"},
      {"mu_repeated_as_1_and_1_0", Replace(kGoodSpec, "\"mu\": [1.0]", "\"mu\": [1, 1.0]"),
       "grid.mu[1]"},
      {"pressure_zero", With("/grid/pressure_hat", json::array({0})), "grid.pressure_hat[0]"},
      {"pressure_negative", With("/grid/pressure_hat", json::array({2e-4, -1e-3})),
       "grid.pressure_hat[1]"},
      {"pressure_single_number_too_large", With("/grid/pressure_hat", 0.5), "grid.pressure_hat"},
      {"gamma0_zero", With("/grid/gamma0_eff", json::array({0})), "grid.gamma0_eff[0]"},
      {"omega_zero", With("/grid/omega_hat_over_2pi", json::array({0})),
       "grid.omega_hat_over_2pi[0]"},
      {"omega_missing", With("/grid/omega_hat_over_2pi", kRemove), "grid.omega_hat_over_2pi"},
      {"logspace_num_zero", With(space + "/num", 0), "grid.gamma0_eff.logspace.num"},
      {"logspace_num_fraction", With(space + "/num", 2.5), "grid.gamma0_eff.logspace.num"},
      {"logspace_from_zero", With(space + "/from", 0), "grid.gamma0_eff.logspace.from"},
      {"logspace_from_negative", With(space + "/from", -1e-3), "grid.gamma0_eff.logspace.from"},
      {"logspace_to_missing", With(space + "/to", kRemove), "grid.gamma0_eff.logspace.to"},
      {"logspace_to_out_of_range", With(space + "/to", 20), "grid.gamma0_eff.logspace.to"},
      {"linspace_from_negative",
       With("/grid/mu", {{"linspace", {{"from", -1}, {"to", 1}, {"num", 3}}}}),
       "grid.mu.linspace.from"},
      {"linspace_repeating_values",
       With("/grid/mu", {{"linspace", {{"from", 1}, {"to", 1}, {"num", 3}}}}), "grid.mu.linspace"},
      {"space_of_both_kinds",
       With("/grid/gamma0_eff/linspace", {{"from", 0.1}, {"to", 1}, {"num", 3}}),
       "grid.gamma0_eff"},
      {"both_gamma0_forms", With("/grid/gamma0_over_pressure", json::array({1.0})), "grid"},
      {"neither_gamma0_form", With("/grid/gamma0_eff", kRemove), "grid.gamma0_eff"},
      {"gamma0_over_pressure_product_too_large", ratio_grid, "grid.gamma0_over_pressure[1]"},
      {"N_not_multiple_of_4", With("/system/N", 510), "system.N"},
      {"N_fraction", With("/system/N", 3.5), "system.N"},
      {"N_below_16_in_list", With("/system/N", json::array({512, 12})), "system.N[1]"},
      {"N_too_large", With("/system/N", 1'000'004), "system.N"},
      {"N_missing", With("/system/N", kRemove), "system.N"},
      {"N_as_string", With("/system/N", "512"), "system.N"},
      {"seed_negative", With("/system/seeds", json::array({-1})), "system.seeds[0]"},
      {"seed_fraction", With("/system/seeds", json::array({1.5})), "system.seeds[0]"},
      {"seeds_empty", With("/system/seeds", json::array()), "system.seeds"},
      {"seeds_not_a_list", With("/system/seeds", 1), "system.seeds"},
      {"seed_beyond_2_53", With("/system/seeds", json::array({9'007'199'254'740'993ULL})),
       "system.seeds[0]"},
      {"grid_over_max_jobs",
       With("/grid/mu", {{"linspace", {{"from", 0}, {"to", 1}, {"num", 5000}}}}), "grid"},
      {"beta_range_reversed", With("/fit/beta_range", {2.0, 0.5}), "fit.beta_range"},
      {"beta_range_zero", With("/fit/beta_range", {0, 2.0}), "fit.beta_range[0]"},
      {"beta_range_above_5", With("/fit/beta_range", {0.5, 6}), "fit.beta_range[1]"},
      {"beta_range_three_values", With("/fit/beta_range", {0.5, 1, 2}), "fit.beta_range"},
      {"protocol_not_an_object", With("/protocol", "fast"), "protocol"},
      {"cycles_average_zero", With("/protocol/cycles_average", 0), "protocol.cycles_average"},
      {"cycles_discard_negative", With("/protocol/cycles_discard", -1), "protocol.cycles_discard"},
      {"cycles_discard_fraction", With("/protocol/cycles_discard", 2.5), "protocol.cycles_discard"},
      {"samples_per_cycle_10", With("/protocol/samples_per_cycle", 10),
       "protocol.samples_per_cycle"},
      {"samples_per_cycle_4", With("/protocol/samples_per_cycle", 4), "protocol.samples_per_cycle"},
      {"dt_zero", With("/protocol/dt", 0), "protocol.dt"},
      {"dt_too_large", With("/protocol/dt", 0.2), "protocol.dt"},
      {"angular_bins_2", With("/protocol/angular_bins", 2), "protocol.angular_bins"},
      {"snapshots_17", With("/protocol/snapshots", 17), "protocol.snapshots"},
      {"mu_compression_foo", With("/protocol/preparation/mu_compression", "foo"),
       "protocol.preparation.mu_compression"},
      {"mu_growth_negative", With("/protocol/preparation/mu_growth", -1),
       "protocol.preparation.mu_growth"},
      {"phi_ini_0_7", With("/protocol/preparation/phi_ini", 0.7), "protocol.preparation.phi_ini"},
      {"preparation_dt_boolean", With("/protocol/preparation/dt", true), "protocol.preparation.dt"},
      {"compress_step_cap_below_two_windows",
       With("/protocol/preparation", {{"compress_window", 1000}, {"compress_step_cap", 1500}}),
       "protocol.preparation.compress_step_cap"},
      {"syntax_error", std::string(kGoodSpec).substr(0, 40), "grid"},
      {"trailing_garbage", std::string(kGoodSpec) + " x", ""},
      {"number_overflowing_a_double", Replace(kGoodSpec, "\"dt\": 0.05", "\"dt\": 1e999"),
       "protocol.dt"},
      {"document_is_an_array", "[1, 2]", ""},
      {"repeated_key", Replace(kGoodSpec, "\"mu\": [1.0]", "\"mu\": [1.0], \"mu\": [2.0]"),
       "grid.mu"},
      {"refine_not_an_object", With("/refine", 3), "refine"},
      {"refine_without_target", With("/refine", {{"max_jobs", 10}}), "refine.target_error"},
      {"refine_without_max_jobs", With("/refine", {{"target_error", 0.02}}), "refine.max_jobs"},
      {"refine_target_zero", With("/refine", {{"target_error", 0}, {"max_jobs", 10}}),
       "refine.target_error"},
      {"refine_target_text", With("/refine", {{"target_error", "small"}, {"max_jobs", 10}}),
       "refine.target_error"},
      {"refine_target_one_exponent",
       With("/refine", {{"target_error", {{"beta_prime", 0.02}}}, {"max_jobs", 10}}),
       "refine.target_error.beta_double_prime"},
      {"refine_target_exponent_zero",
       With("/refine",
            {{"target_error", {{"beta_prime", 0.02}, {"beta_double_prime", 0}}}, {"max_jobs", 10}}),
       "refine.target_error.beta_double_prime"},
      {"refine_target_unknown_exponent",
       With("/refine",
            {{"target_error", {{"beta_prime", 0.02}, {"beta_double_prime", 0.2}, {"beta", 0.1}}},
             {"max_jobs", 10}}),
       "refine.target_error.beta"},
      {"refine_max_jobs_zero", With("/refine", {{"target_error", 0.02}, {"max_jobs", 0}}),
       "refine.max_jobs"},
      {"refine_max_jobs_fraction", With("/refine", {{"target_error", 0.02}, {"max_jobs", 2.5}}),
       "refine.max_jobs"},
      {"refine_batch_zero",
       With("/refine", {{"target_error", 0.02}, {"max_jobs", 10}, {"batch", 0}}), "refine.batch"},
      {"refine_unknown_field",
       With("/refine", {{"target_error", 0.02}, {"max_jobs", 10}, {"rounds", 3}}), "refine.rounds"},
  };
}

class BadSweepSpec : public testing::TestWithParam<BadSpec> {};

TEST_P(BadSweepSpec, IsRejectedNamingTheField) {
  const auto parsed = ParseSweepSpec(GetParam().text);
  ASSERT_FALSE(parsed.ok());
  ASSERT_EQ(parsed.problems.size(), 1u) << FormatProblems(parsed.problems);
  EXPECT_EQ(parsed.problems[0].field, GetParam().field) << parsed.problems[0].reason;
  EXPECT_FALSE(parsed.problems[0].reason.empty());
  EXPECT_TRUE(parsed.value.name.empty()) << "no value alongside problems";
}

INSTANTIATE_TEST_SUITE_P(Table, BadSweepSpec, testing::ValuesIn(BadSpecs()),
                         [](const auto& test) { return test.param.name; });

TEST(SweepSpec, BadSpecTableIsLargeAndNamesAreUnique) {
  std::set<std::string> names;
  for (const BadSpec& b : BadSpecs()) names.insert(b.name);
  EXPECT_EQ(names.size(), BadSpecs().size());
  EXPECT_GE(names.size(), 30u);
}

TEST(SweepSpec, SyntaxErrorsCarryTheBytePosition) {
  // Bytes count from 1, like the line and column of the library's message.
  const auto bad_value = ParseSweepSpec(R"({"name": x})");
  ASSERT_EQ(bad_value.problems.size(), 1u);
  EXPECT_NE(bad_value.problems[0].reason.find("at byte 10:"), std::string::npos)
      << bad_value.problems[0].reason;
  const auto overflow = ParseSweepSpec(Replace(kGoodSpec, "\"dt\": 0.05", "\"dt\": 1e999"));
  ASSERT_EQ(overflow.problems.size(), 1u);
  EXPECT_NE(overflow.problems[0].reason.find("1e999"), std::string::npos);
  EXPECT_NE(overflow.problems[0].reason.find("at byte"), std::string::npos);
}

TEST(SweepSpec, EveryProblemIsListed) {
  json doc = Good();
  doc["grid"]["mu"] = {-1};
  doc["system"]["N"] = 510;
  doc["protocol"]["dt"] = 0;
  const auto parsed = ParseSweepSpec(doc);
  std::set<std::string> fields;
  for (const Problem& p : parsed.problems) fields.insert(p.field);
  EXPECT_EQ(fields, (std::set<std::string>{"grid.mu[0]", "system.N", "protocol.dt"}))
      << FormatProblems(parsed.problems);
  EXPECT_EQ(parsed.problems.size(), 3u);
}

TEST(SweepSpec, ProblemsInOneSectionDoNotHideOthers) {
  json doc = Good();
  doc.erase("name");
  doc["grid"] = 7;
  doc["extra"] = true;
  doc["protocol"]["preparation"] = {{"phi_ini", 0.9}, {"mu_growth", "job"}, {"dt", -1}};
  const auto parsed = ParseSweepSpec(doc);
  std::set<std::string> fields;
  for (const Problem& p : parsed.problems) fields.insert(p.field);
  EXPECT_EQ(fields, (std::set<std::string>{"name", "grid", "extra", "protocol.preparation.phi_ini",
                                           "protocol.preparation.dt"}))
      << FormatProblems(parsed.problems);
}

TEST(SweepSpec, UnknownFieldSuggestsTheNearestKnownOne) {
  const auto parsed = ParseSweepSpec(With("/grid/pressure", json::array({1e-3})));
  ASSERT_EQ(parsed.problems.size(), 1u);
  EXPECT_NE(parsed.problems[0].reason.find("pressure_hat"), std::string::npos)
      << parsed.problems[0].reason;
}

TEST(SweepSpec, GoodSpecParses) {
  const auto parsed = ParseSweepSpec(kGoodSpec);
  ASSERT_TRUE(parsed.ok()) << FormatProblems(parsed.problems);
  const SweepSpec& s = parsed.value;
  EXPECT_EQ(s.name, "quick-mu1");
  EXPECT_EQ(s.pressure_hat, (std::vector<double>{2e-4, 5e-4}));
  ASSERT_EQ(s.gamma0_eff.size(), 11u);
  EXPECT_TRUE(s.gamma0_over_pressure.empty());
  // Decades come out exactly, so a logspace and a list meet on the same jobs.
  const std::vector<double> decades = {1e-5, 1e-4, 1e-3, 1e-2, 1e-1, 1.0};
  for (std::size_t i = 0; i < decades.size(); ++i) EXPECT_EQ(s.gamma0_eff[2 * i], decades[i]);
  EXPECT_NEAR(s.gamma0_eff[1], std::sqrt(1e-5 * 1e-4), 1e-18);
  EXPECT_EQ(s.omega_hat_over_2pi, (std::vector<double>{1e-3}));
  EXPECT_EQ(s.mu, (std::vector<double>{1.0}));
  EXPECT_EQ(s.N, (std::vector<int>{512}));
  EXPECT_EQ(s.seeds, (std::vector<std::uint64_t>{1}));
  EXPECT_EQ(s.shear.cycles_discard, 2);
  EXPECT_EQ(s.shear.cycles_average, 3);
  EXPECT_EQ(s.shear.dt, 0.05);
  EXPECT_EQ(s.prep.dt, 0.05);
  EXPECT_EQ(s.beta_min, 0.5);
  EXPECT_EQ(s.beta_max, 2.0);
  EXPECT_EQ(s.source, Good());
}

TEST(SweepSpec, RefineIsReadAndLeavesTheJobKeysAlone) {
  const auto plain = ParseSweepSpec(kGoodSpec);
  ASSERT_TRUE(plain.ok());
  EXPECT_FALSE(plain.value.refine.has_value());
  const auto refined =
      ParseSweepSpec(With("/refine", {{"target_error", 0.015}, {"max_jobs", 47}, {"batch", 3}}));
  ASSERT_TRUE(refined.ok()) << FormatProblems(refined.problems);
  ASSERT_TRUE(refined.value.refine.has_value());
  EXPECT_EQ(refined.value.refine->target_beta_prime, 0.015);
  EXPECT_EQ(refined.value.refine->target_beta_double_prime, 0.015);
  EXPECT_EQ(refined.value.refine->max_jobs, 47);
  EXPECT_EQ(refined.value.refine->batch, 3);
  const auto each = ParseSweepSpec(With(
      "/refine",
      {{"target_error", {{"beta_prime", 0.015}, {"beta_double_prime", 0.27}}}, {"max_jobs", 47}}));
  ASSERT_TRUE(each.ok()) << FormatProblems(each.problems);
  EXPECT_EQ(each.value.refine->target_beta_prime, 0.015);
  EXPECT_EQ(each.value.refine->target_beta_double_prime, 0.27);
  const auto no_batch = ParseSweepSpec(With("/refine", {{"target_error", 0.1}, {"max_jobs", 1}}));
  ASSERT_TRUE(no_batch.ok()) << FormatProblems(no_batch.problems);
  EXPECT_EQ(no_batch.value.refine->batch, 0) << "default: one per pressure";
  const auto a = Expand(plain.value), b = Expand(refined.value);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) EXPECT_EQ(JobKey(a[i]), JobKey(b[i]));
}

TEST(SweepSpec, JobOfIsTheJobExpandMakes) {
  const auto parsed = ParseSweepSpec(With("/protocol/preparation", {{"mu_growth", "job"}}));
  ASSERT_TRUE(parsed.ok()) << FormatProblems(parsed.problems);
  for (const dem::JobParams& j : Expand(parsed.value)) {
    const dem::JobParams k =
        JobOf(parsed.value, j.N, j.seed, j.pressure_hat, j.mu, j.omega_hat_over_2pi, j.gamma0_eff);
    EXPECT_EQ(JobKey(k), JobKey(j));
    EXPECT_EQ(PrepKey(k), PrepKey(j));
  }
}

TEST(SweepSpec, OmittedProtocolFieldsKeepTheEngineDefaults) {
  json doc = Good();
  doc.erase("protocol");
  doc.erase("fit");
  doc["system"].erase("seeds");
  const auto parsed = ParseSweepSpec(doc);
  ASSERT_TRUE(parsed.ok()) << FormatProblems(parsed.problems);
  const dem::JobParams defaults;
  dem::JobParams job = Expand(parsed.value).front();
  EXPECT_EQ(CanonicalJob(job)["preparation"], CanonicalJob(defaults)["preparation"]);
  EXPECT_EQ(CanonicalJob(job)["shear"], CanonicalJob(defaults)["shear"]);
  EXPECT_EQ(parsed.value.seeds, (std::vector<std::uint64_t>{1}));
  EXPECT_FALSE(parsed.value.mu_growth_from_job);
}

TEST(SweepSpec, ProtocolDtSetsBothStagesUnlessPreparationDtIsGiven) {
  auto parsed = ParseSweepSpec(With("/protocol/dt", 0.04));
  ASSERT_TRUE(parsed.ok());
  EXPECT_EQ(parsed.value.shear.dt, 0.04);
  EXPECT_EQ(parsed.value.prep.dt, 0.04);
  parsed = ParseSweepSpec(With("/protocol/preparation", {{"dt", 0.02}}));
  ASSERT_TRUE(parsed.ok());
  EXPECT_EQ(parsed.value.shear.dt, 0.05);
  EXPECT_EQ(parsed.value.prep.dt, 0.02);
}

TEST(SweepSpec, IntegersWrittenAsWholeFloatsAreAccepted) {
  json doc = Good();
  doc["system"] = {{"N", 512.0}, {"seeds", {2.0, 3}}};
  doc["protocol"]["cycles_discard"] = 3.0;
  doc["grid"]["gamma0_eff"]["logspace"]["num"] = 11.0;
  const auto parsed = ParseSweepSpec(doc);
  ASSERT_TRUE(parsed.ok()) << FormatProblems(parsed.problems);
  EXPECT_EQ(parsed.value.N, (std::vector<int>{512}));
  EXPECT_EQ(parsed.value.seeds, (std::vector<std::uint64_t>{2, 3}));
  EXPECT_EQ(parsed.value.shear.cycles_discard, 3);
}

TEST(SweepSpec, AxisForms) {
  json doc = Good();
  doc["grid"]["mu"] = 0.5;
  doc["grid"]["pressure_hat"] = {{"linspace", {{"from", 1e-3}, {"to", 2e-3}, {"num", 5}}}};
  doc["grid"]["omega_hat_over_2pi"] = {{"logspace", {{"from", 1e-3}, {"to", 1e-2}, {"num", 1}}}};
  const auto parsed = ParseSweepSpec(doc);
  ASSERT_TRUE(parsed.ok()) << FormatProblems(parsed.problems);
  EXPECT_EQ(parsed.value.mu, (std::vector<double>{0.5}));
  const std::vector<double> expected = {1e-3, 1.25e-3, 1.5e-3, 1.75e-3, 2e-3};
  ASSERT_EQ(parsed.value.pressure_hat.size(), 5u);
  for (std::size_t i = 0; i < 5; ++i) EXPECT_DOUBLE_EQ(parsed.value.pressure_hat[i], expected[i]);
  EXPECT_EQ(parsed.value.pressure_hat.back(), 2e-3);
  EXPECT_EQ(parsed.value.omega_hat_over_2pi, (std::vector<double>{1e-3}));  // num 1: from
}

TEST(SweepSpec, MaxJobsIsConfigurable) {
  EXPECT_TRUE(ParseSweepSpec(kGoodSpec, SpecLimits{22}).ok());
  const auto parsed = ParseSweepSpec(kGoodSpec, SpecLimits{21});
  ASSERT_EQ(parsed.problems.size(), 1u);
  EXPECT_EQ(parsed.problems[0].field, "grid");
  EXPECT_NE(parsed.problems[0].reason.find("22"), std::string::npos) << parsed.problems[0].reason;
}

TEST(SweepSpec, AHugeSpaceIsRejectedBeforeItIsBuilt) {
  const auto parsed = ParseSweepSpec(With("/grid/gamma0_eff/logspace/num", 1e15));
  ASSERT_EQ(parsed.problems.size(), 1u);
  EXPECT_EQ(parsed.problems[0].field, "grid.gamma0_eff.logspace.num");
}

TEST(SweepSpec, FormatProblemsJoinsFieldAndReason) {
  EXPECT_EQ(FormatProblems({{"grid.mu[0]", "must be >= 0"}, {"", "invalid JSON"}}),
            "grid.mu[0]: must be >= 0; invalid JSON");
  EXPECT_EQ(FormatProblems({}), "");
}

// ---- expansion ---------------------------------------------------------------------------

TEST(Expand, CountsAndOrder) {
  json doc = Good();
  doc["grid"]["pressure_hat"] = {2e-4, 5e-4, 1e-3, 2e-3};
  doc["grid"]["mu"] = {0.5, 1.0};
  doc["system"]["seeds"] = {1, 2};
  const auto parsed = ParseSweepSpec(doc);
  ASSERT_TRUE(parsed.ok()) << FormatProblems(parsed.problems);
  const auto jobs = Expand(parsed.value);
  ASSERT_EQ(jobs.size(), 4u * 11u * 1u * 2u * 2u);
  EXPECT_EQ(JobCount(parsed.value), 176);
  // gamma0 innermost, then omega, mu, pressure_hat, seed; N outermost.
  EXPECT_EQ(jobs[0].gamma0_eff, 1e-5);
  EXPECT_EQ(jobs[10].gamma0_eff, 1.0);
  EXPECT_EQ(jobs[10].mu, 0.5);
  EXPECT_EQ(jobs[11].mu, 1.0);
  EXPECT_EQ(jobs[11].gamma0_eff, 1e-5);
  EXPECT_EQ(jobs[21].pressure_hat, 2e-4);
  EXPECT_EQ(jobs[22].pressure_hat, 5e-4);
  EXPECT_EQ(jobs[87].seed, 1u);
  EXPECT_EQ(jobs[88].seed, 2u);
  std::set<std::string> keys;
  for (const auto& j : jobs) keys.insert(JobKey(j));
  EXPECT_EQ(keys.size(), jobs.size());
}

TEST(Expand, NIsTheOutermostAxis) {
  const auto jobs = ExpandText(With("/system/N", {1024, 512}));
  ASSERT_EQ(jobs.size(), 44u);
  EXPECT_EQ(jobs[21].N, 1024);
  EXPECT_EQ(jobs[22].N, 512);
}

TEST(Expand, Gamma0OverPressureIsMultipliedByEachPressure) {
  json doc = Good();
  doc["grid"].erase("gamma0_eff");
  doc["grid"]["gamma0_over_pressure"] = {0.01, 1.0};
  const auto parsed = ParseSweepSpec(doc);
  ASSERT_TRUE(parsed.ok()) << FormatProblems(parsed.problems);
  EXPECT_TRUE(parsed.value.gamma0_eff.empty());
  const auto jobs = Expand(parsed.value);
  ASSERT_EQ(jobs.size(), 4u);
  EXPECT_EQ(jobs[0].gamma0_eff, 0.01 * 2e-4);
  EXPECT_EQ(jobs[1].gamma0_eff, 1.0 * 2e-4);
  EXPECT_EQ(jobs[2].gamma0_eff, 0.01 * 5e-4);
  EXPECT_EQ(jobs[3].gamma0_eff, 1.0 * 5e-4);
}

TEST(Expand, JobMuIsResolvedIntoThePreparation) {
  json doc = Good();
  doc["grid"]["mu"] = {0.25, 1.0};
  doc["protocol"]["preparation"] = {{"mu_compression", "job"}, {"mu_growth", 0.1}};
  const auto parsed = ParseSweepSpec(doc);
  ASSERT_TRUE(parsed.ok()) << FormatProblems(parsed.problems);
  EXPECT_TRUE(parsed.value.mu_compression_from_job);
  for (const auto& job : Expand(parsed.value)) {
    EXPECT_EQ(job.prep.mu_compression, job.mu);
    EXPECT_EQ(job.prep.mu_growth, 0.1);
  }
}

TEST(Expand, HundredThousandJobs) {
  json doc = Good();
  doc["grid"]["pressure_hat"] = {{"logspace", {{"from", 1e-4}, {"to", 1e-2}, {"num", 10}}}};
  doc["grid"]["gamma0_eff"] = {{"logspace", {{"from", 1e-5}, {"to", 1.0}, {"num", 100}}}};
  doc["grid"]["mu"] = {{"linspace", {{"from", 0.0}, {"to", 1.0}, {"num", 10}}}};
  doc["grid"]["omega_hat_over_2pi"] = {{"logspace", {{"from", 1e-4}, {"to", 1e-2}, {"num", 10}}}};
  const auto parsed = ParseSweepSpec(doc);
  ASSERT_TRUE(parsed.ok()) << FormatProblems(parsed.problems);
  EXPECT_EQ(Expand(parsed.value).size(), 100'000u);
  doc["system"]["seeds"] = {1, 2};
  EXPECT_FALSE(ParseSweepSpec(doc).ok());
}

// ---- job specs ---------------------------------------------------------------------------

std::string JobWith(const std::string& pointer, const json& value) {
  json doc = json::parse(kGoodJob);
  const json::json_pointer p(pointer);
  if (value.is_null()) {
    doc.at(p.parent_pointer()).erase(p.back());
  } else {
    doc[p] = value;
  }
  return doc.dump();
}

TEST(JobSpec, Parses) {
  const auto parsed = ParseJobSpec(kGoodJob);
  ASSERT_TRUE(parsed.ok()) << FormatProblems(parsed.problems);
  const dem::JobParams& j = parsed.value;
  EXPECT_EQ(j.N, 512);
  EXPECT_EQ(j.seed, 1u);
  EXPECT_EQ(j.mu, 1.0);
  EXPECT_EQ(j.pressure_hat, 2e-3);
  EXPECT_EQ(j.gamma0_eff, 1e-3);
  EXPECT_EQ(j.omega_hat_over_2pi, 1e-3);
  EXPECT_EQ(j.shear.cycles_discard, 2);
  EXPECT_EQ(j.shear.cycles_average, 3);
}

TEST(JobSpec, SeedDefaultsToOne) {
  const auto parsed = ParseJobSpec(JobWith("/seed", kRemove));
  ASSERT_TRUE(parsed.ok());
  EXPECT_EQ(parsed.value.seed, 1u);
}

TEST(JobSpec, EveryRequiredFieldIsNamedWhenMissing) {
  for (const char* field : {"N", "mu", "pressure_hat", "gamma0_eff", "omega_hat_over_2pi"}) {
    const auto parsed = ParseJobSpec(JobWith(std::string("/") + field, kRemove));
    ASSERT_EQ(parsed.problems.size(), 1u) << field;
    EXPECT_EQ(parsed.problems[0].field, field);
    EXPECT_EQ(parsed.problems[0].reason, "required");
  }
}

TEST(JobSpec, BadValuesAreNamed) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {JobWith("/mu", -1), "mu"},
      {JobWith("/mu", "NaN"), "mu"},
      {JobWith("/pressure_hat", 0), "pressure_hat"},
      {JobWith("/gamma0_eff", -1e-3), "gamma0_eff"},
      {JobWith("/omega_hat_over_2pi", 0), "omega_hat_over_2pi"},
      {JobWith("/N", 510), "N"},
      {JobWith("/N", json::array({512})), "N"},
      {JobWith("/seed", -3), "seed"},
      {JobWith("/extra", 1), "extra"},
      {JobWith("/protocol/dt", 0), "protocol.dt"},
      {JobWith("/protocol/preparation", {{"mu_growth", "jobs"}}), "protocol.preparation.mu_growth"},
      {Replace(kGoodJob, "\"mu\": 1.0", "\"mu\": 1e999"), "mu"},
      {"{\"N\": 512,", ""},
      {"42", ""},
  };
  for (const auto& [text, field] : cases) {
    const auto parsed = ParseJobSpec(text);
    ASSERT_EQ(parsed.problems.size(), 1u) << text << ": " << FormatProblems(parsed.problems);
    EXPECT_EQ(parsed.problems[0].field, field) << text;
    EXPECT_FALSE(parsed.problems[0].reason.empty());
  }
}

TEST(JobSpec, JobMuIsResolved) {
  const auto parsed = ParseJobSpec(
      JobWith("/protocol/preparation", {{"mu_growth", "job"}, {"mu_compression", 0.3}}));
  ASSERT_TRUE(parsed.ok()) << FormatProblems(parsed.problems);
  EXPECT_EQ(parsed.value.prep.mu_growth, 1.0);
  EXPECT_EQ(parsed.value.prep.mu_compression, 0.3);
}

dem::JobParams UnusualJob() {
  dem::JobParams j;
  j.N = 2000;
  j.seed = 9'007'199'254'740'991ULL;
  j.mu = 0.1 + 0.2;  // not a short decimal
  j.pressure_hat = 6e-3;
  j.gamma0_eff = 1.0 / 3.0;
  j.omega_hat_over_2pi = 2.5e-4;
  j.prep = {0.3, 0.01, 1e-7, 123, 2e-4, 5000, 2e-6, 999'999, 0.5, 0.25, 0.025};
  j.shear = {1, 2, 400, 0.04, 72, 0, {}};
  return j;
}

TEST(JobSpec, JobToJsonRoundTrips) {
  dem::JobParams steady = UnusualJob();
  steady.shear.steady = {true, 5, 12};
  std::vector<dem::JobParams> jobs = {dem::JobParams{}, UnusualJob(), steady};
  const auto expanded = ExpandText(kGoodSpec);
  jobs.insert(jobs.end(), expanded.begin(), expanded.end());
  for (const dem::JobParams& job : jobs) {
    const json spec = JobToJson(job);
    const auto parsed = ParseJobSpec(spec.dump());
    ASSERT_TRUE(parsed.ok()) << spec.dump() << ": " << FormatProblems(parsed.problems);
    EXPECT_EQ(JobToJson(parsed.value), spec);
    EXPECT_EQ(CanonicalJob(parsed.value), CanonicalJob(job));
    EXPECT_EQ(JobKey(parsed.value), JobKey(job));
  }
}

TEST(JobSpec, JobToJsonWritesTheContractNames) {
  const json j = JobToJson(dem::JobParams{});
  for (const char* key :
       {"N", "seed", "mu", "pressure_hat", "gamma0_eff", "omega_hat_over_2pi", "protocol"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  EXPECT_EQ(j.size(), 7u);
}

// ---- hostile text: any input gets problems, never a crash, an exception or a huge message --

// Every problem can be printed and sent as JSON (nlohmann's dump throws on invalid UTF-8), and
// none is much longer than the longest reason the parsers write themselves.
void ExpectSafeProblems(const std::vector<Problem>& problems) {
  ASSERT_FALSE(problems.empty());
  EXPECT_LE(problems.size(), kMaxProblems + 1);
  for (const Problem& p : problems) {
    EXPECT_NO_THROW((void)json({{"field", p.field}, {"reason", p.reason}}).dump()) << p.reason;
    EXPECT_LE(p.field.size(), 160u) << p.field;
    EXPECT_LE(p.reason.size(), 600u) << p.reason;
  }
}

// n arrays inside each other: "[[[...]]]".
std::string Nested(std::size_t n) {
  return std::string(n, '[') + std::string(n, ']');
}

// The good spec with "beta_range": [0.5, 2.0] replaced by `value` (text).
std::string WithBetaRange(const std::string& value) {
  return Replace(kGoodSpec, "[0.5, 2.0]", value);
}

TEST(HostileText, DeepNestingIsAProblemAtItsPathNotACrash) {
  const auto parsed = ParseSweepSpecText(WithBetaRange(Nested(75'000)));
  ExpectSafeProblems(parsed.problems);
  ASSERT_EQ(parsed.problems.size(), 1u) << FormatProblems(parsed.problems);
  EXPECT_TRUE(parsed.problems[0].field.starts_with("fit.beta_range[0][0]"))
      << parsed.problems[0].field;
  EXPECT_NE(parsed.problems[0].reason.find("deeper than 64"), std::string::npos)
      << parsed.problems[0].reason;

  const auto job = ParseJobSpecText(Replace(kGoodJob, "\"dt\": 0.05", "\"dt\": " + Nested(75'000)));
  ExpectSafeProblems(job.problems);
  ASSERT_EQ(job.problems.size(), 1u) << FormatProblems(job.problems);
  EXPECT_TRUE(job.problems[0].field.starts_with("protocol.dt[0]")) << job.problems[0].field;
}

TEST(HostileText, NestingUpTo64LevelsIsParsedAndDeeperIsNot) {
  // At fit.beta_range the document is already 2 deep.
  const auto at_limit = ParseSweepSpecText(WithBetaRange("[" + Nested(61) + ", 1]"));
  ASSERT_EQ(at_limit.problems.size(), 1u) << FormatProblems(at_limit.problems);
  EXPECT_EQ(at_limit.problems[0].field, "fit.beta_range[0]") << "a schema problem, not depth";
  const auto beyond = ParseSweepSpecText(WithBetaRange("[" + Nested(62) + ", 1]"));
  ASSERT_EQ(beyond.problems.size(), 1u) << FormatProblems(beyond.problems);
  EXPECT_NE(beyond.problems[0].reason.find("deeper than 64"), std::string::npos);
}

TEST(HostileText, ADeepDocumentBuiltInCodeIsShownShort) {
  // Reasons used to dump the offending value whole, recursively: 75 000 levels overflowed the
  // stack.
  json deep = json::array();
  json* inner = &deep;
  for (int i = 0; i < 75'000; ++i) inner = &inner->emplace_back(json::array());
  json doc = Good();
  doc["fit"]["beta_range"] = std::move(deep);
  const auto parsed = ParseSweepSpec(doc);
  ExpectSafeProblems(parsed.problems);
  ASSERT_EQ(parsed.problems.size(), 1u);
  EXPECT_EQ(parsed.problems[0].field, "fit.beta_range");
  EXPECT_NE(parsed.problems[0].reason.find("got [[[...]]]"), std::string::npos)
      << parsed.problems[0].reason;
}

TEST(HostileText, InvalidUtf8InAValueIsNamedWithItsByte) {
  const std::string name = Replace(kGoodSpec, "\"quick-mu1\"", "\"quick\xff\"");
  const auto parsed = ParseSweepSpecText(name);
  ExpectSafeProblems(parsed.problems);
  ASSERT_EQ(parsed.problems.size(), 1u);
  EXPECT_EQ(parsed.problems[0].field, "name");
  EXPECT_NE(parsed.problems[0].reason.find("invalid UTF-8 at byte 16"), std::string::npos)
      << parsed.problems[0].reason;

  // A truncated two-byte sequence, inside a list.
  const auto in_list =
      ParseSweepSpecText(Replace(kGoodSpec, "\"mu\": [1.0]", "\"mu\": [1.0, \"\xc3(\"]"));
  ExpectSafeProblems(in_list.problems);
  ASSERT_EQ(in_list.problems.size(), 1u);
  EXPECT_EQ(in_list.problems[0].field, "grid.mu[1]");
  EXPECT_NE(in_list.problems[0].reason.find("invalid UTF-8"), std::string::npos);
}

TEST(HostileText, InvalidUtf8InAKeyIsNamedAtItsObject) {
  const auto parsed =
      ParseSweepSpecText(Replace(kGoodSpec, "\"mu\": [1.0]", "\"mu\": [1.0], \"\xed\xa0\x80\": 1"));
  ExpectSafeProblems(parsed.problems);
  ASSERT_EQ(parsed.problems.size(), 1u);
  EXPECT_EQ(parsed.problems[0].field, "grid");
  EXPECT_NE(parsed.problems[0].reason.find("invalid UTF-8"), std::string::npos)
      << parsed.problems[0].reason;

  const auto job = ParseJobSpecText("{\"N\": 512, \"\xfe\": 1}");
  ExpectSafeProblems(job.problems);
  EXPECT_NE(job.problems[0].reason.find("invalid UTF-8 at byte 13"), std::string::npos)
      << job.problems[0].reason;
}

TEST(HostileText, InvalidUtf8InADocumentBuiltInCodeIsAProblem) {
  json doc = Good();
  doc["name"] = "bad\xff";
  doc["grid"]["mu\xff"] = "x\xfe";
  const auto parsed = ParseSweepSpec(doc);
  ExpectSafeProblems(parsed.problems);
  std::set<std::string> fields;
  for (const Problem& p : parsed.problems) fields.insert(p.field);
  EXPECT_TRUE(fields.contains("name")) << FormatProblems(parsed.problems);
  EXPECT_TRUE(fields.contains("grid.\"mu\xEF\xBF\xBD\"")) << FormatProblems(parsed.problems);
}

TEST(HostileText, RepeatedKeysAreNamedAtTheirPath) {
  const auto parsed =
      ParseSweepSpecText(Replace(kGoodSpec, "\"num\": 11", "\"num\": 11, \"num\": 12"));
  ASSERT_EQ(parsed.problems.size(), 1u) << FormatProblems(parsed.problems);
  EXPECT_EQ(parsed.problems[0].field, "grid.gamma0_eff.logspace.num");
  EXPECT_NE(parsed.problems[0].reason.find("repeated key"), std::string::npos);
  EXPECT_TRUE(parsed.value.name.empty()) << "the last value must not win";

  const auto job = ParseJobSpecText(Replace(kGoodJob, "\"seed\": 1", "\"seed\": 1, \"seed\": 2"));
  ASSERT_EQ(job.problems.size(), 1u) << FormatProblems(job.problems);
  EXPECT_EQ(job.problems[0].field, "seed");
}

TEST(HostileText, NumbersBeyondADoubleAreNamedWithTheirByte) {
  for (const std::string& number :
       std::vector<std::string>{"1e999", "-1e999", "1" + std::string(500, '0') + "e999"}) {
    const auto parsed =
        ParseSweepSpecText(Replace(kGoodSpec, "\"mu\": [1.0]", "\"mu\": [1.0, " + number + "]"));
    ExpectSafeProblems(parsed.problems);
    ASSERT_EQ(parsed.problems.size(), 1u) << FormatProblems(parsed.problems);
    EXPECT_EQ(parsed.problems[0].field, "grid.mu[1]");
    EXPECT_NE(parsed.problems[0].reason.find("does not fit in a double"), std::string::npos);
    EXPECT_NE(parsed.problems[0].reason.find("at byte"), std::string::npos);
    EXPECT_NE(parsed.problems[0].reason.find(number.substr(0, 5)), std::string::npos);
  }
}

TEST(HostileText, LongValuesAndKeysAreCutInMessages) {
  const std::string huge(100'000, 'x');
  const auto value =
      ParseSweepSpecText(Replace(kGoodSpec, "\"dt\": 0.05", "\"dt\": \"" + huge + "\""));
  ExpectSafeProblems(value.problems);
  ASSERT_EQ(value.problems.size(), 1u);
  EXPECT_EQ(value.problems[0].field, "protocol.dt");
  EXPECT_NE(value.problems[0].reason.find("xxxx\"…"), std::string::npos)
      << value.problems[0].reason;

  const auto key = ParseSweepSpecText(Replace(kGoodSpec, "\"dt\": 0.05", "\"" + huge + "\": 1"));
  ExpectSafeProblems(key.problems);
  ASSERT_EQ(key.problems.size(), 1u);
  EXPECT_TRUE(key.problems[0].field.starts_with("protocol.\"xxxx")) << key.problems[0].field;

  // A string cut in the middle of the document: the library quotes all of it as read so far.
  const auto open_string = ParseSweepSpecText("{\"name\": \"" + huge + "\xff" + huge);
  ExpectSafeProblems(open_string.problems);
}

TEST(HostileText, ControlCharactersInKeysAreEscapedInFieldPaths) {
  const auto parsed = ParseSweepSpecText(Replace(kGoodSpec, "\"dt\": 0.05", "\"d\\u0000t\": 1"));
  ASSERT_EQ(parsed.problems.size(), 1u);
  EXPECT_EQ(parsed.problems[0].field, "protocol.\"d\\u0000t\"");
}

TEST(HostileText, ManyProblemsAreCapped) {
  std::string list = "[\"a\"";
  for (int i = 0; i < 999; ++i) list += ", \"a\"";
  const auto parsed = ParseSweepSpecText(Replace(kGoodSpec, "[1.0]", list + "]"));
  ExpectSafeProblems(parsed.problems);
  ASSERT_EQ(parsed.problems.size(), kMaxProblems + 1);
  EXPECT_EQ(parsed.problems.back().reason, "and 900 more problems not listed");
}

TEST(HostileText, TextAboveTheSizeLimitIsRefusedUnread) {
  SpecLimits limits;
  limits.max_text_bytes = 100;
  const auto parsed = ParseSweepSpecText(kGoodSpec, limits);
  ASSERT_EQ(parsed.problems.size(), 1u);
  EXPECT_NE(parsed.problems[0].reason.find("above the limit of 100"), std::string::npos);
  EXPECT_TRUE(ParseSweepSpecText(kGoodSpec).ok());
}

TEST(HostileText, OtherBadTextIsNamed) {
  const std::vector<std::string> texts = {"",
                                          "\xef\xbb\xbf",
                                          "{",
                                          "}",
                                          "{\"name\": \"\\ud800\"}",
                                          "{\"name\": \"a\x01\"}",
                                          std::string("{\"name\": \"a\0b\"}", 14),
                                          "nul",
                                          "{\"name\"::}",
                                          "[1e999, " + Nested(100)};
  for (const std::string& text : texts) {
    const auto parsed = ParseSweepSpecText(text);
    ExpectSafeProblems(parsed.problems);
    const auto job = ParseJobSpecText(text);
    ExpectSafeProblems(job.problems);
  }
}

// ---- keys --------------------------------------------------------------------------------

std::string KeyOfJobText(const std::string& text) {
  const auto parsed = ParseJobSpec(text);
  EXPECT_TRUE(parsed.ok()) << FormatProblems(parsed.problems);
  return JobKey(parsed.value);
}

TEST(Keys, AreLowercaseHexSha256) {
  for (const std::string& key : {JobKey(dem::JobParams{}), PrepKey(dem::JobParams{})}) {
    ASSERT_EQ(key.size(), 64u);
    EXPECT_EQ(key.find_first_not_of("0123456789abcdef"), std::string::npos) << key;
  }
  EXPECT_NE(JobKey(dem::JobParams{}), PrepKey(dem::JobParams{}));
}

TEST(Keys, SameNumberWrittenDifferentlyGivesTheSameKey) {
  const std::string key = KeyOfJobText(kGoodJob);
  EXPECT_EQ(KeyOfJobText(Replace(kGoodJob, "\"mu\": 1.0", "\"mu\": 1")), key);
  EXPECT_EQ(KeyOfJobText(Replace(kGoodJob, "\"mu\": 1.0", "\"mu\": 1e0")), key);
  EXPECT_EQ(KeyOfJobText(Replace(kGoodJob, "\"pressure_hat\": 2e-3", "\"pressure_hat\": 0.002")),
            key);
  EXPECT_EQ(KeyOfJobText(Replace(kGoodJob, "\"N\": 512", "\"N\": 512.0")), key);
  EXPECT_EQ(KeyOfJobText(Replace(kGoodJob, "\"cycles_discard\": 2", "\"cycles_discard\": 2.0")),
            key);
  // Defaults written out or left implicit are the same job.
  EXPECT_EQ(KeyOfJobText(JobWith("/protocol/samples_per_cycle", 200)), key);
}

// Keys computed before cycles_discard "auto" existed: a fixed count keeps its key exactly.
TEST(Keys, AFixedCyclesDiscardKeepsTodaysKey) {
  EXPECT_EQ(JobKey(dem::JobParams{}),
            "10cb46c34c5768a2e508c5c40199d9cfc0167b1efe3ccd602d084a1cd767f41f");
  EXPECT_EQ(KeyOfJobText(kGoodJob),
            "57092aa2f1b0e0ceba9dc01ab5fb9e23373426b4f77d521dd8dd010cbb8e23db");
}

TEST(Keys, CyclesDiscardAutoAndItsBoundsArePartOfTheKey) {
  const std::string fixed = KeyOfJobText(kGoodJob);
  const json automatic = json::parse(JobWith("/protocol/cycles_discard", "auto"));
  const std::string key = KeyOfJobText(automatic.dump());
  EXPECT_NE(key, fixed);
  json with_max = automatic;
  with_max["protocol"]["cycles_discard_max"] = 12;
  EXPECT_NE(KeyOfJobText(with_max.dump()), key);
  json defaults = automatic;
  defaults["protocol"]["cycles_discard_min"] = 4;
  defaults["protocol"]["cycles_discard_max"] = 10;
  EXPECT_EQ(KeyOfJobText(defaults.dump()), key);
  const auto parsed = ParseJobSpec(automatic.dump());
  ASSERT_TRUE(parsed.ok()) << FormatProblems(parsed.problems);
  EXPECT_TRUE(parsed.value.shear.steady.on);
  const json canonical = CanonicalJob(parsed.value)["shear"];
  EXPECT_EQ(canonical["cycles_discard"], "auto");
  EXPECT_EQ(canonical["cycles_discard_min"], 4);
  EXPECT_EQ(canonical["cycles_discard_max"], 10);
  EXPECT_EQ(canonical["cycles_discard_test"], dem::kSteadyTestName);
  // The fast path of large grids builds the same text.
  EXPECT_EQ(JobKey(parsed.value, CanonicalProtocolOf(parsed.value)), JobKey(parsed.value));
  EXPECT_EQ(JobToJson(parsed.value)["protocol"].count("cycles_discard_test"), 0u);
}

TEST(JobSpec, CyclesDiscardAutoProblemsNameTheirField) {
  struct Case {
    const char* name;
    json protocol;
    const char* field;
  };
  const std::vector<Case> cases = {
      {"other_string", {{"cycles_discard", "steady"}}, "protocol.cycles_discard"},
      {"min_without_auto",
       {{"cycles_discard", 2}, {"cycles_discard_min", 5}},
       "protocol.cycles_discard_min"},
      {"max_without_auto", {{"cycles_discard_max", 5}}, "protocol.cycles_discard_max"},
      {"min_below_window",
       {{"cycles_discard", "auto"}, {"cycles_discard_min", 2}},
       "protocol.cycles_discard_min"},
      {"max_below_min",
       {{"cycles_discard", "auto"}, {"cycles_discard_min", 8}, {"cycles_discard_max", 6}},
       "protocol.cycles_discard_max"},
      {"min_above_default_max",
       {{"cycles_discard", "auto"}, {"cycles_discard_min", 12}},
       "protocol.cycles_discard_max"},
      {"max_fraction",
       {{"cycles_discard", "auto"}, {"cycles_discard_max", 6.5}},
       "protocol.cycles_discard_max"},
  };
  for (const Case& c : cases) {
    json job = json::parse(kGoodJob);
    job["protocol"] = c.protocol;
    const auto parsed = ParseJobSpec(job.dump());
    ASSERT_FALSE(parsed.ok()) << c.name;
    ASSERT_EQ(parsed.problems.size(), 1u) << c.name << ": " << FormatProblems(parsed.problems);
    EXPECT_EQ(parsed.problems[0].field, c.field) << c.name << ": " << parsed.problems[0].reason;
  }
  json spec = Good();
  spec["protocol"]["cycles_discard"] = "auto";
  spec["protocol"]["cycles_discard_max"] = 7;
  const auto sweep = ParseSweepSpec(spec.dump());
  ASSERT_TRUE(sweep.ok()) << FormatProblems(sweep.problems);
  for (const dem::JobParams& j : Expand(sweep.value)) {
    EXPECT_TRUE(j.shear.steady.on);
    EXPECT_EQ(j.shear.steady.max, 7);
  }
}

TEST(Keys, NegativeZeroIsZero) {
  dem::JobParams a, b;
  a.prep.mu_growth = 0.0;
  b.prep.mu_growth = -0.0;
  EXPECT_EQ(JobKey(a), JobKey(b));
  EXPECT_EQ(PrepKey(a), PrepKey(b));
}

TEST(Keys, CanonicalFormIsPinned) {
  // Changing this text re-keys every stored job and packing: bump dem::kEngineVersion instead
  // when results change, and change the form only on purpose.
  const std::string expected =
      std::string(R"({"N":512,"engine":")") + dem::kEngineVersion +
      R"(","gamma0_eff":0.001,"mu":1,"omega_hat_over_2pi":0.001,"preparation":{)"
      R"("compress_step_cap":4000000,"compress_vn_rel_tol":1e-04,"compress_wall_speed_tol":1e-06,)"
      R"("compress_window":10000,"dt":0.05,"growth_increment":0.02,"growth_relax_cap":2000000,)"
      R"("growth_vn_tol":2e-07,"mu_compression":0,"mu_growth":0,"phi_ini":0.24},)"
      R"("pressure_hat":0.002,"seed":1,"shear":{"angular_bins":36,"cycles_average":10,)"
      R"("cycles_discard":10,"dt":0.05,"samples_per_cycle":200,"snapshots":4}})";
  EXPECT_EQ(CanonicalDump(CanonicalJob(dem::JobParams{})), expected);
  EXPECT_EQ(CanonicalJob(dem::JobParams{})["engine"], dem::kEngineVersion);
  EXPECT_EQ(CanonicalPreparation(dem::JobParams{})["engine"], dem::kEngineVersion);
}

struct Mutation {
  std::string name;
  std::function<void(dem::JobParams&)> apply;
};

std::vector<Mutation> PreparationMutations() {
  return {
      {"N", [](dem::JobParams& j) { j.N = 1024; }},
      {"seed", [](dem::JobParams& j) { j.seed = 2; }},
      {"pressure_hat", [](dem::JobParams& j) { j.pressure_hat = 2.0000000000000004e-3; }},
      {"phi_ini", [](dem::JobParams& j) { j.prep.phi_ini = 0.25; }},
      {"growth_increment", [](dem::JobParams& j) { j.prep.growth_increment = 0.01; }},
      {"growth_vn_tol", [](dem::JobParams& j) { j.prep.growth_vn_tol = 1e-7; }},
      {"growth_relax_cap", [](dem::JobParams& j) { j.prep.growth_relax_cap += 1; }},
      {"compress_vn_rel_tol", [](dem::JobParams& j) { j.prep.compress_vn_rel_tol = 1e-5; }},
      {"compress_window", [](dem::JobParams& j) { j.prep.compress_window = 20'000; }},
      {"compress_wall_speed_tol", [](dem::JobParams& j) { j.prep.compress_wall_speed_tol = 1e-7; }},
      {"compress_step_cap", [](dem::JobParams& j) { j.prep.compress_step_cap += 1; }},
      {"mu_growth", [](dem::JobParams& j) { j.prep.mu_growth = 1.0; }},
      {"mu_compression", [](dem::JobParams& j) { j.prep.mu_compression = 1.0; }},
      {"prep.dt", [](dem::JobParams& j) { j.prep.dt = 0.04; }},
  };
}

std::vector<Mutation> ShearOnlyMutations() {
  return {
      {"mu", [](dem::JobParams& j) { j.mu = 0.5; }},
      {"gamma0_eff", [](dem::JobParams& j) { j.gamma0_eff = 2e-3; }},
      {"omega_hat_over_2pi", [](dem::JobParams& j) { j.omega_hat_over_2pi = 2e-3; }},
      {"cycles_discard", [](dem::JobParams& j) { j.shear.cycles_discard = 11; }},
      {"cycles_average", [](dem::JobParams& j) { j.shear.cycles_average = 11; }},
      {"samples_per_cycle", [](dem::JobParams& j) { j.shear.samples_per_cycle = 204; }},
      {"shear.dt", [](dem::JobParams& j) { j.shear.dt = 0.04; }},
      {"angular_bins", [](dem::JobParams& j) { j.shear.angular_bins = 72; }},
      {"snapshots", [](dem::JobParams& j) { j.shear.snapshots = 0; }},
  };
}

// Leaves of the canonical JSON as "a.b" -> dumped value.
void Flatten(const json& v, const std::string& prefix, std::map<std::string, std::string>& out) {
  if (!v.is_object()) {
    out[prefix] = v.dump();
    return;
  }
  for (const auto& [k, sub] : v.items()) Flatten(sub, prefix.empty() ? k : prefix + "." + k, out);
}

std::set<std::string> ChangedLeaves(const json& a, const json& b) {
  std::map<std::string, std::string> fa, fb;
  Flatten(a, "", fa);
  Flatten(b, "", fb);
  std::set<std::string> changed;
  for (const auto& [k, v] : fa) {
    if (fb[k] != v) changed.insert(k);
  }
  return changed;
}

TEST(Keys, EveryResultChangingFieldChangesTheJobKey) {
  const dem::JobParams base;
  std::set<std::string> covered;
  std::vector<Mutation> all = PreparationMutations();
  for (auto& m : ShearOnlyMutations()) all.push_back(m);
  for (const Mutation& m : all) {
    dem::JobParams changed = base;
    m.apply(changed);
    EXPECT_NE(JobKey(changed), JobKey(base)) << m.name;
    const auto leaves = ChangedLeaves(CanonicalJob(base), CanonicalJob(changed));
    EXPECT_EQ(leaves.size(), 1u) << m.name;
    covered.insert(leaves.begin(), leaves.end());
  }
  // Every field of the canonical form (but the engine) was changed by one mutation.
  std::map<std::string, std::string> leaves;
  Flatten(CanonicalJob(base), "", leaves);
  leaves.erase("engine");
  std::set<std::string> all_leaves;
  for (const auto& [k, v] : leaves) all_leaves.insert(k);
  EXPECT_EQ(covered, all_leaves);
}

// Keys of stored campaigns must never drift: a change of the canonical form is a change of
// every job's identity. These are the keys of the first release.
TEST(Keys, AreStableAcrossReleases) {
  const dem::JobParams base;
  EXPECT_EQ(JobKey(base), "10cb46c34c5768a2e508c5c40199d9cfc0167b1efe3ccd602d084a1cd767f41f");
  EXPECT_EQ(PrepKey(base), "90701dacd5f878f0718680993b5c3233f41414b2c2f7e9a5dfc199e16b21742f");
  dem::JobParams b;
  b.N = 4000;
  b.seed = 18446744073709551615ull;
  b.mu = 0.01;
  b.pressure_hat = 2e-5;
  b.gamma0_eff = 1.0 / 3.0;
  b.omega_hat_over_2pi = 1e-4;
  b.prep.mu_growth = 0.1;
  b.prep.dt = 0.025;
  b.shear.snapshots = 0;
  b.shear.cycles_average = 7;
  EXPECT_EQ(JobKey(b), "3344ba743241c1cbd218b2044f5fbc35701f16740b2370488a932f0bb0b7d6dc");
  EXPECT_EQ(PrepKey(b), "a0b729c2ea370a3f39f86e43ff535b9e570fec988e5aba376a7b9daae518799d");
}

// The text a key hashes, written out field by field for speed, is the canonical JSON's dump.
TEST(Keys, CanonicalTextIsTheDumpOfTheCanonicalJob) {
  std::vector<dem::JobParams> jobs;
  const dem::JobParams base;
  jobs.push_back(base);
  std::vector<Mutation> all = PreparationMutations();
  for (auto& m : ShearOnlyMutations()) all.push_back(m);
  for (const Mutation& m : all) {
    dem::JobParams changed = base;
    m.apply(changed);
    jobs.push_back(changed);
  }
  for (double v : {0.0, -0.0, 1e-300, 0.1, 1.0 / 3.0, 123456789.0, 5e-324}) {
    dem::JobParams j = base;
    j.mu = v;
    j.gamma0_eff = v;
    j.pressure_hat = v;
    j.omega_hat_over_2pi = v;
    j.seed = static_cast<std::uint64_t>(v * 1e3) + 18446744073709551000ull;
    j.N = 4 * static_cast<int>(1 + v);
    jobs.push_back(j);
  }
  for (const dem::JobParams& j : jobs) {
    const std::string text = CanonicalJobText(j, CanonicalProtocolOf(j));
    EXPECT_EQ(text, CanonicalDump(CanonicalJob(j)));
    EXPECT_EQ(JobKey(j), base::Sha256Hex(text));
  }
}

TEST(Keys, PrepKeyIgnoresEverythingOfTheShear) {
  const dem::JobParams base;
  for (const Mutation& m : ShearOnlyMutations()) {
    dem::JobParams changed = base;
    m.apply(changed);
    EXPECT_EQ(PrepKey(changed), PrepKey(base)) << m.name;
  }
}

TEST(Keys, PrepKeyFollowsEveryPreparationField) {
  const dem::JobParams base;
  for (const Mutation& m : PreparationMutations()) {
    dem::JobParams changed = base;
    m.apply(changed);
    EXPECT_NE(PrepKey(changed), PrepKey(base)) << m.name;
  }
}

TEST(Keys, FrictionlessPreparationIsSharedAcrossMuGammaAndOmega) {
  json doc = Good();
  doc["grid"]["mu"] = {0.1, 1.0};
  doc["grid"]["omega_hat_over_2pi"] = {1e-3, 1e-4};
  std::map<double, std::set<std::string>> keys_by_pressure;
  for (const auto& job : ExpandText(doc.dump()))
    keys_by_pressure[job.pressure_hat].insert(PrepKey(job));
  ASSERT_EQ(keys_by_pressure.size(), 2u);
  for (const auto& [p, keys] : keys_by_pressure) EXPECT_EQ(keys.size(), 1u) << p;
  EXPECT_NE(*keys_by_pressure[2e-4].begin(), *keys_by_pressure[5e-4].begin());
}

TEST(Keys, FrictionalPreparationDependsOnMu) {
  json doc = Good();
  doc["grid"]["mu"] = {0.1, 1.0};
  doc["protocol"]["preparation"] = {{"mu_compression", "job"}};
  std::map<double, std::set<std::string>> keys_by_mu;
  for (const auto& job : ExpandText(doc.dump())) {
    if (job.pressure_hat == 2e-4) keys_by_mu[job.mu].insert(PrepKey(job));
  }
  ASSERT_EQ(keys_by_mu.size(), 2u);
  EXPECT_EQ(keys_by_mu[0.1].size(), 1u);
  EXPECT_EQ(keys_by_mu[1.0].size(), 1u);
  EXPECT_NE(*keys_by_mu[0.1].begin(), *keys_by_mu[1.0].begin());
}

// ---- the JSON Schemas in schema/ against what the parsers accept ------------------------

json LoadSchema(const std::string& file) {
  std::ifstream in(std::string(GS_SCHEMA_DIR) + "/" + file);
  EXPECT_TRUE(in.good()) << file;
  std::stringstream text;
  text << in.rdbuf();
  return json::parse(text.str());
}

const json& SweepSchema() {
  static const json schema = LoadSchema("sweep-spec.schema.json");
  return schema;
}

const json& JobSchema() {
  static const json schema = LoadSchema("job-spec.schema.json");
  return schema;
}

const json& Deref(const json& root, const json& node) {
  if (!node.contains("$ref")) return node;
  const std::string ref = node["$ref"];
  EXPECT_EQ(ref.rfind("#/", 0), 0u) << "only local references: " << ref;
  return Deref(root, root.at(json::json_pointer(ref.substr(1))));
}

// Calls visit on the node and on every schema below it that applies to the same value.
void ForEachAlternative(const json& root, const json& node,
                        const std::function<void(const json&)>& visit) {
  const json& n = Deref(root, node);
  visit(n);
  for (const char* key : {"oneOf", "anyOf", "allOf"}) {
    if (n.contains(key)) {
      for (const json& branch : n[key]) ForEachAlternative(root, branch, visit);
    }
  }
  if (n.contains("items") && n["items"].is_object()) ForEachAlternative(root, n["items"], visit);
}

void CollectPaths(const json& root, const json& node, const std::string& prefix,
                  std::set<std::string>& out) {
  ForEachAlternative(root, node, [&](const json& n) {
    if (!n.contains("properties")) return;
    for (const auto& [key, sub] : n["properties"].items()) {
      const std::string path = prefix.empty() ? key : prefix + "." + key;
      out.insert(path);
      CollectPaths(root, sub, path, out);
    }
  });
}

// The schema nodes that describe the value at a dotted path.
std::vector<const json*> NodesAt(const json& root, const std::string& path) {
  std::vector<const json*> nodes = {&root};
  std::stringstream parts(path);
  std::string part;
  while (std::getline(parts, part, '.')) {
    std::vector<const json*> next;
    for (const json* node : nodes) {
      ForEachAlternative(root, *node, [&](const json& n) {
        if (n.contains("properties") && n["properties"].contains(part)) {
          next.push_back(&n["properties"][part]);
        }
      });
    }
    nodes = next;
  }
  return nodes;
}

const json* NumericSchema(const json& root, const std::string& path) {
  const json* found = nullptr;
  for (const json* node : NodesAt(root, path)) {
    ForEachAlternative(root, *node, [&](const json& n) {
      if (found == nullptr && n.contains("type") &&
          (n["type"] == "number" || n["type"] == "integer")) {
        found = &n;
      }
    });
  }
  return found;
}

bool AcceptsJob(const json& root, const std::string& path) {
  bool found = false;
  for (const json* node : NodesAt(root, path)) {
    ForEachAlternative(root, *node, [&](const json& n) {
      found = found || (n.contains("const") && n["const"] == "job");
    });
  }
  return found;
}

std::set<std::string> PathsOf(const std::vector<FieldRule>& rules) {
  std::set<std::string> paths;
  for (const FieldRule& r : rules) paths.insert(r.path);
  return paths;
}

void ExpectSameFields(const json& schema, const std::vector<FieldRule>& rules) {
  std::set<std::string> in_schema;
  CollectPaths(schema, schema, "", in_schema);
  const std::set<std::string> in_parser = PathsOf(rules);
  for (const std::string& p : in_parser) EXPECT_TRUE(in_schema.count(p)) << "not in schema: " << p;
  for (const std::string& p : in_schema) EXPECT_TRUE(in_parser.count(p)) << "not in parser: " << p;
}

void ExpectBound(const json& n, const char* inclusive, const char* exclusive, double value,
                 bool is_exclusive, const std::string& path) {
  if (!std::isfinite(value)) {
    EXPECT_FALSE(n.contains(inclusive) || n.contains(exclusive)) << path;
    return;
  }
  const char* present = is_exclusive ? exclusive : inclusive;
  const char* absent = is_exclusive ? inclusive : exclusive;
  ASSERT_TRUE(n.contains(present)) << path << " lacks " << present;
  EXPECT_EQ(n[present].get<double>(), value) << path << " " << present;
  EXPECT_FALSE(n.contains(absent)) << path << " has " << absent;
}

void ExpectSameRanges(const json& schema, const std::vector<FieldRule>& rules) {
  for (const FieldRule& rule : rules) {
    EXPECT_EQ(AcceptsJob(schema, rule.path), rule.job_allowed) << rule.path;
    if (!rule.range) continue;
    const json* n = NumericSchema(schema, rule.path);
    ASSERT_NE(n, nullptr) << "no number schema for " << rule.path;
    const NumberRange& r = *rule.range;
    EXPECT_EQ((*n)["type"], r.integer ? "integer" : "number") << rule.path;
    ExpectBound(*n, "minimum", "exclusiveMinimum", r.min, r.min_exclusive, rule.path);
    ExpectBound(*n, "maximum", "exclusiveMaximum", r.max, r.max_exclusive, rule.path);
    if (r.multiple_of > 1) {
      EXPECT_EQ(n->value("multipleOf", 0), r.multiple_of) << rule.path;
    } else {
      EXPECT_FALSE(n->contains("multipleOf")) << rule.path;
    }
  }
}

// Every object schema anywhere in the document rejects fields it does not name.
void ExpectClosedObjects(const json& node, const std::string& where) {
  if (node.is_object()) {
    if (node.contains("properties") || node.value("type", "") == "object") {
      EXPECT_EQ(node.value("additionalProperties", true), false) << where;
    }
    for (const auto& [key, sub] : node.items()) ExpectClosedObjects(sub, where + "/" + key);
  } else if (node.is_array()) {
    for (std::size_t i = 0; i < node.size(); ++i) {
      ExpectClosedObjects(node[i], where + "/" + std::to_string(i));
    }
  }
}

TEST(SpecSchema, AreDraft2020_12) {
  for (const json* s : {&SweepSchema(), &JobSchema()}) {
    EXPECT_EQ((*s)["$schema"], "https://json-schema.org/draft/2020-12/schema");
  }
}

TEST(SpecSchema, SweepSchemaNamesExactlyTheParsersFields) {
  ExpectSameFields(SweepSchema(), SweepSpecFields());
}

TEST(SpecSchema, JobSchemaNamesExactlyTheParsersFields) {
  ExpectSameFields(JobSchema(), JobSpecFields());
}

TEST(SpecSchema, SweepSchemaHasTheParsersRanges) {
  ExpectSameRanges(SweepSchema(), SweepSpecFields());
}

TEST(SpecSchema, JobSchemaHasTheParsersRanges) {
  ExpectSameRanges(JobSchema(), JobSpecFields());
}

TEST(SpecSchema, EveryObjectIsClosed) {
  ExpectClosedObjects(SweepSchema(), "sweep-spec");
  ExpectClosedObjects(JobSchema(), "job-spec");
}

TEST(SpecSchema, BothSchemasDescribeTheSameProtocol) {
  EXPECT_EQ(SweepSchema()["$defs"]["protocol"], JobSchema()["$defs"]["protocol"]);
}

// The schema's defaults are the engine's, and a spec that writes out every protocol field
// with those defaults parses to the engine's defaults.
TEST(SpecSchema, ProtocolDefaultsAreTheEngines) {
  const json& protocol = SweepSchema()["$defs"]["protocol"];
  const json engine = JobToJson(dem::JobParams{})["protocol"];
  json written = json::object();
  for (const auto& [key, field] : protocol["properties"].items()) {
    if (key == "preparation") continue;
    if (key == "cycles_discard_min" || key == "cycles_discard_max") {  // only with "auto"
      dem::JobParams automatic;
      automatic.shear.steady.on = true;
      EXPECT_EQ(field["default"], JobToJson(automatic)["protocol"][key]) << key;
      continue;
    }
    EXPECT_EQ(field["default"], engine[key]) << key;
    written[key] = field["default"];
  }
  written["preparation"] = json::object();
  for (const auto& [key, field] : protocol["properties"]["preparation"]["properties"].items()) {
    EXPECT_EQ(field["default"], engine["preparation"][key]) << key;
    written["preparation"][key] = field["default"];
  }
  json job = JobToJson(dem::JobParams{});
  job["protocol"] = written;
  const auto parsed = ParseJobSpec(job);
  ASSERT_TRUE(parsed.ok()) << FormatProblems(parsed.problems);
  EXPECT_EQ(JobToJson(parsed.value), JobToJson(dem::JobParams{}));
}

TEST(SpecSchema, SpecUsingEveryAxisFormParses) {
  const json spec = {
      {"name", "every form"},
      {"grid",
       {{"pressure_hat", {{"logspace", {{"from", 1e-4}, {"to", 1e-2}, {"num", 3}}}}},
        {"gamma0_over_pressure", {{"linspace", {{"from", 0.5}, {"to", 1.5}, {"num", 3}}}}},
        {"omega_hat_over_2pi", 1e-3},
        {"mu", {0.0, 0.5}}}},
      {"system", {{"N", {16, 32}}, {"seeds", {0, 7}}}},
      {"protocol", JobToJson(dem::JobParams{})["protocol"]},
      {"fit", {{"beta_range", {0.25, 4}}}}};
  const auto parsed = ParseSweepSpec(spec);
  ASSERT_TRUE(parsed.ok()) << FormatProblems(parsed.problems);
  EXPECT_EQ(Expand(parsed.value).size(), 3u * 3u * 1u * 2u * 2u * 2u);
}

}  // namespace
}  // namespace gs
