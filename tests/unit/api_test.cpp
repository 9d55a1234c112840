// The HTTP API in-process on a loopback port, through httplib::Client (and raw sockets where a
// client misbehaves): every route and the status codes 200/201/400/401/404/405/409/411/413/422,
// pagination and the bearer token.
#include <arpa/inet.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <httplib.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <limits>
#include <mutex>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "api/client.h"
#include "api/server.h"
#include "common/fake_runner.h"
#include "common/raw_http.h"
#include "common/temp_dir.h"
#include "pool/job_runner.h"
#include "pool/pool.h"
#include "pool/remote.h"
#include "service/export.h"
#include "service/service.h"
#include "spec/spec.h"
#include "store/store.h"

namespace gs::api {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// A temp dir named gs-api-XXXXXX.
struct TempDir : gs::testing::TempDir {
  TempDir() : gs::testing::TempDir("gs-api") {}
};

std::string SpecText(const std::string& name, const std::string& gammas = "[1e-5, 1e-4, 1e-3]") {
  return R"({"name": ")" + name + R"(", "grid": {"pressure_hat": [1e-3, 2e-3], "gamma0_eff": )" +
         gammas +
         R"(, "omega_hat_over_2pi": [1e-3], "mu": [1.0]}, "system": {"N": 64, "seeds": [1]},
            "protocol": {"cycles_discard": 1, "cycles_average": 1}})";
}

json Body(const httplib::Result& r) {
  if (!r) return nullptr;
  auto j = json::parse(r->body, nullptr, false);
  return j.is_discarded() ? json(nullptr) : j;
}

// A store, optionally a pool with the fake runner, and the server on a free port.
class ApiTest : public ::testing::Test {
 protected:
  void Start(bool with_pool, std::string token = {}) {
    auto s = store::Store::Open(dir_.File("db"));
    ASSERT_TRUE(s.ok()) << s.status().ToString();
    store_ = std::move(s).value();
    const pool::Fitter fitter = [](const std::vector<store::ResultRow>& rows,
                                   const pool::FitRequest& r) {
      return json::array({{{"mu", rows.front().point.mu},
                           {"omega_hat_over_2pi", rows.front().point.omega_hat_over_2pi},
                           {"N", rows.front().point.N},
                           {"status", r.provisional ? "provisional" : "final"},
                           {"points", rows.size()}}});
    };
    if (with_pool) {
      pool::PoolOptions o;
      o.workers = 2;
      o.data_dir = dir_.File("data");
      o.heartbeat_seconds = 0.05;
      o.idle_poll_seconds = 0.05;
      o.log = [](const std::string&) {};
      pool_ = std::make_unique<pool::WorkerPool>(
          *store_, pool::FakeRunner({std::chrono::milliseconds(20), 2}), o, fitter);
      ASSERT_TRUE(pool_->Start().ok());
    }
    ApiOptions ao;
    ao.port = 0;
    ao.token = std::move(token);
    ao.limits.max_body_bytes = 64 * 1024;
    ao.fitter = fitter;
    ao.engine_speed = engine_speed_;
    ao.estimate_workers = 2;
    ao.executor_state = executor_state_;
    server_ = std::make_unique<ApiServer>(*store_, pool_.get(), ao);
    ASSERT_TRUE(server_->Start().ok());
    client_ = std::make_unique<httplib::Client>("127.0.0.1", server_->port());
    client_->set_read_timeout(10);
  }

  void TearDown() override {
    if (server_) server_->Stop();
    if (pool_) pool_->Shutdown();
  }

  httplib::Result PostSpec(const std::string& text, const httplib::Headers& h = {}) {
    return client_->Post("/api/campaigns", h, text, "application/json");
  }

  std::int64_t SubmitOk(const std::string& text, const httplib::Headers& h = {}) {
    auto r = PostSpec(text, h);
    EXPECT_TRUE(r);
    if (!r) return 0;
    EXPECT_EQ(r->status, 201) << r->body;
    return Body(r).value("id", 0LL);
  }

