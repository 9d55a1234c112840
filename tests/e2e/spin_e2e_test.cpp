// The spin bound at the level of a job of a real `grainsweep serve` (the real engine): a
// frictionless job (mu 0: no tangential force, so no torque; a spin stays what it is) whose
// prepared packing has one grain spinning at rim speed 20, above the health check's bound of 10,
// with the centres as the preparation left them, fails with the spin reason, and the reason is
// in GET /api/jobs/ID and in the job's events; `grainsweep status ID` counts the failure, and
// `grainsweep run` of the same spec lists the job with the reason. The packing is the
// job's real preparation, made here before the server starts (runner.h RunPreparation) and
// changed with ReplacePreparedWorld; the server finds it good and shears it.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <string>

#include "common/sql_text.h"
#include "e2e/e2e_common.h"
#include "runner/runner.h"
#include "spec/spec.h"

namespace gs::e2e {
namespace {

constexpr const char* kSpinSpec =
    R"({"name": "spin", "grid": {"pressure_hat": [2e-3], "gamma0_eff": [0.02],
        "omega_hat_over_2pi": [1e-2], "mu": [0.0]}, "system": {"N": 64, "seeds": [4]},
        "protocol": {"cycles_discard": 1, "cycles_average": 1}})";

TEST(SpinE2E, AJobWhoseGrainSpinsPastTheBoundFailsWithTheSpinReasonEverywhere) {
  TempDir dir;
  const auto spec = ParseSweepSpec(kSpinSpec);
  ASSERT_TRUE(spec.ok()) << FormatProblems(spec.problems);
  const std::vector<dem::JobParams> jobs = Expand(spec.value);
  ASSERT_EQ(jobs.size(), 1u);
  const dem::JobParams& job = jobs[0];
  const JobPaths paths{dir.File("prep-job"), dir.File("data") + "/prepared"};
  ASSERT_TRUE(RunPreparation(job, paths, {}, {}).ok());
  auto world = ReadStoredWorld(paths.prepared_dir + "/" + PrepKey(job) + ".state");
  ASSERT_TRUE(world.ok()) << world.status().ToString();
  dem::Particle grain = world->ParticleById(7);
  grain.omega = 20 / grain.radius;
  ASSERT_TRUE(world->PlaceGrain(7, grain).ok());
  ASSERT_TRUE(ReplacePreparedWorld(job, paths, *world).ok());

  Server server(dir, ServeConfig{1, 0, "", true, {}});
  api::ApiClient client(server.Url());
  const std::int64_t id = SubmitOk(client, kSpinSpec);
  const json summary = WaitCampaign(client, id, Finished, 300);
  EXPECT_EQ(summary["jobs"]["failed"], 1) << summary.dump();
  const std::string db = dir.File("db");
  const std::string job_id = Sql(db, "SELECT id FROM jobs WHERE kind = 'shear'");
  ASSERT_FALSE(job_id.empty());
  const json shown = GetJson(client, "/api/jobs/" + job_id.substr(0, job_id.find('\n')));
  EXPECT_EQ(shown.value("state", ""), "failed") << shown.dump();
  EXPECT_NE(shown.dump().find("spins at |omega| r = 20"), std::string::npos) << shown.dump();
  EXPECT_NE(shown.dump().find("spin instability"), std::string::npos) << shown.dump();

  // `status ID` counts the failure (it names no job's reason); `run` lists the failed jobs with
  // their reasons.
  Grainsweep status({"status", std::to_string(id), "--server", server.Url()}, {},
                    dir.File("st.out"), dir.File("st.err"));
  EXPECT_EQ(status.Wait(), 0);
  EXPECT_NE(status.Stdout().find("failed 1"), std::string::npos) << status.Stdout();
  WriteFile(dir.File("spin.json"), kSpinSpec);
  Grainsweep run({"run", dir.File("spin.json"), "--db", dir.File("run.db"), "--data",
                  dir.File("data"), "--workers", "1"},
                 {}, dir.File("run.out"), dir.File("run.err"));
  int run_status = 0;
  ASSERT_TRUE(run.WaitFor(300, run_status));
  EXPECT_NE(run_status, 0);
  EXPECT_NE(run.Stderr().find("spin instability"), std::string::npos) << run.Stderr();

  const std::string events = Sql(db, "SELECT reason FROM events WHERE job_id = " + job_id);
  EXPECT_NE(events.find("spin instability"), std::string::npos) << events;
  server.Terminate();
}

}  // namespace
}  // namespace gs::e2e
