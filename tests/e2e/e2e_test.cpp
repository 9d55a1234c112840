// End to end: a real `grainsweep serve` / `grainsweep run` process and a real HTTP client.
// Most tests use the binary's test-only fake runner (GRAINSWEEP_FAKE_RUNNER=1: deterministic
// results after a short sleep, with checkpoints) so that kill -9 and resume are quick to
// exercise; one test runs the real engine on a tiny job.
#include <arpa/inet.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <httplib.h>
#include <netinet/in.h>
#include <signal.h>
#include <sqlite3.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "api/client.h"
#include "common/process.h"
#include "common/temp_dir.h"

#ifndef GRAINSWEEP_BIN
#error "GRAINSWEEP_BIN must name the grainsweep binary"
#endif

namespace gs::e2e {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using Clock = std::chrono::steady_clock;
using gs::testing::FreePort;
using gs::testing::ReadFile;
using gs::testing::WriteFile;

// The grainsweep binary run with `args`.
struct Grainsweep : gs::testing::Process {
  Grainsweep(std::vector<std::string> args, const std::vector<std::string>& env, std::string out,
             std::string err)
      : gs::testing::Process(WithProgram(std::move(args)), env, std::move(out), std::move(err)) {}
  static std::vector<std::string> WithProgram(std::vector<std::string> args) {
    args.insert(args.begin(), GRAINSWEEP_BIN);
    return args;
  }
};

// A temp dir named gs-e2e-XXXXXX.
struct TempDir : gs::testing::TempDir {
  TempDir() : gs::testing::TempDir("gs-e2e") {}
};

std::string SpecText(const std::string& name, int amplitudes = 6,
                     const std::string& pressures = "[1e-3, 2e-3]") {
  return R"({"name": ")" + name + R"(", "grid": {"pressure_hat": )" + pressures +
         R"(, "gamma0_eff": {"logspace": {"from": 1e-5, "to": 1e-1, "num": )" +
         std::to_string(amplitudes) +
         R"(}}, "omega_hat_over_2pi": [1e-3], "mu": [1.0]}, "system": {"N": 64, "seeds": [1]},
            "protocol": {"cycles_discard": 1, "cycles_average": 1}})";
}

