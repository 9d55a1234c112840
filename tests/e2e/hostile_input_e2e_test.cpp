// Hostile input files given to the grainsweep binary (`run`, `submit --db`, `simulate`, `fit`):
// each exits 2 with a short message naming the problem, and no database is created or changed.
// Before the spec text reader refused deep nesting, a 75 000-deep spec crashed them (SIGSEGV).
#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <vector>

#include "common/process.h"
#include "common/temp_dir.h"

#ifndef GRAINSWEEP_BIN
#error "GRAINSWEEP_BIN must name the grainsweep binary"
#endif

namespace {

namespace fs = std::filesystem;
using gs::testing::ReadFile;
using gs::testing::WriteFile;

const std::string kGood = R"({"name": "good", "grid": {"pressure_hat": [1e-3],
  "gamma0_eff": [1e-4], "omega_hat_over_2pi": [1e-3], "mu": [1.0]},
  "system": {"N": 64, "seeds": [1]}, "fit": {"beta_range": [0.5, 2.0]}})";

std::string Replace(std::string text, const std::string& from, const std::string& to) {
  const std::size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  return at == std::string::npos ? text : text.replace(at, from.size(), to);
}

struct Hostile {
  std::string name, text, expected;
};

std::vector<Hostile> HostileSpecs() {
  const std::string deep = std::string(75'000, '[') + std::string(75'000, ']');
  return {
      {"deep", Replace(kGood, "[0.5, 2.0]", deep), "fit.beta_range[0][0]"},
      {"utf8_value",
       Replace(kGood, "\"good\"",
               "\"go\xff"
               "od\""),
       "name: invalid UTF-8 at byte"},
      {"utf8_key", Replace(kGood, "\"mu\"", "\"m\xc3\""), "grid: invalid UTF-8 at byte"},
      {"repeated_key", Replace(kGood, "\"N\": 64", "\"N\": 64, \"N\": 128"),
       "system.N: repeated key"},
      {"overflow", Replace(kGood, "[1e-4]", "[1e999]"), "grid.gamma0_eff[0]: invalid JSON at byte"},
  };
}

struct Outcome {
  int status;
  std::string err;
};

Outcome Grainsweep(const gs::testing::TempDir& dir, std::vector<std::string> args) {
  args.insert(args.begin(), GRAINSWEEP_BIN);
  fs::remove(dir.File("out"));
  fs::remove(dir.File("err"));
  gs::testing::Process p(args, {}, dir.File("out"), dir.File("err"));
  const int status = p.WaitOrKill(60);
  return {status, p.Stderr()};
}

TEST(HostileInputE2E, SpecsExit2WithAMessageAndNoDatabase) {
  gs::testing::TempDir dir("gs-hostile");
  for (const Hostile& h : HostileSpecs()) {
    SCOPED_TRACE(h.name);
    const std::string spec = dir.File(h.name + ".json");
    WriteFile(spec, h.text);
    for (const char* command : {"submit", "run"}) {
      const Outcome r = Grainsweep(dir, {command, spec, "--db", dir.File("new.db")});
      EXPECT_EQ(r.status, 2) << command << ": " << r.err;
      EXPECT_NE(r.err.find(h.expected), std::string::npos) << command << ": " << r.err;
      EXPECT_LT(r.err.size(), 1000u) << r.err;
      EXPECT_FALSE(fs::exists(dir.File("new.db"))) << command;
    }
  }
}

TEST(HostileInputE2E, AnExistingDatabaseIsNotChanged) {
  gs::testing::TempDir dir("gs-hostile");
  WriteFile(dir.File("good.json"), kGood);
  const Outcome good = Grainsweep(dir, {"submit", dir.File("good.json"), "--db", dir.File("db")});
  ASSERT_EQ(good.status, 0) << good.err;
  const std::string before = ReadFile(dir.File("db"));
  ASSERT_FALSE(before.empty());
  for (const Hostile& h : HostileSpecs()) {
    SCOPED_TRACE(h.name);
    WriteFile(dir.File("bad.json"), h.text);
    const Outcome r = Grainsweep(dir, {"submit", dir.File("bad.json"), "--db", dir.File("db")});
    EXPECT_EQ(r.status, 2) << r.err;
    EXPECT_EQ(ReadFile(dir.File("db")), before);
  }
}

TEST(HostileInputE2E, ADeepJobSpecExits2BeforeWritingOutput) {
  gs::testing::TempDir dir("gs-hostile");
  WriteFile(dir.File("job.json"), R"({"N": 64, "mu": 1, "pressure_hat": 1e-3, "gamma0_eff": 1e-4,
    "omega_hat_over_2pi": 1e-3, "protocol": )" +
                                      std::string(75'000, '[') + std::string(75'000, ']') + "}");
  const Outcome r =
      Grainsweep(dir, {"simulate", dir.File("job.json"), "--out", dir.File("job-out")});
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_NE(r.err.find("protocol[0][0]"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("deeper than 64"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir.File("job-out")));
}

TEST(HostileInputE2E, ATableWithABinaryJobIdExits2) {
  // The id used to reach the fit's JSON, whose dump threw on the invalid UTF-8 (exit 1 with
  // "[json.exception.type_error.316]").
  gs::testing::TempDir dir("gs-hostile");
  WriteFile(dir.File("t.csv"),
            "pressure_hat,gamma0_eff,storage_modulus,loss_modulus,job_id\n"
            "1e-3,1e-4,0.3,0.01,\xff\xfe\n");
  const Outcome r = Grainsweep(dir, {"fit", dir.File("t.csv"), "--json"});
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_NE(r.err.find("line 2, column 5 (job_id)"), std::string::npos) << r.err;
}

}  // namespace
