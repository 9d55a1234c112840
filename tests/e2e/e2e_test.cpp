// End to end: a real `grainsweep serve` / `grainsweep run` process and a real HTTP client.
// Tests named ...WithFakeRunner run grainsweep-fake, the same command line with the test-only
// fake runner (deterministic results after a short sleep, with checkpoints), so that many jobs,
// kill -9 and resume are quick to exercise; the others run the shipped grainsweep and the
// engine on small jobs.
#include <httplib.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <map>
#include <mutex>
#include <sstream>

#include "common/wait.h"
#include "e2e/e2e_common.h"
#include "service/export.h"

namespace gs::e2e {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using Clock = std::chrono::steady_clock;
using gs::testing::ReadFile;
using gs::testing::WriteFile;

// The key of a running job (of `kind`, if given) with a checkpoint in its folder, or "".
std::string RunningJobWithACheckpoint(const std::string& db, const std::string& data,
                                      const std::string& kind = "") {
  std::istringstream keys(Sql(db, "SELECT key FROM jobs WHERE state = 'running'" +
                                      (kind.empty() ? "" : " AND kind = '" + kind + "'")));
  for (std::string k; std::getline(keys, k);) {
    if (!k.empty() && fs::exists(fs::path(data) / "jobs" / k / "checkpoint")) return k;
  }
  return "";
}

TEST(ServeE2E, SubmitWatchItFinishAndReadResultsWithFakeRunner) {
  TempDir dir;
  Server server(dir, 2, 100);
  api::ApiClient client(server.Url());
  const auto id = SubmitOk(client, SpecText("e2e-basic", 4));
  ASSERT_GT(id, 0);
  json s = WaitCampaign(client, id, Finished);
  EXPECT_EQ(s["state"], "done");
  EXPECT_EQ(s["jobs"]["done"], 10);
  auto results = Results(client, id);
  EXPECT_EQ(results.size(), 8u);
  json fits = GetJson(client, "/api/campaigns/" + std::to_string(id) + "/fits");
  ASSERT_TRUE(fits.is_array());
  ASSERT_EQ(fits.size(), 1u);
  EXPECT_TRUE(fits[0]["status"].is_string());
  auto metrics = client.Get("/metrics");
  ASSERT_TRUE(metrics.ok());
  EXPECT_NE(metrics->body.find("grainsweep_jobs{state=\"done\"} 10"), std::string::npos)
      << metrics->body;
  EXPECT_EQ(server.Terminate(), 0);
  EXPECT_EQ(Sql(dir.File("db"), "PRAGMA integrity_check"), "ok");
}

TEST(ServeE2E, KilledTwiceMidRunItReclaimsAndFinishesWithIdenticalResultsWithFakeRunner) {
  const std::string spec = SpecText("e2e-kill", 6);
  std::map<std::string, std::string> reference;
  {
    TempDir ref_dir;
    Server server(ref_dir, 2, 150);
    api::ApiClient client(server.Url());
    const auto id = SubmitOk(client, spec);
    WaitCampaign(client, id, Finished);
    reference = Results(client, id);
    server.Terminate();
  }
  ASSERT_EQ(reference.size(), 12u);

  TempDir dir;
  auto server = std::make_unique<Server>(dir, 2, 400);
  auto client = std::make_unique<api::ApiClient>(server->Url());
  const auto id = SubmitOk(*client, spec);
  // Kill -9 once the preparations are done and shear jobs run, then again later.
  for (int kill = 0; kill < 2; ++kill) {
    const int target = kill == 0 ? 3 : 8;
    WaitCampaign(*client, id, [&](const json& s) {
      return s["jobs"]["done"].get<int>() >= target && s["jobs"]["running"].get<int>() > 0;
    });
    ASSERT_TRUE(gs::testing::WaitUntil(
        [&] { return RunningJobWithACheckpoint(dir.File("db"), dir.File("data")) != ""; },
        std::chrono::seconds(60), "a running job past a checkpoint"));
    server->Kill9();
    EXPECT_EQ(Sql(dir.File("db"), "PRAGMA integrity_check"), "ok");
    server->Start();
    client = std::make_unique<api::ApiClient>(server->Url());
  }
  json s = WaitCampaign(*client, id, Finished);
  EXPECT_EQ(s["state"], "done");
  auto results = Results(*client, id);
  EXPECT_EQ(results, reference);
  server->Terminate();
  const std::string db = dir.File("db");
  EXPECT_EQ(Sql(db, "PRAGMA integrity_check"), "ok");
  // No job was completed twice; interrupted jobs were reclaimed and resumed.
  EXPECT_EQ(Sql(db,
                "SELECT job_id FROM events WHERE to_state = 'done' GROUP BY job_id "
                "HAVING COUNT(*) > 1"),
            "");
  EXPECT_NE(Sql(db, "SELECT COUNT(*) FROM events WHERE reason LIKE '%reclaimed%'"), "0");
  EXPECT_EQ(Sql(db, "SELECT COUNT(*) FROM results"), "12");
}

TEST(ServeE2E, TwentyPollersForAMinuteWhileWorkersWriteSeeNoErrorsWithFakeRunner) {
  TempDir dir;
  // 724 jobs of 0.2 s on 2 workers: about 72 s of writes, more than the minute of polling.
  Server server(dir, 2, 200);
  api::ApiClient client(server.Url());
  const auto id = SubmitOk(client, SpecText("e2e-load", 180, "[1e-3, 2e-3, 3e-3, 4e-3]"));
  const std::string campaign = "/api/campaigns/" + std::to_string(id);
  std::atomic<bool> stop{false};
  std::atomic<int> requests{0}, errors{0};
  std::mutex mu;
  std::vector<double> latencies_ms;
  std::string first_error;
  std::vector<std::thread> pollers;
  for (int t = 0; t < 20; ++t) {
    pollers.emplace_back([&, t] {
      httplib::Client c("127.0.0.1", server.port());
      c.set_keep_alive(true);
      c.set_read_timeout(10);
      const std::string paths[] = {campaign,         campaign + "/jobs?state=running&limit=20",
                                   "/api/campaigns", campaign + "/jobs?offset=100&limit=50",
                                   "/metrics",       campaign + "/fits"};
      std::vector<double> mine;
      for (int k = t; !stop.load(); ++k) {
        const std::string& path = paths[k % 6];
        auto t0 = Clock::now();
        auto r = c.Get(path.c_str());
        mine.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
        ++requests;
        if (!r || r->status != 200 || r->body.find("database is locked") != std::string::npos ||
            r->body.find("database is busy") != std::string::npos) {
          ++errors;
          std::lock_guard<std::mutex> l(mu);
          if (first_error.empty()) {
            first_error =
                path + ": " +
                (r ? std::to_string(r->status) + " " + r->body : httplib::to_string(r.error()));
          }
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
      }
      std::lock_guard<std::mutex> l(mu);
      latencies_ms.insert(latencies_ms.end(), mine.begin(), mine.end());
    });
  }
  std::this_thread::sleep_for(std::chrono::seconds(60));
  json s = GetJson(client, campaign);
  stop = true;
  for (auto& p : pollers) p.join();
  EXPECT_GT(s["jobs"]["done"].get<int>(), 100) << "the workers kept writing during the load";
  EXPECT_GT(s["jobs"]["pending"].get<int>() + s["jobs"]["running"].get<int>(), 0)
      << "the workers were still writing when the polling stopped";
  EXPECT_EQ(errors.load(), 0) << first_error;
  EXPECT_GT(requests.load(), 6000);
  std::sort(latencies_ms.begin(), latencies_ms.end());
  const double p50 = latencies_ms[latencies_ms.size() / 2];
  const double p99 = latencies_ms[latencies_ms.size() * 99 / 100];
  std::printf("load: %d requests, p50 %.2f ms, p99 %.2f ms\n", requests.load(), p50, p99);
  RecordProperty("p99_ms", std::to_string(p99));
  EXPECT_LT(p99, 250.0);
  EXPECT_EQ(server.Terminate(), 0);
}

TEST(ServeE2E, ATokenRefusesMutationsWithoutChangingAnythingWithFakeRunner) {
  TempDir dir;
  WriteFile(dir.File("token"), "tok-123\n");
  Server server(dir, 1, 50, dir.File("token"));
  api::ApiClient anonymous(server.Url());
  api::ApiClient wrong(server.Url(), "nope");
  api::ApiClient good(server.Url(), "tok-123");
  auto r = anonymous.Post("/api/campaigns", SpecText("tok", 2));
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->status, 401);
  r = wrong.Post("/api/campaigns", SpecText("tok", 2));
  EXPECT_EQ(r->status, 401);
  EXPECT_EQ(GetJson(anonymous, "/api/campaigns")["campaigns"].size(), 0u);
  const auto id = SubmitOk(good, SpecText("tok", 40));
  const std::string base = "/api/campaigns/" + std::to_string(id);
  for (auto* c : {&anonymous, &wrong}) {
    EXPECT_EQ(c->Post(base + "/cancel", "")->status, 401);
  }
  EXPECT_FALSE(GetJson(anonymous, base)["cancelled"].get<bool>());
  EXPECT_EQ(good.Post(base + "/cancel", "")->status, 200);
  EXPECT_EQ(anonymous.Post(base + "/resume", "")->status, 401);
  EXPECT_TRUE(GetJson(anonymous, base)["cancelled"].get<bool>());
  EXPECT_EQ(good.Post(base + "/resume", "")->status, 200);
  server.Terminate();
}

TEST(CliE2E, RunInterruptedCheckpointsAndRunningAgainResumesWithFakeRunner) {
  TempDir dir;
  WriteFile(dir.File("spec.json"), SpecText("e2e-run", 6));
  const std::vector<std::string> args = {
      "run",    dir.File("spec.json"), "--db",      dir.File("db"),
      "--data", dir.File("data"),      "--workers", "2"};
  {
    FakeGrainsweep run(args, 400, dir.File("run1.out"), dir.File("run1.err"));
    // Interrupted once some jobs are done and a running one has checkpointed: mid-campaign.
    auto mid_campaign = [&] {
      return std::atoi(
                 Sql(dir.File("db"), "SELECT COUNT(*) FROM jobs WHERE state = 'done'").c_str()) >=
                 3 &&
             RunningJobWithACheckpoint(dir.File("db"), dir.File("data")) != "";
    };
    ASSERT_TRUE(gs::testing::WaitUntil(mid_campaign, std::chrono::seconds(60),
                                       "3 jobs done and a running one past a checkpoint"));
    run.Signal(SIGINT);
    int status = -1;
    ASSERT_TRUE(run.WaitFor(20, status)) << "run did not stop on SIGINT";
    EXPECT_EQ(status, 1) << run.Stderr();
    EXPECT_NE(run.Stderr().find("again to resume"), std::string::npos) << run.Stderr();
  }
  EXPECT_EQ(Sql(dir.File("db"), "SELECT COUNT(*) FROM jobs WHERE state = 'running'"), "0");
  EXPECT_NE(Sql(dir.File("db"), "SELECT COUNT(*) FROM jobs WHERE state = 'done'"), "14");
  {
    FakeGrainsweep run(args, 400, dir.File("run2.out"), dir.File("run2.err"));
    int status = -1;
    ASSERT_TRUE(run.WaitFor(60, status));
    EXPECT_EQ(status, 0) << run.Stderr();
    EXPECT_NE(run.Stderr().find("resuming"), std::string::npos) << run.Stderr();
    EXPECT_NE(run.Stdout().find("beta'"), std::string::npos) << run.Stdout();
  }
  // From their checkpoints, not from zero (the fake's result is the same either way).
  EXPECT_NE(Sql(dir.File("db"),
                "SELECT COUNT(*) FROM events WHERE to_state = 'notice' AND reason LIKE "
                "'resumed from checkpoint at step %'"),
            "0");
  EXPECT_EQ(Sql(dir.File("db"), "SELECT COUNT(*) FROM jobs WHERE state = 'done'"), "14");
  EXPECT_EQ(Sql(dir.File("db"), "SELECT COUNT(*) FROM campaigns"), "1");
  // status and fits read the same database.
  {
    Grainsweep status({"status", "--db", dir.File("db"), "--json"}, {}, dir.File("st.out"),
                      dir.File("st.err"));
    EXPECT_EQ(status.Wait(), 0);
    json j = json::parse(status.Stdout());
    EXPECT_EQ(j["campaigns"][0]["state"], "done");
  }
  {
    Grainsweep fits({"fits", "1", "--db", dir.File("db"), "--json"}, {}, dir.File("f.out"),
                    dir.File("f.err"));
    EXPECT_EQ(fits.Wait(), 0) << fits.Stderr();
    json j = json::parse(fits.Stdout());
    ASSERT_TRUE(j.is_array());
    EXPECT_EQ(j[0]["N"], 64);
  }
}

TEST(CliE2E, BadInputExits2NamingTheFieldAndClientCommandsTalkToAServerWithFakeRunner) {
  TempDir dir;
  WriteFile(dir.File("bad.json"),
            R"({"name": "bad", "grid": {"pressure_hat": [1e-3], "gamma0_eff": [1e-4],
                "omega_hat_over_2pi": [1e-3], "mu": ["x"]}, "system": {"N": 64, "seeds": [1]}})");
  {
    Grainsweep run({"run", dir.File("bad.json"), "--db", dir.File("db")}, {}, dir.File("o"),
                   dir.File("e"));
    EXPECT_EQ(run.Wait(), 2);
    EXPECT_NE(run.Stderr().find("grid.mu[0]"), std::string::npos) << run.Stderr();
  }
  EXPECT_FALSE(fs::exists(dir.File("db")));
  {
    Grainsweep usage({"run", "--no-such-flag"}, {}, dir.File("o"), dir.File("e"));
    EXPECT_EQ(usage.Wait(), 2);
  }
  Server server(dir, 1, 50);
  WriteFile(dir.File("spec.json"), SpecText("cli", 3));
  {
    Grainsweep submit({"submit", dir.File("spec.json"), "--server", server.Url()}, {},
                      dir.File("s.out"), dir.File("s.err"));
    EXPECT_EQ(submit.Wait(), 0) << submit.Stderr();
    // The first line; an estimate line follows when the server has an engine speed.
    EXPECT_EQ(submit.Stdout().substr(0, submit.Stdout().find('\n') + 1),
              "campaign 1 submitted: 8 jobs, 8 new (grainsweep status 1 follows it)\n");
  }
  {
    Grainsweep submit({"submit", dir.File("bad.json"), "--server", server.Url()}, {},
                      dir.File("b.out"), dir.File("b.err"));
    EXPECT_EQ(submit.Wait(), 2);
    EXPECT_NE(submit.Stderr().find("grid.mu[0]"), std::string::npos) << submit.Stderr();
  }
  api::ApiClient client(server.Url());
  WaitCampaign(client, 1, Finished);
  {
    Grainsweep status({"status", "1", "--server", server.Url()}, {}, dir.File("t.out"),
                      dir.File("t.err"));
    EXPECT_EQ(status.Wait(), 0);
    EXPECT_NE(status.Stdout().find("done"), std::string::npos) << status.Stdout();
  }
  {
    Grainsweep cancel({"cancel", "1", "--server", server.Url()}, {}, dir.File("c.out"),
                      dir.File("c.err"));
    EXPECT_EQ(cancel.Wait(), 1) << "a finished campaign cannot be cancelled";
    EXPECT_NE(cancel.Stderr().find("409"), std::string::npos) << cancel.Stderr();
  }
  {
    Grainsweep missing({"status", "7", "--server", server.Url()}, {}, dir.File("m.out"),
                       dir.File("m.err"));
    EXPECT_EQ(missing.Wait(), 2);
  }
  {
    Grainsweep fits({"fits", "1", "--server", server.Url()}, {}, dir.File("f.out"),
                    dir.File("f.err"));
    EXPECT_EQ(fits.Wait(), 0) << fits.Stderr();
    EXPECT_NE(fits.Stdout().find("N=64"), std::string::npos) << fits.Stdout();
  }
  server.Terminate();
}