  bool WaitDone(std::int64_t id, double timeout_s = 20) {
    auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    while (std::chrono::steady_clock::now() < until) {
      auto r = client_->Get(("/api/campaigns/" + std::to_string(id)).c_str());
      if (r && Body(r).value("state", "") == "done") return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return false;
  }

  std::string Count(const std::string& table) {
    return *store_->QueryTextForTest("SELECT COUNT(*) FROM " + table);
  }

  std::function<plan::Speed()> engine_speed_;  // of the estimates; null: none
  std::function<json()> executor_state_;       // the health route's "executor"; null: threads
  TempDir dir_;
  std::unique_ptr<store::Store> store_;
  std::unique_ptr<pool::WorkerPool> pool_;
  std::unique_ptr<ApiServer> server_;
  std::unique_ptr<httplib::Client> client_;
};

TEST_F(ApiTest, HealthMetricsAndTheStatusPage) {
  Start(true);
  auto health = client_->Get("/api/health");
  ASSERT_TRUE(health);
  EXPECT_EQ(health->status, 200);
  EXPECT_EQ(Body(health)["status"], "ok");
  EXPECT_EQ(Body(health)["workers"], 2);
  EXPECT_EQ(Body(health)["executor"], (json{{"kind", "threads"}}));
  EXPECT_EQ(client_->Get("/metrics")->body.find("grainsweep_slurm"), std::string::npos);
  auto metrics = client_->Get("/metrics");
  ASSERT_TRUE(metrics);
  EXPECT_EQ(metrics->status, 200);
  EXPECT_NE(metrics->get_header_value("Content-Type").find("text/plain"), std::string::npos);
  for (const char* name : {"grainsweep_jobs{state=\"pending\"}", "grainsweep_queue_depth",
                           "grainsweep_steps_per_second", "grainsweep_worker_cpu_seconds_total",
                           "grainsweep_scheduler_cpu_seconds_total"}) {
    EXPECT_NE(metrics->body.find(name), std::string::npos) << name;
  }
  auto page = client_->Get("/");
  ASSERT_TRUE(page);
  EXPECT_EQ(page->status, 200);
  EXPECT_NE(page->get_header_value("Content-Type").find("text/html"), std::string::npos);
  EXPECT_NE(page->body.find("/api/campaigns"), std::string::npos);
}

// The real executor's state: SlurmExecutor.TheHealthRouteAndStatusShow... (tests/e2e).
TEST_F(ApiTest, HealthSaysWhereJobsRunAndHowThatStands_FakeExecutorState) {
  std::atomic<int> calls = 0;  // called on a handler thread
  executor_state_ = [&calls] {
    ++calls;
    return json{{"kind", "slurm"}, {"queue_known", false}, {"last_error", "squeue failed: x"}};
  };
  Start(true);
  auto reply = client_->Get("/api/health");
  ASSERT_TRUE(reply);
  EXPECT_EQ(reply->status, 200) << "it answered; a load balancer reads \"status\"";
  const json health = Body(reply);
  EXPECT_EQ(health["status"], "degraded");
  ASSERT_EQ(health["problems"].size(), 1u) << health.dump();
  EXPECT_EQ(health["problems"][0]["what"], "executor");
  EXPECT_EQ(health["problems"][0]["reason"],
            "the Slurm executor does not know its pilots' state: squeue failed: x");
  EXPECT_GT(health["problems"][0]["since"].get<double>(), 0);
  EXPECT_EQ(health["executor"]["last_error"], "squeue failed: x");
  EXPECT_EQ(calls.load(), 1) << "asked per request, not cached at start";
  (void)client_->Get("/api/health");
  EXPECT_EQ(calls.load(), 2);
  const std::string metrics = client_->Get("/metrics")->body;
  EXPECT_NE(metrics.find("\ngrainsweep_slurm_queue_known 0\n"), std::string::npos) << metrics;
  EXPECT_NE(metrics.find("\ngrainsweep_slurm_pilots{state=\"running\"} 0\n"), std::string::npos);
  EXPECT_NE(metrics.find("\ngrainsweep_health_degraded 1\n"), std::string::npos) << metrics;
  EXPECT_NE(metrics.find("\ngrainsweep_problem{what=\"executor\"} 1\n"), std::string::npos);
  EXPECT_NE(metrics.find("\ngrainsweep_problem{what=\"data_disk\"} 0\n"), std::string::npos);
  server_->Stop();  // before `calls` goes
}

// A Slurm executor that answers, then one whose last cycle failed (queue known): only the second
// is a problem.
TEST(ServiceHealth, ASlurmExecutorIsAProblemWhileItsLastCycleFailed) {
  TempDir dir;
  auto s = store::Store::Open(dir.File("db"));
  ASSERT_TRUE(s.ok());
  json e = {{"kind", "slurm"}, {"queue_known", true}, {"last_error", nullptr}};
  EXPECT_EQ((*service::Health(**s, nullptr, e))["status"], "ok");
  e["last_error"] = "sbatch failed: exit 1: Invalid account";
  const json h = *service::Health(**s, nullptr, e);
  EXPECT_EQ(h["status"], "degraded");
  ASSERT_EQ(h["problems"].size(), 1u);
  EXPECT_EQ(h["problems"][0]["reason"],
            "the Slurm executor's last cycle failed: sbatch failed: exit 1: Invalid account");
}

// The database full (SQLITE_FULL through PRAGMA max_page_count): submissions answer 503 and
// the health route says why, until a write that needs more room succeeds.
TEST_F(ApiTest, HealthIsDegradedWhileTheDatabaseIsFullAndOkOnceAWriteGrowsItAgain) {
  Start(true);
  EXPECT_EQ(Body(client_->Get("/api/health"))["problems"], json::array());
  auto pages = store_->QueryTextForTest("PRAGMA page_count");
  ASSERT_TRUE(pages.ok());
  ASSERT_TRUE(store_->ExecForTest("PRAGMA max_page_count = " + *pages).ok());
  const std::string big = SpecText("big", R"({"logspace": {"from": 1e-6, "to": 1, "num": 300}})");
  auto refused = PostSpec(big);
  ASSERT_TRUE(refused);
  EXPECT_EQ(refused->status, 503) << refused->body;
  auto reply = client_->Get("/api/health");
  ASSERT_TRUE(reply);
  EXPECT_EQ(reply->status, 200);
  const json health = Body(reply);
  EXPECT_EQ(health["status"], "degraded") << health.dump();
  ASSERT_EQ(health["problems"].size(), 1u) << health.dump();
  const json& p = health["problems"][0];
  EXPECT_EQ(p["what"], "database");
  const std::string reason = p["reason"];
  EXPECT_EQ(reason.rfind("the database " + dir_.File("db") + " is full: a write ", 0), 0u)
      << reason;
  EXPECT_NE(reason.find("database or disk is full"), std::string::npos) << reason;
  EXPECT_NE(reason.find("submissions and job updates fail until there is room"), std::string::npos);
  EXPECT_NEAR(p["since"].get<double>(), store_->Now(), 60);
  std::string metrics = client_->Get("/metrics")->body;
  EXPECT_NE(metrics.find("\ngrainsweep_health_degraded 1\n"), std::string::npos) << metrics;
  EXPECT_NE(metrics.find("\ngrainsweep_problem{what=\"database\"} 1\n"), std::string::npos);
  EXPECT_NE(metrics.find("\ngrainsweep_store_write_failures_total{reason=\"full\"} 1\n"),
            std::string::npos);
  // The pool's heartbeats go on committing meanwhile; only room clears it.
  EXPECT_EQ(Body(client_->Get("/api/health"))["status"], "degraded");
  ASSERT_TRUE(store_->ExecForTest("PRAGMA max_page_count = 1073741823").ok());
  EXPECT_EQ(PostSpec(big)->status, 201);
  const json after = Body(client_->Get("/api/health"));
  EXPECT_EQ(after["status"], "ok") << after.dump();
  EXPECT_EQ(after["problems"], json::array());
  metrics = client_->Get("/metrics")->body;
  EXPECT_NE(metrics.find("\ngrainsweep_health_degraded 0\n"), std::string::npos) << metrics;
  EXPECT_NE(metrics.find("\ngrainsweep_problem{what=\"database\"} 0\n"), std::string::npos);
  EXPECT_NE(metrics.find("\ngrainsweep_store_write_failures_total{reason=\"full\"} 1\n"),
            std::string::npos);
}

// The floor of free space, set above what the temp dir's file system has: both the data
// directory and the database are "nearly full", since the first time it was seen.
TEST_F(ApiTest, HealthNamesAFileSystemBelowTheFloorOfFreeSpace) {
  Start(true);
  service::HealthOptions options;
  options.min_free_bytes = std::numeric_limits<std::uint64_t>::max();
  auto first = service::Health(*store_, pool_.get(), nullptr, options);
  ASSERT_TRUE(first.ok());
  EXPECT_EQ((*first)["status"], "degraded");
  ASSERT_EQ((*first)["problems"].size(), 2u) << first->dump();
  const json& data = (*first)["problems"][0];
  EXPECT_EQ(data["what"], "data_disk");
  const std::string data_dir = fs::absolute(dir_.File("data")).string();
  EXPECT_EQ(data["reason"].get<std::string>().rfind(
                "the data directory " + data_dir + " is nearly full: its file system has ", 0),
            0u)
      << data["reason"];
  EXPECT_NE(data["reason"].get<std::string>().find(" MiB free, below the floor of "),
            std::string::npos);
  EXPECT_EQ((*first)["problems"][1]["what"], "database");
  EXPECT_NE((*first)["problems"][1]["reason"].get<std::string>().find("is nearly full"),
            std::string::npos);
  auto again = service::Health(*store_, pool_.get(), nullptr, options);
  EXPECT_EQ((*again)["problems"][0]["since"], data["since"]) << "since it was first seen";
  auto metrics = service::Metrics(*store_, pool_.get(), nullptr, options);
  ASSERT_TRUE(metrics.ok());
  EXPECT_NE(metrics->find("\ngrainsweep_problem{what=\"data_disk\"} 1\n"), std::string::npos)
      << *metrics;
  EXPECT_NE(metrics->find("\ngrainsweep_data_disk_free_bytes "), std::string::npos);
  EXPECT_NE(metrics->find("\ngrainsweep_database_disk_free_bytes "), std::string::npos);
  // The default floor (64 MiB) is below what the temp dir has.
  EXPECT_EQ((*service::Health(*store_, pool_.get()))["status"], "ok");
}

// A runner whose shear jobs all fail finding the disk full (ENOSPC, as base/durable_file.h
// reports it): data_disk with how many attempts failed (two jobs, three attempts each), over HTTP
// and in /metrics.
TEST_F(ApiTest, HealthIsDegradedWhileJobsFailFindingTheDataDiskFull) {
  store_ = std::move(store::Store::Open(dir_.File("db"))).value();
  pool::JobRunner runner = pool::FakeRunner({std::chrono::milliseconds(5), 1});
  runner.shear = [](const dem::JobParams&, const JobPaths& paths, const CheckpointPolicy&,
                    const RunControl&) -> base::Result<JobOutput> {
    return base::Status::ResourceExhausted("cannot write " + paths.job_dir +
                                           "/checkpoint: No space left on device");
  };
  pool::PoolOptions o;
  o.workers = 1;
  o.data_dir = dir_.File("data");
  o.heartbeat_seconds = 0.05;
  o.idle_poll_seconds = 0.05;
  o.log = [](const std::string&) {};
  pool_ = std::make_unique<pool::WorkerPool>(*store_, runner, o);
  ASSERT_TRUE(pool_->Start().ok());
  ApiOptions ao;
  ao.port = 0;
  server_ = std::make_unique<ApiServer>(*store_, pool_.get(), ao);
  ASSERT_TRUE(server_->Start().ok());
  client_ = std::make_unique<httplib::Client>("127.0.0.1", server_->port());
  const std::int64_t id = SubmitOk(SpecText("nospace", "[1e-5]"));
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  json health;
  while (std::chrono::steady_clock::now() < until) {
    health = Body(client_->Get("/api/health"));
    if (health["problems"].size() == 1 && health["problems"][0]["reason"].get<std::string>().find(
                                              "6 job attempts") != std::string::npos) {
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_EQ(health["status"], "degraded") << health.dump();
  ASSERT_EQ(health["problems"].size(), 1u) << health.dump();
  EXPECT_EQ(health["problems"][0]["what"], "data_disk");
  const std::string reason = health["problems"][0]["reason"];
  const std::string data_dir = fs::absolute(dir_.File("data")).string();
  EXPECT_EQ(reason.rfind("the data directory " + data_dir +
                             " is full: 6 job attempts failed writing there in the last ",
                         0),
            0u)
      << reason;
  EXPECT_NE(reason.find("(resource_exhausted: cannot write "), std::string::npos) << reason;
  EXPECT_NE(reason.find("No space left on device)"), std::string::npos) << reason;
  const std::string metrics = client_->Get("/metrics")->body;
  EXPECT_NE(metrics.find("\ngrainsweep_jobs_failed_resource_exhausted_total 6\n"),
            std::string::npos)
      << metrics;
  EXPECT_NE(metrics.find("\ngrainsweep_jobs_failed_no_space_total 6\n"), std::string::npos);
  EXPECT_NE(metrics.find("\ngrainsweep_problem{what=\"data_disk\"} 1\n"), std::string::npos);
  EXPECT_EQ(Body(client_->Get("/api/campaigns/" + std::to_string(id)))["jobs"]["failed"], 2);
}

TEST_F(ApiTest, SubmitWatchAndReadResultsAndFits) {
  Start(true);
  auto r = PostSpec(SpecText("flow"));
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 201);
  const auto id = Body(r)["id"].get<std::int64_t>();
  EXPECT_EQ(Body(r)["jobs"], 8);
  // The same spec again is the same campaign.
  auto again = PostSpec(SpecText("flow"));
  EXPECT_EQ(again->status, 200);
  EXPECT_EQ(Body(again)["id"], id);
  ASSERT_TRUE(WaitDone(id));
  auto one = Body(client_->Get(("/api/campaigns/" + std::to_string(id)).c_str()));
  EXPECT_EQ(one["jobs"]["done"], 8);
  EXPECT_EQ(one["jobs"]["total"], 8);
  EXPECT_EQ(one["progress"], 1.0);
  EXPECT_TRUE(one.contains("eta_s"));
  auto list = Body(client_->Get("/api/campaigns"));
  ASSERT_EQ(list["campaigns"].size(), 1u);
  EXPECT_EQ(list["campaigns"][0]["name"], "flow");
  auto results = Body(client_->Get(("/api/campaigns/" + std::to_string(id) + "/results").c_str()));
  ASSERT_EQ(results["results"].size(), 6u);
  const json& first = results["results"][0];
  EXPECT_TRUE(first["storage_modulus"].is_number());
  EXPECT_TRUE(first["loss_modulus"].is_number());
  EXPECT_TRUE(first["result"]["storage_modulus_h1"].is_number());
  EXPECT_EQ(first["params"]["N"], 64);
  // The pool stores the final fit right after the group's last job: poll until it is there.
  json fits;
  for (int k = 0; k < 500; ++k) {
    fits = Body(client_->Get(("/api/campaigns/" + std::to_string(id) + "/fits").c_str()));
    if (fits.is_array() && fits.size() == 1 && fits[0]["status"] == "final") break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ASSERT_TRUE(fits.is_array());
  ASSERT_EQ(fits.size(), 1u);
  EXPECT_EQ(fits[0]["status"], "final");
  EXPECT_EQ(fits[0]["jobs_done"], 6);
}

// The estimate of plan/cost.h in submit's reply and the campaign view, at a fake speed.
TEST_F(ApiTest, SubmitAndTheCampaignViewCarryTheCostEstimateAtAFakeSpeed) {
  engine_speed_ = [] { return plan::Speed{1e7, "fake speed"}; };
  Start(false);
  auto r = PostSpec(SpecText("estimated"));
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 201) << r->body;
  const json reply = Body(r);
  const json& e = reply["estimate"];
  ASSERT_TRUE(e.is_object()) << r->body;
  // 2 pressures x 3 amplitudes at N = 64, 1 + 1 cycles of the default 200 samples at
  // Omega/2pi = 1e-3, dt = 0.05: a period of 20 000 steps.
  EXPECT_EQ(e["jobs"], 6);
  EXPECT_EQ(e["preparations"], 2);
  EXPECT_EQ(e["shear_particle_steps"]["lo"].get<double>(), 6.0 * 64 * 20000 * 2);
  EXPECT_EQ(e["workers"], 2);
  EXPECT_EQ(e["speed"]["source"], "fake speed");
  EXPECT_DOUBLE_EQ(e["cpu_hours"]["hi"].get<double>(),
                   e["particle_steps"]["hi"].get<double>() / 1e7 / 3600);
  auto view = client_->Get(("/api/campaigns/" + reply["id"].dump()).c_str());
  ASSERT_TRUE(view);
  EXPECT_EQ(Body(view)["estimate"], e);
}

TEST_F(ApiTest, WithoutAnEngineSpeedTheEstimateIsNull) {
  Start(false);
  auto r = PostSpec(SpecText("unestimated"));
  ASSERT_TRUE(r);
  EXPECT_TRUE(Body(r).contains("estimate"));
  EXPECT_TRUE(Body(r)["estimate"].is_null());
}

TEST_F(ApiTest, BadJsonIs400AndAnInvalidSpecIs422WithEveryProblemAndWritesNothing) {
  Start(false);
  auto bad = PostSpec("{\"name\": ");
  ASSERT_TRUE(bad);
  EXPECT_EQ(bad->status, 400);
  EXPECT_TRUE(Body(bad)["error"].is_string());
  auto overflow = PostSpec(R"({"name": "x", "grid": {"pressure_hat": [1e999]}})");
  EXPECT_EQ(overflow->status, 400);
  auto invalid = PostSpec(R"({"name": "x", "grid": {"pressure_hat": [-1], "gamma0_eff": [1e-4],
      "omega_hat_over_2pi": [1e-3], "mu": ["one"]}, "system": {"N": 64, "seeds": [1]},
      "bogus": 1})");
  ASSERT_TRUE(invalid);
  EXPECT_EQ(invalid->status, 422);
  json body = Body(invalid);
  EXPECT_TRUE(body["error"].is_string());
  ASSERT_TRUE(body["problems"].is_array());
  EXPECT_GE(body["problems"].size(), 3u);
  std::string fields;
  for (const auto& p : body["problems"]) {
    EXPECT_TRUE(p["field"].is_string());
    EXPECT_TRUE(p["reason"].is_string());
    fields += p["field"].get<std::string>() + " ";
  }
  EXPECT_NE(fields.find("grid.mu[0]"), std::string::npos) << fields;
  EXPECT_NE(fields.find("grid.pressure_hat[0]"), std::string::npos) << fields;
  EXPECT_EQ(Count("campaigns"), "0");
  EXPECT_EQ(Count("jobs"), "0");
  EXPECT_EQ(Count("events"), "0");
}