// A `grainsweep serve` on a free port, with the fake runner.
class Server {
 public:
  Server(const TempDir& dir, int workers = 2, int fake_ms = 300, std::string token_file = {})
      : dir_(dir), workers_(workers), fake_ms_(fake_ms), token_file_(std::move(token_file)) {
    Start();
  }
  void Start() {
    port_ = FreePort();
    std::vector<std::string> args = {"serve",
                                     "--db",
                                     dir_.File("db"),
                                     "--data",
                                     dir_.File("data"),
                                     "--workers",
                                     std::to_string(workers_),
                                     "--port",
                                     std::to_string(port_)};
    if (!token_file_.empty()) {
      args.push_back("--token-file");
      args.push_back(token_file_);
    }
    process_ = std::make_unique<Grainsweep>(
        args,
        std::vector<std::string>{"GRAINSWEEP_FAKE_RUNNER=1",
                                 "GRAINSWEEP_FAKE_RUNNER_MS=" + std::to_string(fake_ms_)},
        dir_.File("serve.out"), dir_.File("serve.err"));
    api::ApiClient client(Url());
    auto until = Clock::now() + std::chrono::seconds(15);
    while (Clock::now() < until) {
      auto r = client.Get("/api/health");
      if (r.ok() && r->status == 200) return;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    ADD_FAILURE() << "the server did not come up: " << ReadFile(dir_.File("serve.err"));
  }
  void Kill9() {
    process_->Signal(SIGKILL);
    process_->Wait();
  }
  int Terminate() {
    process_->Signal(SIGTERM);
    return process_->Wait();
  }
  std::string Url() const { return "http://127.0.0.1:" + std::to_string(port_); }
  int port() const { return port_; }

 private:
  const TempDir& dir_;
  int workers_, fake_ms_;
  std::string token_file_;
  int port_ = 0;
  std::unique_ptr<Grainsweep> process_;
};

json GetJson(api::ApiClient& c, const std::string& path) {
  auto r = c.Get(path);
  EXPECT_TRUE(r.ok()) << r.status().ToString();
  if (!r.ok()) return nullptr;
  EXPECT_EQ(r->status, 200) << path << ": " << r->body;
  return r->json;
}

// Polls the campaign until `done(summary)` or the timeout; returns the last summary.
template <class F>
json WaitCampaign(api::ApiClient& c, std::int64_t id, F&& done, double timeout_s = 60) {
  json s;
  auto until = Clock::now() + std::chrono::duration<double>(timeout_s);
  while (Clock::now() < until) {
    auto r = c.Get("/api/campaigns/" + std::to_string(id));
    if (r.ok() && r->status == 200) {
      s = r->json;
      if (done(s)) return s;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(25));
  }
  ADD_FAILURE() << "campaign " << id << " did not reach the state in time: " << s.dump();
  return s;
}

bool Finished(const json& s) {
  return s["jobs"]["pending"] == 0 && s["jobs"]["running"] == 0;
}

// key -> result JSON text of every result of the campaign.
std::map<std::string, std::string> Results(api::ApiClient& c, std::int64_t id) {
  std::map<std::string, std::string> out;
  json r = GetJson(c, "/api/campaigns/" + std::to_string(id) + "/results");
  for (const auto& row : r["results"]) out[row["key"]] = row["result"].dump();
  return out;
}

std::string Sql(const std::string& db_path, const std::string& sql) {
  sqlite3* db = nullptr;
  if (sqlite3_open_v2(db_path.c_str(), &db, SQLITE_OPEN_READONLY, nullptr) != SQLITE_OK) {
    sqlite3_close(db);
    return "cannot open";
  }
  std::string out;
  sqlite3_stmt* st = nullptr;
  if (sqlite3_prepare_v2(db, sql.c_str(), -1, &st, nullptr) == SQLITE_OK) {
    while (sqlite3_step(st) == SQLITE_ROW) {
      if (!out.empty()) out += "\n";
      const unsigned char* t = sqlite3_column_text(st, 0);
      out += t ? reinterpret_cast<const char*>(t) : "";
    }
  } else {
    out = sqlite3_errmsg(db);
  }
  sqlite3_finalize(st);
  sqlite3_close(db);
  return out;
}

std::int64_t SubmitOk(api::ApiClient& c, const std::string& spec) {
  auto r = c.Post("/api/campaigns", spec);
  EXPECT_TRUE(r.ok()) << r.status().ToString();
  if (!r.ok()) return 0;
  EXPECT_EQ(r->status, 201) << r->body;
  return r->json.value("id", 0LL);
}

TEST(ServeE2E, SubmitWatchItFinishAndReadResults) {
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

TEST(ServeE2E, KilledTwiceMidRunItFinishesWithBitIdenticalResults) {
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
    std::this_thread::sleep_for(std::chrono::milliseconds(150));  // mid-job, past a checkpoint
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

TEST(ServeE2E, TwentyPollersForAMinuteWhileWorkersWriteSeeNoErrors) {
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

TEST(ServeE2E, ATokenRefusesMutationsWithoutChangingAnything) {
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

TEST(CliE2E, RunInterruptedCheckpointsAndRunningAgainResumes) {
  TempDir dir;
  WriteFile(dir.File("spec.json"), SpecText("e2e-run", 6));
  const std::vector<std::string> args = {
      "run",    dir.File("spec.json"), "--db",      dir.File("db"),
      "--data", dir.File("data"),      "--workers", "2"};
  const std::vector<std::string> env = {"GRAINSWEEP_FAKE_RUNNER=1",
                                        "GRAINSWEEP_FAKE_RUNNER_MS=400"};
  {
    Grainsweep run(args, env, dir.File("run1.out"), dir.File("run1.err"));
    std::this_thread::sleep_for(std::chrono::milliseconds(1500));
    run.Signal(SIGINT);
    int status = -1;
    ASSERT_TRUE(run.WaitFor(20, status)) << "run did not stop on SIGINT";
    EXPECT_EQ(status, 1) << run.Stderr();
    EXPECT_NE(run.Stderr().find("again to resume"), std::string::npos) << run.Stderr();
  }
  EXPECT_EQ(Sql(dir.File("db"), "SELECT COUNT(*) FROM jobs WHERE state = 'running'"), "0");
  EXPECT_NE(Sql(dir.File("db"), "SELECT COUNT(*) FROM jobs WHERE state = 'done'"), "14");
  {
    Grainsweep run(args, env, dir.File("run2.out"), dir.File("run2.err"));
    int status = -1;
    ASSERT_TRUE(run.WaitFor(60, status));
    EXPECT_EQ(status, 0) << run.Stderr();
    EXPECT_NE(run.Stderr().find("resuming"), std::string::npos) << run.Stderr();
    EXPECT_NE(run.Stdout().find("beta'"), std::string::npos) << run.Stdout();
  }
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

TEST(CliE2E, BadInputExits2NamingTheFieldAndClientCommandsTalkToAServer) {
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
    EXPECT_EQ(submit.Stdout(), "1\n");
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
#ifndef GS_E2E_HAVE_RUNNER
  GTEST_SKIP() << "grainsweep was built without gs_runner";
#else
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
  const std::string g = Sql(db, "SELECT storage_modulus FROM results");
  EXPECT_FALSE(g.empty());
  EXPECT_GT(std::atof(g.c_str()), 0.0) << g;
#endif
}

}  // namespace
}  // namespace gs::e2e