TEST(EngineE2E, ATinyCampaignRunsThroughTheRealEngine) {
  TempDir dir;
  WriteFile(dir.File("spec.json"),
            R"({"name": "engine", "grid": {"pressure_hat": [2e-3], "gamma0_eff": [2e-4],
                "omega_hat_over_2pi": [1e-2], "mu": [1.0]}, "system": {"N": 64, "seeds": [1]},
                "protocol": {"cycles_discard": 1, "cycles_average": 1}})");
  Grainsweep run({"run", dir.File("spec.json"), "--db", dir.File("db"), "--data", dir.File("data"),
                  "--workers", "1"},
                 {}, dir.File("o"), dir.File("e"));
  int status = -1;
  ASSERT_TRUE(run.WaitFor(900, status)) << "the engine run took too long";
  EXPECT_EQ(status, 0) << run.Stderr();
  const std::string db = dir.File("db");
  EXPECT_EQ(Sql(db, "SELECT COUNT(*) FROM jobs WHERE state = 'done'"), "2");
  const std::string key = Sql(db, "SELECT key FROM jobs WHERE kind = 'shear'");
  EXPECT_TRUE(fs::exists(fs::path(dir.File("data")) / "jobs" / key / "result.json"));
  EXPECT_TRUE(fs::exists(fs::path(dir.File("data")) / "jobs" / key / "job.h5"));
  // The stored moduli are result.json's, and those are physical: near the seed paper's residual
  // modulus 0.26 + 1.49 sqrt(P) at this small strain (gamma0/P = 0.1; a factor 3 either way for
  // 64 grains and one cycle), G'' below G', the wall pressure the one asked for.
  const json result =
      json::parse(ReadFile(dir.File("data") + "/jobs/" + key + "/result.json"), nullptr, false);
  ASSERT_TRUE(result.is_object());
  const double g1 = result.value("storage_modulus", 0.0), g2 = result.value("loss_modulus", -1.0);
  EXPECT_DOUBLE_EQ(
      std::atof(Sql(db, "SELECT printf('%.17g', storage_modulus) FROM results").c_str()), g1);
  EXPECT_DOUBLE_EQ(std::atof(Sql(db, "SELECT printf('%.17g', loss_modulus) FROM results").c_str()),
                   g2);
  const double seed = 0.26 + 1.49 * std::sqrt(2e-3);
  EXPECT_GT(g1, seed / 3) << result.dump();
  EXPECT_LT(g1, seed * 3) << result.dump();
  EXPECT_GE(g2, 0.0) << result.dump();
  EXPECT_LT(g2, g1) << result.dump();
  EXPECT_NEAR(result.value("pressure_measured", 0.0) / 2e-3, 1.0, 0.05) << result.dump();
}