TEST_F(ApiTest, ABodyOverTheLimitIs413) {
  Start(false);
  std::string huge = SpecText("huge");
  huge.insert(huge.size() - 1, ", \"pad\": \"" + std::string(100 * 1024, 'x') + "\"");
  auto r = PostSpec(huge);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 413);
  EXPECT_TRUE(Body(r)["error"].is_string()) << r->body;
  EXPECT_EQ(Count("campaigns"), "0");
}

TEST_F(ApiTest, UnknownIdsAndRoutesAre404Json) {
  Start(false);
  for (const char* path :
       {"/api/campaigns/42", "/api/campaigns/42/jobs", "/api/jobs/42", "/api/campaigns/42/results",
        "/api/campaigns/42/fits", "/api/campaigns/abc", "/api/nothing", "/nothing"}) {
    auto r = client_->Get(path);
    ASSERT_TRUE(r) << path;
    EXPECT_EQ(r->status, 404) << path;
    EXPECT_TRUE(Body(r)["error"].is_string()) << path << ": " << r->body;
  }
  auto cancel = client_->Post("/api/campaigns/42/cancel", "", "application/json");
  EXPECT_EQ(cancel->status, 404);
  auto resume = client_->Post("/api/campaigns/42/resume", "", "application/json");
  EXPECT_EQ(resume->status, 404);
}

TEST_F(ApiTest, JobsArePaginatedAndFilteredByState) {
  Start(false);
  const auto id =
      SubmitOk(SpecText("pages", R"({"logspace": {"from": 1e-5, "to": 1, "num": 12}})"));
  const std::string base = "/api/campaigns/" + std::to_string(id) + "/jobs";
  auto all = Body(client_->Get(base.c_str()));
  EXPECT_EQ(all["total"], 26);
  EXPECT_EQ(all["jobs"].size(), 26u);
  auto page = Body(client_->Get((base + "?offset=5&limit=10").c_str()));
  EXPECT_EQ(page["total"], 26);
  EXPECT_EQ(page["offset"], 5);
  EXPECT_EQ(page["limit"], 10);
  ASSERT_EQ(page["jobs"].size(), 10u);
  EXPECT_EQ(page["jobs"][0]["id"], all["jobs"][5]["id"]);
  auto tail = Body(client_->Get((base + "?offset=20&limit=10").c_str()));
  EXPECT_EQ(tail["jobs"].size(), 6u);
  // Run the two preparations by hand: two done, the rest pending.
  for (int i = 0; i < 2; ++i) {
    auto job = store_->ClaimNext("t", 30);
    ASSERT_TRUE(job.ok() && job->has_value());
    ASSERT_TRUE(store_->CompleteJob((*job)->id, "t", "", {}).ok());
  }
  auto done = Body(client_->Get((base + "?state=done").c_str()));
  EXPECT_EQ(done["total"], 2);
  EXPECT_EQ(done["jobs"][0]["kind"], "prep");
  auto pending = Body(client_->Get((base + "?state=pending&limit=3").c_str()));
  EXPECT_EQ(pending["total"], 24);
  EXPECT_EQ(pending["jobs"].size(), 3u);
  for (const char* q : {"?state=bogus", "?limit=0", "?limit=100000", "?offset=-1", "?limit=x"}) {
    auto r = client_->Get((base + q).c_str());
    EXPECT_EQ(r->status, 400) << q;
    EXPECT_TRUE(Body(r)["error"].is_string()) << q;
  }
  // One job: parameters, progress, attempts, error, events.
  const auto job_id = pending["jobs"][0]["id"].get<std::int64_t>();
  auto job = Body(client_->Get(("/api/jobs/" + std::to_string(job_id)).c_str()));
  EXPECT_EQ(job["state"], "pending");
  EXPECT_EQ(job["kind"], "shear");
  EXPECT_EQ(job["params"]["N"], 64);
  EXPECT_TRUE(job["params"]["gamma0_eff"].is_number());
  EXPECT_EQ(job["attempts"], 0);
  EXPECT_EQ(job["max_attempts"], 3);
  EXPECT_TRUE(job["error"].is_null());
  EXPECT_EQ(job["progress"], 0.0);
  EXPECT_EQ(job["campaigns"], json::array({id}));
  EXPECT_TRUE(job["events"].is_array());
}

TEST_F(ApiTest, CancelAndResumeAnswer409WhenTheStateForbidsThem) {
  Start(false);
  const auto id = SubmitOk(SpecText("states"));
  const std::string base = "/api/campaigns/" + std::to_string(id);
  auto resume = client_->Post((base + "/resume").c_str(), "", "application/json");
  EXPECT_EQ(resume->status, 409) << resume->body;
  auto cancel = client_->Post((base + "/cancel").c_str(), "", "application/json");
  EXPECT_EQ(cancel->status, 200) << cancel->body;
  EXPECT_EQ(Body(cancel)["state"], "cancelled");
  EXPECT_EQ(Body(cancel)["jobs"]["cancelled"], 8);
  auto twice = client_->Post((base + "/cancel").c_str(), "", "application/json");
  EXPECT_EQ(twice->status, 409);
  EXPECT_TRUE(Body(twice)["error"].is_string());
  resume = client_->Post((base + "/resume").c_str(), "", "application/json");
  EXPECT_EQ(resume->status, 200);
  EXPECT_EQ(Body(resume)["jobs"]["pending"], 8);
  auto fits = Body(client_->Get((base + "/fits").c_str()));
  ASSERT_EQ(fits.size(), 1u);
  EXPECT_EQ(fits[0]["status"], "provisional");
  EXPECT_EQ(fits[0]["jobs_done"], 0);
}

TEST_F(ApiTest, ATokenGuardsEveryMutatingRouteAndChangesNothingWithoutIt) {
  Start(false, "s3cret");
  auto none = PostSpec(SpecText("tok"));
  ASSERT_TRUE(none);
  EXPECT_EQ(none->status, 401);
  EXPECT_TRUE(Body(none)["error"].is_string());
  auto wrong = PostSpec(SpecText("tok"), {{"Authorization", "Bearer nope"}});
  EXPECT_EQ(wrong->status, 401);
  EXPECT_EQ(Count("campaigns"), "0");
  const httplib::Headers good = {{"Authorization", "Bearer s3cret"}};
  const auto id = SubmitOk(SpecText("tok"), good);
  ASSERT_GT(id, 0);
  const std::string base = "/api/campaigns/" + std::to_string(id);
  const std::string events = Count("events");
  for (const char* action : {"/cancel", "/resume"}) {
    auto r = client_->Post((base + action).c_str(), "", "application/json");
    EXPECT_EQ(r->status, 401) << action;
    auto w = client_->Post((base + action).c_str(), {{"Authorization", "Bearer x"}}, "",
                           "application/json");
    EXPECT_EQ(w->status, 401) << action;
  }
  EXPECT_EQ(Count("events"), events);
  EXPECT_EQ(*store_->QueryTextForTest("SELECT COUNT(*) FROM jobs WHERE state = 'pending'"), "8");
  // Reads need no token.
  EXPECT_EQ(client_->Get(base.c_str())->status, 200);
  EXPECT_EQ(client_->Get("/metrics")->status, 200);
  auto cancel = client_->Post((base + "/cancel").c_str(), good, "", "application/json");
  EXPECT_EQ(cancel->status, 200);
  // The client class sends the token too.
  ApiClient with("http://127.0.0.1:" + std::to_string(server_->port()), "s3cret");
  auto resumed = with.Post(base + "/resume", "");
  ASSERT_TRUE(resumed.ok());
  EXPECT_EQ(resumed->status, 200);
  ApiClient without("http://127.0.0.1:" + std::to_string(server_->port()));
  auto refused = without.Post(base + "/cancel", "");
  ASSERT_TRUE(refused.ok());
  EXPECT_EQ(refused->status, 401);
  EXPECT_NE(ReplyError(*refused).find("401"), std::string::npos);
}

TEST_F(ApiTest, ASecondServerOnAPortInUseIsRefused) {
  Start(false);
  ApiOptions ao;
  ao.port = server_->port();
  ApiServer second(*store_, nullptr, ao);
  base::Status s = second.Start();
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.ToString().find("another process listens there already"), std::string::npos)
      << s.ToString();
  EXPECT_EQ(client_->Get("/api/health")->status, 200);
}

// A burst of new connections fits the listen backlog: with the library's backlog of 5 the kernel
// drops SYNs and the clients retry only after 1 s. Counted as connections that took over 0.5 s.
TEST_F(ApiTest, ABurstOfSixtyFourNewConnectionsIsAcceptedAtOnce) {
  Start(false);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<std::uint16_t>(server_->port()));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  std::vector<int> fds;
  for (int k = 0; k < 64; ++k) {
    int fd = socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK, 0);
    ASSERT_GE(fd, 0);
    connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr));
    fds.push_back(fd);
  }
  std::vector<pollfd> polls;
  for (int fd : fds) polls.push_back({fd, POLLOUT, 0});
  // Connected sockets are writable; a socket whose SYN was dropped stays unwritable for 1 s.
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  ASSERT_GE(poll(polls.data(), polls.size(), 0), 0);
  int late = 0;
  for (const pollfd& p : polls) late += (p.revents & POLLOUT) ? 0 : 1;
  for (int fd : fds) close(fd);
  EXPECT_EQ(late, 0);
}

// `curl -X POST URL` sends no Content-Length. The library alone would wait for a body until its
// read timeout and answer a bare 400; the server answers 411 at once, saying what to send.
TEST_F(ApiTest, APostWithoutContentLengthIs411SayingWhatToSend) {
  Start(false);
  const auto id = SubmitOk(R"({"name": "cl", "grid": {"pressure_hat": [1e-3], "gamma0_eff": [1e-5],
      "omega_hat_over_2pi": [1e-3], "mu": [1.0]}, "system": {"N": 64, "seeds": [1]}})");
  int fd = socket(AF_INET, SOCK_STREAM, 0);
  ASSERT_GE(fd, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<std::uint16_t>(server_->port()));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)), 0);
  const std::string request = "POST /api/campaigns/" + std::to_string(id) +
                              "/cancel HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n";
  ASSERT_EQ(write(fd, request.data(), request.size()), static_cast<ssize_t>(request.size()));
  std::string reply;
  char buf[4096];
  for (ssize_t n; (n = read(fd, buf, sizeof buf)) > 0;)
    reply.append(buf, static_cast<std::size_t>(n));
  close(fd);
  EXPECT_EQ(reply.rfind("HTTP/1.1 411", 0), 0u) << reply;
  EXPECT_NE(reply.find("Content-Length header, 0 for no body"), std::string::npos) << reply;
  // Nothing was cancelled.
  EXPECT_EQ(Body(client_->Get(("/api/campaigns/" + std::to_string(id)).c_str()))["cancelled"],
            false);
}