// Export and extend through the real engine: the columns that only the engine fills (the
// fake runner leaves storage_modulus_m, viscosity_m, the contact anisotropies, ... empty) are in
// the export of a campaign grown by extend, equal to each job's result.json.
TEST(EngineE2E, AnExtendedCampaignExportsEveryQuantityOfTheEnginesResults) {
  TempDir dir;
  auto spec = [](const std::string& gammas) {
    return R"({"name": "engine-grow", "grid": {"pressure_hat": [2e-3], "gamma0_eff": )" + gammas +
           R"(, "omega_hat_over_2pi": [1e-2], "mu": [1.0]}, "system": {"N": 64, "seeds": [1]},
               "protocol": {"cycles_discard": 1, "cycles_average": 1}})";
  };
  WriteFile(dir.File("a.json"), spec("[2e-4]"));
  WriteFile(dir.File("b.json"), spec("[2e-4, 1e-3]"));
  const std::string db = dir.File("db");
  auto cli = [&](std::vector<std::string> args, const std::string& name) {
    Grainsweep p(std::move(args), {}, dir.File(name + ".out"), dir.File(name + ".err"));
    int status = -1;
    EXPECT_TRUE(p.WaitFor(900, status)) << name << " took too long";
    EXPECT_EQ(status, 0) << name << ": " << p.Stderr();
    return p.Stdout();
  };
  const std::vector<std::string> where = {"--db", db, "--data", dir.File("data")};
  auto with = [&](std::vector<std::string> args, bool data = true) {
    args.insert(args.end(), where.begin(), data ? where.end() : where.begin() + 2);
    return args;
  };
  cli(with({"run", dir.File("a.json"), "--workers", "1"}), "run-a");
  const json extended = json::parse(
      cli(with({"extend", "1", dir.File("b.json"), "--json"}, false), "extend"), nullptr, false);
  EXPECT_EQ(extended.value("jobs_new", -1), 1) << extended.dump();
  cli(with({"run", dir.File("b.json"), "--workers", "1"}), "run-b");
  EXPECT_EQ(Sql(db, "SELECT COUNT(*) FROM jobs WHERE kind = 'shear' AND state = 'done'"), "2");
  EXPECT_EQ(Sql(db, "SELECT COUNT(*) FROM campaigns"), "1");
  cli(with({"export", "1", "--format", "json", "--out", dir.File("t.json")}, false), "export");
  const json doc = json::parse(ReadFile(dir.File("t.json")), nullptr, false);
  auto table = service::ExportFromJson(doc);
  ASSERT_TRUE(table.ok()) << table.status().ToString();
  ASSERT_EQ(table->rows.size(), 2u);
  std::map<std::string, std::size_t> column;
  for (std::size_t c = 0; c < table->columns.size(); ++c) column[table->columns[c].name] = c;
  ASSERT_EQ(column.count("key"), 1u);
  int engine_only = 0;
  for (const auto& row : table->rows) {
    const std::string key = row[column["key"]].get<std::string>();
    const json result =
        json::parse(ReadFile(dir.File("data") + "/jobs/" + key + "/result.json"), nullptr, false);
    ASSERT_TRUE(result.is_object()) << key;
    for (const char* quantity : service::kResultQuantities) {
      for (const std::string& name : {std::string(quantity), std::string(quantity) + "_err"}) {
        SCOPED_TRACE(key + " " + name);
        ASSERT_EQ(column.count(name), 1u);
        const json& cell = row[column[name]];
        if (!result.contains(name) || !result[name].is_number()) {
          EXPECT_TRUE(cell.is_null()) << cell;
          continue;
        }
        ASSERT_TRUE(cell.is_number()) << cell;
        EXPECT_DOUBLE_EQ(cell.get<double>(), result[name].get<double>());
      }
    }
    for (const char* name : {"storage_modulus_m", "storage_modulus_l", "viscosity_m", "viscosity_l",
                             "pressure_measured", "zeta_n_b_strain_zero"}) {
      engine_only += row[column[name]].is_number() ? 1 : 0;
    }
  }
  EXPECT_EQ(engine_only, 12) << "the engine fills every one of these for both jobs";
}

TEST(EngineE2E, ARefineCampaignAddsAmplitudesThroughTheRealEngineAndSaysHowManyJobsItTook) {
  TempDir dir;
  WriteFile(dir.File("spec.json"),
            R"({"name": "refine", "grid": {"pressure_hat": [1e-3, 4e-3],
                "gamma0_over_pressure": [0.01, 0.05, 1, 10, 100], "omega_hat_over_2pi": [1e-2], "mu": [1.0]},
                "system": {"N": 64, "seeds": [1]},
                "protocol": {"cycles_discard": 1, "cycles_average": 1},
                "refine": {"target_error": 1e-6, "max_jobs": 4, "batch": 2}})");
  Grainsweep run({"run", dir.File("spec.json"), "--db", dir.File("db"), "--data", dir.File("data"),
                  "--workers", "1"},
                 {}, dir.File("o"), dir.File("e"));
  int status = -1;
  ASSERT_TRUE(run.WaitFor(1100, status)) << "the engine run took too long";
  EXPECT_EQ(status, 0) << run.Stderr();
  const std::string db = dir.File("db");
  // The target is out of reach: refinement ends when the budget is spent or no gap is left.
  const std::string added =
      Sql(db, "SELECT COUNT(*) FROM campaign_jobs WHERE refine_round IS NOT NULL");
  EXPECT_GT(std::atoi(added.c_str()), 0) << run.Stderr();
  EXPECT_LE(std::atoi(added.c_str()), 4);
  EXPECT_EQ(Sql(db, "SELECT COUNT(*) FROM jobs WHERE kind = 'shear' AND state <> 'done'"), "0");
  EXPECT_EQ(Sql(db,
                "SELECT COUNT(*) FROM campaign_jobs WHERE refine_round IS NOT NULL AND "
                "reason NOT LIKE 'refine round %'"),
            "0");
  const std::string why = Sql(db, "SELECT why_done FROM refine_rounds ORDER BY round DESC LIMIT 1");
  EXPECT_TRUE(why == "budget spent" || why == "no gap left to split") << why;
  const json fit = json::parse(Sql(db, "SELECT fit_json FROM fits"));
  EXPECT_EQ(fit["refine"]["jobs"].get<int>(), 10 + std::atoi(added.c_str())) << fit.dump();
  EXPECT_EQ(fit["refine"]["jobs_added"].get<int>(), std::atoi(added.c_str()));
  EXPECT_TRUE(fit["refine"]["done"].get<bool>());
  EXPECT_NE(ReadFile(dir.File("o")).find("refine: "), std::string::npos) << "the fit table says so";
}