// nlohmann's parse error quotes the bytes it read; dumping them unescaped used to throw
// (type_error 316) and answer 500.
TEST_F(ApiTest, InvalidUtf8InTheBodyIs400WithAMessage) {
  Start(false);
  for (const std::string& body : {std::string("{\"name\": \"\xff\xfe\"}"),
                                  std::string("{\"na\xc3\x28me\": 1}"), SpecText("ok\xe2\x82")}) {
    auto r = PostSpec(body);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 400) << r->body;
    const json reply = Body(r);
    ASSERT_TRUE(reply["error"].is_string()) << r->body;
    EXPECT_EQ(reply["error"], "the body is not valid JSON");
    ASSERT_FALSE(reply["problems"].empty());
    EXPECT_TRUE(reply["problems"][0]["reason"].is_string());
  }
  EXPECT_EQ(Count("campaigns"), "0");
}

TEST_F(ApiTest, AChunkedBodyOverTheLimitIs413BeforeItEnds) {
  Start(false);
  gs::testing::RawSocket s(server_->port());
  ASSERT_TRUE(
      s.Send("POST /api/campaigns HTTP/1.1\r\nHost: t\r\nTransfer-Encoding: chunked\r\n\r\n"));
  for (int k = 0; k < 5; ++k) ASSERT_TRUE(s.Send(gs::testing::Chunk(std::string(20000, ' '))));
  const std::string reply = s.ReadReply(5);
  EXPECT_EQ(gs::testing::StatusOf(reply), 413) << reply;
  EXPECT_TRUE(json::parse(gs::testing::BodyOf(reply), nullptr, false)["error"].is_string())
      << reply;
  EXPECT_EQ(Count("campaigns"), "0");
}

TEST_F(ApiTest, AnUnauthorizedPostIs401BeforeItsBodyIsSent) {
  Start(false, "s3cret");
  for (const char* framing : {"Content-Length: 60000", "Transfer-Encoding: chunked"}) {
    gs::testing::RawSocket s(server_->port());
    ASSERT_TRUE(
        s.Send(std::string("POST /api/campaigns HTTP/1.1\r\nHost: t\r\n") + framing + "\r\n\r\n"));
    const std::string reply = s.ReadReply(3);
    EXPECT_EQ(gs::testing::StatusOf(reply), 401) << framing << ": " << reply;
    EXPECT_NE(reply.find("WWW-Authenticate: Bearer"), std::string::npos) << reply;
  }
}

TEST_F(ApiTest, AKnownRouteWithAnotherMethodIs405JsonSayingWhichMethods) {
  Start(false);
  auto r = client_->Delete("/api/campaigns");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 405);
  EXPECT_EQ(r->get_header_value("Allow"), "POST, GET");
  EXPECT_TRUE(Body(r)["error"].is_string()) << r->body;
  auto get = client_->Get("/api/campaigns/1/cancel");
  EXPECT_EQ(get->status, 405);
  EXPECT_EQ(get->get_header_value("Allow"), "POST");
}

TEST_F(ApiTest, TheWorkerRoutesNeedTheTokenCheckTheirBodyAndSpeakOnlyForTheirWorker) {
  Start(false, "s3cret");
  const httplib::Headers good = {{"Authorization", "Bearer s3cret"}};
  ASSERT_GT(SubmitOk(SpecText("workers"), good), 0);
  // The server above takes no workers: 404. A second one does.
  auto none = client_->Post("/api/workers/claim", good, R"({"worker": "slurm:1:n:2:3"})",
                            "application/json");
  EXPECT_EQ(none->status, 404);
  pool::RemoteOptions ro;
  ro.data_dir = dir_.File("data");
  ro.lease_seconds = 60;
  pool::RemoteWorkers remote(
      *store_, {}, ro, [] {}, [](const std::string&) {});
  ApiOptions ao;
  ao.port = 0;
  ao.token = "s3cret";
  ao.remote = &remote;
  ApiServer server(*store_, nullptr, ao);
  ASSERT_TRUE(server.Start().ok());
  httplib::Client c("127.0.0.1", server.port());
  auto post = [&](const char* path, const std::string& body, bool token = true) {
    return c.Post(path, token ? good : httplib::Headers{}, body, "application/json");
  };
  const std::string events = Count("events");
  for (const char* route : {"/api/workers/claim", "/api/workers/heartbeat", "/api/workers/finish",
                            "/api/workers/notice"}) {
    EXPECT_EQ(post(route, R"({"worker": "slurm:1:n:2:3"})", false)->status, 401) << route;
    EXPECT_EQ(post(route, "{not json")->status, 400) << route;
    EXPECT_EQ(post(route, R"({"jobs": []})")->status, 422) << route;
    auto bad_id = post(route, R"({"worker": "n:2:3"})");
    EXPECT_EQ(bad_id->status, 422) << route;
    EXPECT_NE(Body(bad_id)["error"].get<std::string>().find("worker"), std::string::npos);
  }
  EXPECT_EQ(Count("events"), events) << "nothing changed";

  auto claimed = post("/api/workers/claim", R"({"worker": "slurm:1:n:2:3"})");
  ASSERT_EQ(claimed->status, 200) << claimed->body;
  const json job = Body(claimed)["job"];
  ASSERT_TRUE(job.is_object());
  EXPECT_EQ(job["kind"], "prep");
  EXPECT_TRUE(ParseJobSpec(job["params_json"].get<std::string>()).ok());
  const std::string id = std::to_string(job["id"].get<std::int64_t>());
  ASSERT_TRUE(job["lease"].is_string());
  const std::string lease = job["lease"].get<std::string>();
  EXPECT_TRUE(pool::IsLeaseSecret(lease));
  EXPECT_EQ(client_->Get("/api/jobs/" + id)->body.find(lease), std::string::npos)
      << "no route shows a lease's secret";
  EXPECT_EQ(post("/api/workers/heartbeat",
                 R"({"worker": "slurm:1:n:2:3", "jobs": [{"id": )" + id + R"(, "progress": 0.5}]})")
                ->status,
            422)
      << "a heartbeat without its lease";
  auto beat = post(
      "/api/workers/heartbeat",
      R"({"worker": "slurm:1:n:2:3", "jobs": [{"id": )" + id + R"(, "lease": ")" + lease +
          R"(", "progress": 0.25, "stage": "growth"}, {"id": 999, "lease": ")" + lease + R"("}]})");
  ASSERT_EQ(beat->status, 200) << beat->body;
  EXPECT_EQ(Body(beat)["lost"], json::array({999}));
  EXPECT_EQ(store_->GetJob(std::stoll(id))->progress, 0.25);
  const std::string with_lease = R"(, "lease": ")" + lease + R"(")";
  EXPECT_EQ(post("/api/workers/finish", R"({"worker": "slurm:1:n:2:3", "job": )" + id + with_lease +
                                            R"(, "outcome": "maybe"})")
                ->status,
            422);
  EXPECT_EQ(post("/api/workers/finish", R"({"worker": "slurm:9:n:2:3", "job": )" + id + with_lease +
                                            R"(, "outcome": "released", "reason": "x"})")
                ->status,
            409)
      << "another worker cannot speak for the job";
  EXPECT_EQ(post("/api/workers/finish", R"({"worker": "slurm:1:n:2:3", "job": )" + id +
                                            R"(, "outcome": "released", "reason": "x"})")
                ->status,
            422)
      << "nor the worker without the lease";
  auto released =
      post("/api/workers/finish", R"({"worker": "slurm:1:n:2:3", "job": )" + id + with_lease +
                                      R"(, "outcome": "released", "reason": "USR1"})");
  ASSERT_EQ(released->status, 200) << released->body;
  EXPECT_EQ(Body(released)["recorded"], "released");
  EXPECT_EQ(store_->GetJob(std::stoll(id))->state, store::JobState::kPending);
  server.Stop();
}

TEST(ApiClient, AnUnreachableServerIsAnIOError) {
  ApiClient client("http://127.0.0.1:1");
  auto r = client.Get("/api/health");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), base::StatusCode::kIOError);
}