TEST(CliE2E, ARealCampaignAfterTheFakeRunnerInTheSameDatabaseRecomputesEverything) {
  TempDir dir;
  WriteFile(dir.File("spec.json"), SpecText("same", 2));
  const std::vector<std::string> args = {
      "run",    dir.File("spec.json"), "--db",      dir.File("db"),
      "--data", dir.File("data"),      "--workers", "2"};
  {
    FakeGrainsweep fake(args, 20, dir.File("fake.out"), dir.File("fake.err"));
    ASSERT_EQ(fake.Wait(), 0) << fake.Stderr();
  }
  const std::string db = dir.File("db");
  ASSERT_EQ(Sql(db,
                "SELECT COUNT(*) FROM results WHERE result_json LIKE "
                "'%\"engine_version\":\"fake-test-runner\"%'"),
            "4");
  // The shipped binary ignores the variable the fake runner once came with.
  Grainsweep real(args, {"GRAINSWEEP_FAKE_RUNNER=1"}, dir.File("real.out"), dir.File("real.err"));
  int status = -1;
  ASSERT_TRUE(real.WaitFor(600, status));
  EXPECT_EQ(status, 0) << real.Stderr();
  EXPECT_EQ(Sql(db, "SELECT COUNT(*) FROM campaigns"), "2") << "not the fake campaign again";
  EXPECT_EQ(Sql(db,
                "SELECT COUNT(*) FROM results r JOIN campaign_jobs cj ON cj.job_id = r.job_id "
                "WHERE cj.campaign_id = 2 AND r.result_json NOT LIKE '%fake-test-runner%' AND "
                "r.result_json LIKE '%\"engine_version\":\"grainsweep-dem-1\"%'"),
            "4");
  EXPECT_EQ(Sql(db,
                "SELECT COUNT(*) FROM campaign_jobs a JOIN campaign_jobs b "
                "ON a.job_id = b.job_id WHERE a.campaign_id = 1 AND b.campaign_id = 2"),
            "0")
      << "no job shared between the fake and the real campaign";
  EXPECT_EQ(Sql(db, "SELECT COUNT(*) FROM jobs WHERE state = 'done'"), "12");
}