void WriteTokenFile(const std::string& path, const std::string& text) {
  std::ofstream(path, std::ios::binary | std::ios::trunc) << text;
}

TEST(ApiToken, TokenFilesAreTrimmedAndMustNotBeEmpty) {
  TempDir dir;
  { std::ofstream(dir.File("t")) << "  abc\n"; }
  { std::ofstream(dir.File("e")) << "\n"; }
  EXPECT_EQ(*ReadTokenFile(dir.File("t")), "abc");
  EXPECT_FALSE(ReadTokenFile(dir.File("e")).ok());
  EXPECT_FALSE(ReadTokenFile(dir.File("missing")).ok());
}

// A token that no request could carry (a second line, a control byte, 133 KB) is refused when the
// file is read, saying why, rather than locking every client out.
TEST(ApiToken, TokenFilesAreOneLineOfPrintableAsciiOfAtMost4KiB) {
  TempDir dir;
  const std::string longest(kMaxTokenBytes, 'x');
  const std::vector<std::pair<std::string, std::string>> accepted = {
      {"abc", "abc"},
      {"abc\n", "abc"},
      {"abc\r\n", "abc"},
      {" \tabc \t\n", "abc"},
      {"abc\n  ", "abc"},
      {"A-z_0.9~!\"#$%&'()*+,/:;<=>?@[\\]^`{|}", "A-z_0.9~!\"#$%&'()*+,/:;<=>?@[\\]^`{|}"},
      {longest + "\n", longest}};
  for (const auto& [text, token] : accepted) {
    WriteTokenFile(dir.File("t"), text);
    auto read = ReadTokenFile(dir.File("t"));
    ASSERT_TRUE(read.ok()) << text << ": " << read.status().ToString();
    EXPECT_EQ(*read, token);
  }
  const std::vector<std::pair<std::string, std::string>> refused = {
      {"", "is empty"},
      {" \n", "is empty"},
      {"\n\n", "more than one line"},
      {"abc\n\n", "more than one line"},
      {"ab\ncd\n", "more than one line (a newline at byte 2"},
      {"ab\rcd", "more than one line"},
      {"\nabc", "more than one line"},
      {"ab cd", "whitespace (0x20) at byte 2"},
      {"ab\tcd", "whitespace (0x09)"},
      {std::string("ab\0cd", 5), "a control byte (0x00) at byte 2"},
      {"ab\x1b"
       "cd",
       "a control byte (0x1b)"},
      {"ab\x7f"
       "cd",
       "a control byte (0x7f)"},
      {"ab\xc3\xa9", "not ASCII (0xc3)"},
      {longest + "x", "holds 4097 bytes; a token has at most 4096"},
      {std::string(133 * 1000, 'a'), "is longer than 16384 bytes"}};
  for (const auto& [text, why] : refused) {
    WriteTokenFile(dir.File("t"), text);
    auto read = ReadTokenFile(dir.File("t"));
    ASSERT_FALSE(read.ok()) << text;
    EXPECT_EQ(read.status().code(), base::StatusCode::kInvalidArgument) << text;
    EXPECT_NE(read.status().message().find("token file " + dir.File("t") + " "), std::string::npos)
        << read.status().message();
    EXPECT_NE(read.status().message().find(why), std::string::npos)
        << text.substr(0, 40) << ": " << read.status().message();
  }
}

// ServeInProcess (the seam of the request fuzzer) answers what the server answers on its socket:
// the same status and body for each refusal and for a handler's reply.
TEST_F(ApiTest, ServeInProcessAnswersWhatTheSocketAnswers) {
  Start(false, "s3cret");
  struct Case {
    std::string wire;      // the request on the socket
    http::Request direct;  // the same request, as the library hands it over
  };
  const std::string auth = "Bearer s3cret";
  const std::string bad = R"({"name": 1})";
  std::vector<Case> cases = {
      {"GET /api/campaigns/77 HTTP/1.1\r\nHost: t\r\n\r\n",
       {"GET", "/api/campaigns/77", {}, {{"Host", "t"}}, {}, {}}},
      {"DELETE /api/campaigns HTTP/1.1\r\nHost: t\r\n\r\n",
       {"DELETE", "/api/campaigns", {}, {{"Host", "t"}}, {}, {}}},
      {"POST /api/campaigns/1/cancel HTTP/1.1\r\nHost: t\r\n\r\n",
       {"POST", "/api/campaigns/1/cancel", {}, {{"Host", "t"}}, {}, {}}},
      {"POST /api/campaigns HTTP/1.1\r\nHost: t\r\nContent-Length: 2\r\n\r\n{}",
       {"POST", "/api/campaigns", {}, {{"Host", "t"}, {"Content-Length", "2"}}, {}, "{}"}},
      {"POST /api/campaigns HTTP/1.1\r\nHost: t\r\nAuthorization: " + auth +
           "\r\nContent-Length: 90000\r\n\r\n",
       {"POST",
        "/api/campaigns",
        {},
        {{"Host", "t"}, {"Authorization", auth}, {"Content-Length", "90000"}},
        {},
        {}}},
      {"POST /api/campaigns HTTP/1.1\r\nHost: t\r\nAuthorization: " + auth +
           "\r\nContent-Length: 3\r\n\r\n{x}",
       {"POST",
        "/api/campaigns",
        {},
        {{"Host", "t"}, {"Authorization", auth}, {"Content-Length", "3"}},
        {},
        "{x}"}},
      {"POST /api/campaigns HTTP/1.1\r\nHost: t\r\nAuthorization: " + auth +
           "\r\nContent-Length: " + std::to_string(bad.size()) + "\r\n\r\n" + bad,
       {"POST",
        "/api/campaigns",
        {},
        {{"Host", "t"}, {"Authorization", auth}, {"Content-Length", std::to_string(bad.size())}},
        {},
        bad}},
      {"GET /api/campaigns/1/jobs?limit=0 HTTP/1.1\r\nHost: t\r\n\r\n",
       {"GET", "/api/campaigns/1/jobs", {{"limit", "0"}}, {{"Host", "t"}}, {}, {}}},
      {"GET /api/campaigns HTTP/1.1\r\nHost: t\r\n\r\n",
       {"GET", "/api/campaigns", {}, {{"Host", "t"}}, {}, {}}},
      {"GET /api/campaigns/1%00/jobs HTTP/1.1\r\nHost: t\r\n\r\n",
       {"GET", std::string("/api/campaigns/1\0/jobs", 23), {}, {{"Host", "t"}}, {}, {}}},
      {"GET /api/campaigns/1/jobs?state=%01 HTTP/1.1\r\nHost: t\r\n\r\n",
       {"GET", "/api/campaigns/1/jobs", {{"state", "\x01"}}, {{"Host", "t"}}, {}, {}}},
      {"GET /api/campaigns HTTP/1.1\r\nHost: t\r\nContent-Length: 2\r\n\r\n{}",
       {"GET", "/api/campaigns", {}, {{"Host", "t"}, {"Content-Length", "2"}}, {}, "{}"}},
      {"POST /api/campaigns HTTP/1.1\r\nHost: t\r\nAuthorization: " + auth +
           "\r\nContent-Length: 2\r\nTransfer-Encoding: chunked\r\n\r\n",
       {"POST",
        "/api/campaigns",
        {},
        {{"Host", "t"},
         {"Authorization", auth},
         {"Content-Length", "2"},
         {"Transfer-Encoding", "chunked"}},
        {},
        {}}},
      {"POST /api/campaigns HTTP/1.1\r\nHost: t\r\nAuthorization: " + auth +
           "\r\nContent-Length: 2\r\nContent-Length: 3\r\n\r\n{}",
       {"POST",
        "/api/campaigns",
        {},
        {{"Host", "t"}, {"Authorization", auth}, {"Content-Length", "2"}, {"Content-Length", "3"}},
        {},
        "{}"}},
      {"POST /api/campaigns HTTP/1.1\r\nHost: t\r\nTransfer-Encoding: gzip\r\n\r\n",
       {"POST", "/api/campaigns", {}, {{"Host", "t"}, {"Transfer-Encoding", "gzip"}}, {}, {}}},
      {"POST /api/campaigns/1/cancel HTTP/1.1\r\nHost: t\r\nAuthorization: " + auth +
           "\r\nContent-Length: 5000\r\n\r\n",
       {"POST",
        "/api/campaigns/1/cancel",
        {},
        {{"Host", "t"}, {"Authorization", auth}, {"Content-Length", "5000"}},
        {},
        {}}},
  };
  std::set<int> statuses;
  for (const Case& c : cases) {
    gs::testing::RawSocket s(server_->port());
    ASSERT_TRUE(s.Send(c.wire));
    const std::string reply = s.ReadReply(5);
    const http::Response direct = server_->ServeInProcess(c.direct);
    EXPECT_EQ(gs::testing::StatusOf(reply), direct.status) << c.wire << "\n" << reply;
    EXPECT_EQ(gs::testing::BodyOf(reply), direct.body) << c.wire;
    EXPECT_EQ(direct.content_type, "application/json") << c.wire;
    statuses.insert(direct.status);
  }
  EXPECT_EQ(statuses, (std::set<int>{200, 400, 401, 404, 405, 411, 413, 422, 501}));
  EXPECT_EQ(Count("campaigns"), "0");
}