TEST(CliE2E, ACampaignAllDoneByAnEarlierOneGetsItsFullFitStoredByRunWithFakeRunner) {
  TempDir dir;
  const std::string db = dir.File("db");
  auto run = [&](const std::string& name) {
    WriteFile(dir.File(name + ".json"), SpecText(name, 6));
    FakeGrainsweep r(
        {"run", dir.File(name + ".json"), "--db", db, "--data", dir.File("data"), "--workers", "2"},
        20, dir.File(name + ".out"), dir.File(name + ".err"));
    EXPECT_EQ(r.Wait(), 0) << r.Stderr();
    return r.Stdout();
  };
  run("first");
  const std::string printed = run("second");  // the same jobs under another name
  EXPECT_EQ(Sql(db, "SELECT COUNT(*) FROM events WHERE to_state = 'running'"), "14")
      << "nothing ran twice";
  EXPECT_EQ(Sql(db, "SELECT COUNT(*) FROM fits"), "2");
  EXPECT_EQ(Sql(db, "SELECT status FROM fits WHERE campaign_id = 2"),
            Sql(db, "SELECT status FROM fits WHERE campaign_id = 1"));
  EXPECT_EQ(printed.find("provisional"), std::string::npos) << printed;
  Grainsweep fits({"fits", "2", "--db", db, "--json"}, {}, dir.File("f.out"), dir.File("f.err"));
  EXPECT_EQ(fits.Wait(), 0) << fits.Stderr();
  const json j = json::parse(fits.Stdout());
  ASSERT_EQ(j.size(), 1u);
  EXPECT_NE(j[0]["status"], "provisional");
  EXPECT_EQ(j[0]["jobs_done"], 12);
}

// A real shear job killed with SIGKILL past its first checkpoint resumes from it: the notice
// says where, and result.json is byte for byte the uninterrupted run's.
TEST(EngineE2E, ServeKilledMidShearResumesFromTheCheckpointWithByteIdenticalResults) {
  const std::string spec =
      R"({"name": "resume", "grid": {"pressure_hat": [2e-3], "gamma0_eff": [1e-3, 1e-2],
          "omega_hat_over_2pi": [1e-4], "mu": [1.0]}, "system": {"N": 128, "seeds": [1]},
          "protocol": {"cycles_discard": 1, "cycles_average": 1}})";
  TempDir ref;
  WriteFile(ref.File("spec.json"), spec);
  {
    Grainsweep run({"run", ref.File("spec.json"), "--db", ref.File("db"), "--data",
                    ref.File("data"), "--workers", "2"},
                   {}, ref.File("o"), ref.File("e"));
    int status = -1;
    ASSERT_TRUE(run.WaitFor(600, status));
    ASSERT_EQ(status, 0) << run.Stderr();
  }
  TempDir dir;
  auto server =
      std::make_unique<Server>(dir, ServeConfig{2, 0, {}, true, {"--checkpoint-seconds", "0.3"}});
  auto client = std::make_unique<api::ApiClient>(server->Url());
  const auto id = SubmitOk(*client, spec);
  const std::string db = dir.File("db");
  // Wait for a shear job with a checkpoint in its folder, let it write one more, then kill.
  std::string key;
  const auto until = Clock::now() + std::chrono::seconds(300);
  while (key.empty() && Clock::now() < until) {
    key = RunningJobWithACheckpoint(db, dir.File("data"), "shear");
    if (key.empty()) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  ASSERT_FALSE(key.empty()) << "no shear job reached a checkpoint";
  const fs::path checkpoint = fs::path(dir.File("data")) / "jobs" / key / "checkpoint";
  std::error_code ec;
  const auto first = fs::last_write_time(checkpoint, ec);
  ASSERT_TRUE(gs::testing::WaitUntil(
      [&] {
        std::error_code e;
        return fs::last_write_time(checkpoint, e) > first && !e;
      },
      std::chrono::seconds(300), "the job's next checkpoint"));
  server->Kill9();
  EXPECT_EQ(Sql(db, "SELECT state FROM jobs WHERE key = '" + key + "'"), "running");
  server->Start();
  client = std::make_unique<api::ApiClient>(server->Url());
  json s = WaitCampaign(*client, id, Finished, 600);
  EXPECT_EQ(s["state"], "done");
  server->Terminate();
  for (const std::string& k : {key}) {
    EXPECT_EQ(ReadFile(dir.File("data") + "/jobs/" + k + "/result.json"),
              ReadFile(ref.File("data") + "/jobs/" + k + "/result.json"));
  }
  EXPECT_EQ(Sql(db, "SELECT result_json FROM results ORDER BY job_id"),
            Sql(ref.File("db"), "SELECT result_json FROM results ORDER BY job_id"));
  const std::string notices =
      Sql(db, "SELECT reason FROM events e JOIN jobs j ON j.id = e.job_id WHERE j.key = '" + key +
                  "' AND e.to_state = 'notice'");
  EXPECT_NE(notices.find("resumed from checkpoint"), std::string::npos) << notices;
  EXPECT_NE(notices.find("at shear cycle"), std::string::npos) << notices;
  // status shows it too.
  Grainsweep status({"status", std::to_string(id), "--db", db}, {}, dir.File("st.out"),
                    dir.File("st.err"));
  EXPECT_EQ(status.Wait(), 0);
  EXPECT_NE(status.Stdout().find("resumed from checkpoint"), std::string::npos) << status.Stdout();
}