// ---- exports: fixed columns, bounded memory, a cap; the token beyond loopback ----------------

// A result the engine could have written, plus keys it never writes (a spreadsheet formula, CSV
// punctuation), each with an `_err` so that the former rule ("any other key a result holds")
// would have exported it.
const char* kHostileResult = R"json({"storage_modulus": 0.5, "storage_modulus_err": 0.01,
    "loss_modulus": 0.125, "loss_modulus_err": 0.02, "phi_mean": 0.75,
    "=HYPERLINK(\"x\")": 1, "=HYPERLINK(\"x\")_err": 2, "a,b\nc": 3, "a,b\nc_err": 4})json";

// Every job of the store done: preparations with nothing, shear jobs with `result`.
void CompleteAll(store::Store& s, const std::string& result) {
  const auto columns = pool::CheckResult(json::parse(result));
  ASSERT_TRUE(columns.ok()) << columns.status().ToString();
  for (;;) {
    auto job = s.ClaimNext("t", 60);
    ASSERT_TRUE(job.ok()) << job.status().ToString();
    if (!job->has_value()) return;
    const bool shear = (*job)->kind == store::JobKind::kShear;
    ASSERT_TRUE(s.CompleteJob((*job)->id, "t", shear ? result : "",
                              shear ? *columns : store::ResultColumns{})
                    .ok());
  }
}

std::string ColumnNames(const char* separator) {
  std::string out;
  for (const auto& c : service::ExportColumns()) out += (out.empty() ? "" : separator) + c.name;
  return out;
}

http::Request Get(std::string path, std::vector<std::pair<std::string, std::string>> query = {},
                  std::vector<std::pair<std::string, std::string>> headers = {}) {
  return {"GET", std::move(path), std::move(query), std::move(headers), {}, {}};
}

std::string BodyOf(const http::Response& r) {
  auto text = http::BodyText(r);
  EXPECT_TRUE(text.ok()) << text.status().ToString();
  return text.ok() ? *text : "";
}

TEST_F(ApiTest, ExportsHaveTheFixedColumnsAndNoKeyAResultHoldsBeyondThem) {
  Start(false);
  const std::int64_t id = SubmitOk(SpecText("hostile-keys"));
  CompleteAll(*store_, kHostileResult);
  const std::string path = "/api/campaigns/" + std::to_string(id) + "/results";
  auto csv = client_->Get(path + "?format=csv");
  ASSERT_TRUE(csv);
  ASSERT_EQ(csv->status, 200) << csv->body;
  EXPECT_EQ(csv->get_header_value("Content-Type"), "text/csv; charset=utf-8");
  const std::string header = csv->body.substr(0, csv->body.find('\n'));
  EXPECT_EQ(header, ColumnNames(","));
  EXPECT_EQ(std::count(csv->body.begin(), csv->body.end(), '\n'), 1 + 6) << csv->body;
  for (const char* leak : {"HYPERLINK", "a,b", "=", "\"", ",3,", ",4,"}) {
    EXPECT_EQ(csv->body.find(leak), std::string::npos) << leak << " in\n" << csv->body;
  }
  // The known quantities do reach their cells.
  EXPECT_NE(csv->body.find(",0.5,0.01,0.125,0.02,"), std::string::npos) << csv->body;

  auto js = client_->Get(path + "?format=json");
  ASSERT_TRUE(js);
  ASSERT_EQ(js->status, 200) << js->body;
  const json doc = json::parse(js->body);
  EXPECT_EQ(doc["columns"].size(), service::ExportColumns().size());
  ASSERT_EQ(doc["rows"].size(), 6u);
  for (const json& row : doc["rows"]) {
    EXPECT_EQ(row.size(), service::ExportColumns().size());
    EXPECT_FALSE(row.contains("=HYPERLINK(\"x\")"));
    EXPECT_FALSE(row.contains("a,b\nc"));
    EXPECT_EQ(row["phi_mean"], 0.75);
  }
  EXPECT_EQ(js->body.find("HYPERLINK"), std::string::npos);
  // In process, the reply's body is the file it was written to.
  const http::Response direct = server_->ServeInProcess(Get(path, {{"format", "json"}}));
  ASSERT_TRUE(direct.file);
  EXPECT_EQ(BodyOf(direct), js->body);
}

// The streamed bytes are those of the whole document (ExportJson, as the API and the CLI wrote
// it before) and of ExportCsv; with no row too.
TEST_F(ApiTest, TheExportWriterWritesTheBytesOfTheWholeDocument) {
  Start(false);
  const std::int64_t id = SubmitOk(SpecText("writer-bytes"));
  CompleteAll(*store_, R"({"storage_modulus": 0.1, "loss_modulus": 1e-300, "z_mean": 4})");
  auto table = service::CampaignExport(*store_, id);
  ASSERT_TRUE(table.ok());
  ASSERT_EQ(table->rows.size(), 6u);
  service::ExportTable empty = *table;
  empty.rows.clear();
  for (const service::ExportTable* t : {&*table, &empty}) {
    for (auto [format, expected] :
         {std::pair{service::ExportFormat::kJson, service::ExportJson(*t).dump()},
          std::pair{service::ExportFormat::kJsonIndented, service::ExportJson(*t).dump(1)},
          std::pair{service::ExportFormat::kCsv, service::ExportCsv(*t)}}) {
      std::string out;
      ASSERT_TRUE(service::WriteExportTable(*t, format, [&](std::string_view bytes) {
                    out.append(bytes);
                    return base::Status::Ok();
                  }).ok());
      EXPECT_EQ(out, expected) << static_cast<int>(format) << " rows " << t->rows.size();
    }
  }
  // Through a file, a page of rows at a time.
  const int fd = open(dir_.File("export.json").c_str(), O_RDWR | O_CREAT | O_TRUNC, 0600);
  ASSERT_GE(fd, 0);
  auto written = service::WriteCampaignExport(*store_, id, service::ExportFormat::kJson, fd);
  close(fd);
  ASSERT_TRUE(written.ok()) << written.status().ToString();
  EXPECT_EQ(written->rows, 6);
  std::ifstream in(dir_.File("export.json"));
  EXPECT_EQ(std::string(std::istreambuf_iterator<char>(in), {}),
            service::ExportJson(*table).dump());
}