TEST(CliE2E, VerifyReportsDamagedAndMissingFilesAndRepairHasThemRecomputed) {
  TempDir dir;
  WriteFile(dir.File("spec.json"),
            R"({"name": "verify", "grid": {"pressure_hat": [2e-3], "gamma0_eff": [2e-4, 1e-3],
                "omega_hat_over_2pi": [1e-2], "mu": [1.0]}, "system": {"N": 64, "seeds": [1]},
                "protocol": {"cycles_discard": 1, "cycles_average": 1}})");
  const std::string db = dir.File("db"), data = dir.File("data");
  const std::vector<std::string> run_args = {"run", dir.File("spec.json"), "--db", db, "--data",
                                             data,  "--workers",           "2"};
  auto run = [&](const std::string& name) {
    Grainsweep r(run_args, {}, dir.File(name + ".out"), dir.File(name + ".err"));
    int status = -1;
    EXPECT_TRUE(r.WaitFor(600, status));
    EXPECT_EQ(status, 0) << r.Stderr();
  };
  auto verify = [&](const std::string& name, std::vector<std::string> extra, std::string* out) {
    std::vector<std::string> args = {"verify", "1", "--db", db, "--data", data};
    args.insert(args.end(), extra.begin(), extra.end());
    Grainsweep v(args, {}, dir.File(name + ".out"), dir.File(name + ".err"));
    const int rc = v.Wait();
    *out = v.Stdout();
    return rc;
  };
  run("run1");
  const std::string results = Sql(db, "SELECT result_json FROM results ORDER BY job_id");
  std::string out;
  EXPECT_EQ(verify("v1", {}, &out), 0) << out;
  EXPECT_NE(out.find("all match their recorded checksums"), std::string::npos) << out;
  const std::string k1 = Sql(db, "SELECT key FROM jobs WHERE kind = 'shear' ORDER BY id LIMIT 1");
  const std::string k2 =
      Sql(db, "SELECT key FROM jobs WHERE kind = 'shear' ORDER BY id LIMIT 1 OFFSET 1");
  {
    std::fstream f(data + "/jobs/" + k1 + "/job.h5",
                   std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(2000);
    f.put('\x7f');
  }
  fs::remove(data + "/jobs/" + k2 + "/result.json");
  EXPECT_EQ(verify("v2", {}, &out), 1) << out;
  EXPECT_NE(out.find("job.h5 damaged: sha256"), std::string::npos) << out;
  EXPECT_NE(out.find("result.json missing"), std::string::npos) << out;
  EXPECT_NE(out.find("2 problems"), std::string::npos) << out;
  EXPECT_EQ(verify("v3", {"--json"}, &out), 1);
  json j = json::parse(out);
  EXPECT_EQ(j["problems"].size(), 2u);
  EXPECT_EQ(j["files_checked"], 8);  // prep state and h5, then 3 per shear job
  EXPECT_EQ(verify("v4", {"--repair"}, &out), 1) << out;
  EXPECT_NE(out.find("requeued 2 jobs"), std::string::npos) << out;
  EXPECT_EQ(Sql(db, "SELECT COUNT(*) FROM jobs WHERE state = 'pending'"), "2");
  EXPECT_EQ(Sql(db, "SELECT COUNT(*) FROM events WHERE reason LIKE 'grainsweep verify --repair:%'"),
            "2");
  run("run2");
  EXPECT_EQ(verify("v5", {}, &out), 0) << out;
  EXPECT_EQ(Sql(db, "SELECT result_json FROM results ORDER BY job_id"), results);
}

}  // namespace
}  // namespace gs::e2e