// Past max_exports an export is refused at once (no handler thread waits), while the others and
// every other route go on; a full disk is a 503 that says so.
TEST_F(ApiTest, ExportsPastTheCapAre503AtOnceAndAFullDiskIs503DiskFull) {
  Start(false);
  const std::int64_t id = SubmitOk(SpecText("capped"));
  CompleteAll(*store_, kHostileResult);
  std::mutex mu;
  std::condition_variable cv;
  int entered = 0;
  bool release = false;
  bool full_disk = false;
  ApiOptions ao;
  ao.port = 0;
  ao.max_exports = 2;
  ao.export_file = [&]() -> base::Result<int> {
    std::unique_lock<std::mutex> lock(mu);
    if (full_disk) return open("/dev/full", O_WRONLY | O_CLOEXEC);
    ++entered;
    cv.notify_all();
    cv.wait_for(lock, std::chrono::seconds(20), [&] { return release; });
    return open(dir_.File(".").c_str(), O_TMPFILE | O_RDWR | O_CLOEXEC, 0600);
  };
  ApiServer server(*store_, nullptr, ao);
  ASSERT_TRUE(server.Start().ok());
  const std::string path = "/api/campaigns/" + std::to_string(id) + "/results?format=";
  std::vector<std::thread> exports;
  std::vector<int> statuses(2, 0);
  auto release_all = [&] {
    {
      std::lock_guard<std::mutex> lock(mu);
      release = true;
    }
    cv.notify_all();
    for (auto& t : exports) {
      if (t.joinable()) t.join();
    }
  };
  // Also when an assertion ends the test early.
  struct Finally {
    std::function<void()> f;
    ~Finally() { f(); }
  } finally{release_all};
  for (int i = 0; i < 2; ++i) {
    exports.emplace_back([&, i] {
      httplib::Client c("127.0.0.1", server.port());
      c.set_read_timeout(30);
      auto r = c.Get((path + (i ? "csv" : "json")).c_str());
      statuses[i] = r ? r->status : -1;
    });
  }
  {
    std::unique_lock<std::mutex> lock(mu);
    ASSERT_TRUE(cv.wait_for(lock, std::chrono::seconds(10), [&] { return entered == 2; }));
  }
  httplib::Client c("127.0.0.1", server.port());
  c.set_read_timeout(10);
  const auto before = std::chrono::steady_clock::now();
  auto third = c.Get((path + "csv").c_str());
  ASSERT_TRUE(third);
  EXPECT_EQ(third->status, 503);
  EXPECT_EQ(Body(third).value("error", ""), "2 exports are running; try again");
  EXPECT_EQ(third->get_header_value("Retry-After"), "1");
  EXPECT_LT(std::chrono::steady_clock::now() - before, std::chrono::seconds(2));
  auto health = c.Get("/api/health");
  ASSERT_TRUE(health);
  EXPECT_EQ(health->status, 200);
  release_all();
  EXPECT_EQ(statuses, (std::vector<int>{200, 200}));
  // The places are given back: the next one is written.
  auto again = c.Get((path + "json").c_str());
  ASSERT_TRUE(again);
  EXPECT_EQ(again->status, 200);
  EXPECT_EQ(json::parse(again->body)["rows"].size(), 6u);

  {
    std::lock_guard<std::mutex> lock(mu);
    full_disk = true;
  }
  auto full = c.Get((path + "csv").c_str());
  ASSERT_TRUE(full);
  EXPECT_EQ(full->status, 503);
  EXPECT_NE(Body(full).value("error", "").find("disk full"), std::string::npos) << full->body;
  server.Stop();
}

int OpenDescriptors() {
  int n = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator("/proc/self/fd")) ++n;
  return n;
}

// The file an export is sent from is closed once sent, when the client goes away mid-reply, and
// when a reply is dropped unsent; it never has a name in the data directory.
TEST_F(ApiTest, TheFileOfAnExportIsClosedOnEveryPath) {
  Start(false);
  const std::int64_t id = SubmitOk(SpecText("closed-files"));
  CompleteAll(*store_, kHostileResult);
  const std::string path = "/api/campaigns/" + std::to_string(id) + "/results";
  fs::create_directories(dir_.File("data"));
  ApiOptions ao;
  ao.data_dir = dir_.File("data");
  ApiServer local(*store_, nullptr, ao);
  int fd = -1;
  {
    const http::Response r = local.ServeInProcess(Get(path, {{"format", "csv"}}));
    ASSERT_TRUE(r.file);
    fd = r.file->fd();
    EXPECT_NE(fcntl(fd, F_GETFD), -1);
    // In the data directory, without a name.
    const std::string target = fs::read_symlink("/proc/self/fd/" + std::to_string(fd)).string();
    EXPECT_EQ(target.rfind(dir_.File("data") + "/", 0), 0u) << target;
    EXPECT_NE(target.find("(deleted)"), std::string::npos) << target;
    EXPECT_TRUE(fs::is_empty(dir_.File("data")));
  }
  EXPECT_EQ(fcntl(fd, F_GETFD), -1);  // dropped unsent: closed with the response
  const int baseline = OpenDescriptors();
  for (int i = 0; i < 4; ++i) {
    auto r = client_->Get((path + (i % 2 ? "?format=csv" : "?format=json")).c_str());
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 200);
    auto head = client_->Head((path + "?format=csv").c_str());
    ASSERT_TRUE(head);
    EXPECT_EQ(head->status, 200);
  }
  for (int i = 0; i < 4; ++i) {  // a client that reads the headers and leaves
    gs::testing::RawSocket s(server_->port());
    ASSERT_TRUE(s.Send("GET " + path + "?format=json HTTP/1.1\r\nHost: t\r\n\r\n"));
    char buf[64];
    ASSERT_GT(recv(s.fd(), buf, sizeof buf, 0), 0);
  }
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (OpenDescriptors() > baseline && std::chrono::steady_clock::now() < until) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_LE(OpenDescriptors(), baseline);
}

// Beyond loopback (reads_need_token) every route but the health check and the status page's
// files needs the token; without the flag, reads stay open.
TEST_F(ApiTest, WhenReadsNeedTheTokenEveryRouteButHealthAndThePageDoes) {
  Start(false, "s3cret");
  const std::int64_t id = SubmitOk(SpecText("reads"), {{"Authorization", "Bearer s3cret"}});
  ASSERT_GT(id, 0);
  ApiOptions ao;
  ao.port = 0;
  ao.token = "s3cret";
  ao.reads_need_token = true;
  ApiServer guarded(*store_, nullptr, ao);
  const std::string c = "/api/campaigns/" + std::to_string(id);
  const std::vector<http::Request> reads = {Get("/api/campaigns"),
                                            Get(c),
                                            Get(c + "/jobs"),
                                            Get(c + "/results"),
                                            Get(c + "/results", {{"format", "csv"}}),
                                            Get(c + "/fits"),
                                            Get("/api/jobs/1"),
                                            Get("/api/jobs/1/files"),
                                            Get("/api/jobs/1/loop"),
                                            Get("/api/jobs/1/snapshot"),
                                            Get("/metrics")};
  for (const http::Request& req : reads) {
    const http::Response refused = guarded.ServeInProcess(req);
    EXPECT_EQ(refused.status, 401) << req.path << ": " << refused.body;
    EXPECT_FALSE(refused.file) << req.path;
    http::Request with = req;
    with.headers.emplace_back("Authorization", "Bearer s3cret");
    EXPECT_NE(guarded.ServeInProcess(with).status, 401) << req.path;
    http::Request wrong = req;
    wrong.headers.emplace_back("Authorization", "Bearer nope");
    EXPECT_EQ(guarded.ServeInProcess(wrong).status, 401) << req.path;
    // Without the flag (loopback, or --public-read) the same read needs nothing.
    EXPECT_NE(server_->ServeInProcess(req).status, 401) << req.path;
  }
  for (const char* open : {"/api/health", "/", "/index.html", "/web/chart.umd.min.js"}) {
    EXPECT_EQ(guarded.ServeInProcess(Get(open)).status, 200) << open;
  }
  EXPECT_EQ(guarded.ServeInProcess(Get("/web/missing.js")).status, 404);
  http::Request post{"POST", c + "/cancel", {}, {{"Content-Length", "0"}}, {}, {}};
  EXPECT_EQ(guarded.ServeInProcess(post).status, 401);
}

// A stored result whose text no longer matches its SHA-256 (schema 0007) exports empty cells,
// as every view treats it, even when only a key outside the indexed columns changed.
TEST_F(ApiTest, AnExportedResultWhoseTextChangedHasEmptyCells) {
  Start(false);
  const std::int64_t id = SubmitOk(SpecText("changed-text"));
  CompleteAll(*store_, kHostileResult);
  ASSERT_TRUE(store_
                  ->ExecForTest("UPDATE results SET result_json = replace(result_json, "
                                "'\"a,b\\nc\": 3', '\"a,b\\nc\": 7') WHERE job_id = "
                                "(SELECT MIN(job_id) FROM results)")
                  .ok());
  ASSERT_EQ(
      *store_->QueryTextForTest("SELECT COUNT(*) FROM results WHERE result_json LIKE '%: 7%'"),
      "1");
  auto table = service::CampaignExport(*store_, id);
  ASSERT_TRUE(table.ok());
  std::size_t storage = 0;
  while (table->columns[storage].name != "storage_modulus") ++storage;
  ASSERT_EQ(table->rows.size(), 6u);
  EXPECT_TRUE(table->rows[0][storage].is_null());
  for (std::size_t r = 1; r < table->rows.size(); ++r) {
    EXPECT_EQ(table->rows[r][storage], 0.5) << r;
  }
}

}  // namespace
}  // namespace gs::api
