// End to end: a rogue pilot that holds the token, against a real `grainsweep serve` (the real
// engine, no local workers) and a real data directory holding links out of it, FIFOs and device
// links; and a real `grainsweep worker` against a fake daemon whose claims name keys that are no
// keys. Nothing outside the data directory is opened, described or written, no handler is held,
// and what is refused changes nothing.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "api/client.h"
#include "api/http_server.h"
#include "base/sha256.h"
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

constexpr const char* kToken = "pilot-token-0123456789";
constexpr const char* kWorker = "slurm:77:node3:4242:1";

const char* kSpec = R"({"name": "rogue", "grid": {"pressure_hat": [1e-3], "gamma0_eff": [1e-3],
  "omega_hat_over_2pi": [1e-3], "mu": [1.0]}, "system": {"N": 64, "seeds": [1]},
  "protocol": {"cycles_discard": 1, "cycles_average": 1}})";

class HostileWorker : public ::testing::Test {
 protected:
  void SetUp() override {
    gs::testing::WriteFile(dir_.File("token"), std::string(kToken) + "\n");
    port_ = gs::testing::FreePort();
    serve_ = std::make_unique<gs::testing::Process>(
        std::vector<std::string>{GRAINSWEEP_BIN, "serve", "--db", dir_.File("db"), "--data", Data(),
                                 "--workers", "0", "--port", std::to_string(port_), "--token-file",
                                 dir_.File("token")},
        std::vector<std::string>{}, dir_.File("serve.out"), dir_.File("serve.err"));
    const auto until = Clock::now() + std::chrono::seconds(20);
    while (Clock::now() < until && !Healthy()) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    ASSERT_TRUE(Healthy()) << serve_->Stderr();
    client_ = std::make_unique<api::ApiClient>(Url(), kToken);
    auto submitted = client_->Post("/api/campaigns", kSpec);
    ASSERT_TRUE(submitted.ok() && submitted->status == 201);
  }

  std::string Url() const { return "http://127.0.0.1:" + std::to_string(port_); }
  std::string Data() const { return dir_.File("data"); }
  bool Healthy() {
    auto r = api::ApiClient(Url()).Get("/api/health");
    return r.ok() && r->status == 200;
  }

  json Post(const std::string& path, json body, int* status = nullptr) {
    body["worker"] = kWorker;
    auto r = client_->Post(path, body.dump());
    EXPECT_TRUE(r.ok());
    if (status != nullptr) *status = r.ok() ? r->status : 0;
    return r.ok() ? r->json : json();
  }

  // The preparation, claimed: {"id", "key", "lease", ...}.
  json ClaimPrep() {
    json claim = Post("/api/workers/claim", json::object());
    EXPECT_TRUE(claim["job"].is_object()) << claim.dump();
    EXPECT_EQ(claim["job"]["kind"], "prep");
    return claim["job"];
  }

  // A report of the preparation's two files, at the daemon's own paths.
  json PrepFiles(const json& job, const std::string& state_text) {
    const std::string stem = "prepared/" + job["key"].get<std::string>();
    fs::create_directories(Data() + "/prepared");
    std::ofstream(Data() + "/" + stem + ".h5") << "h5";
    return json::array({{{"name", "prepared.state"},
                         {"path", stem + ".state"},
                         {"sha256", base::Sha256Hex(state_text)},
                         {"bytes", state_text.size()}},
                        {{"name", "prepared.h5"},
                         {"path", stem + ".h5"},
                         {"sha256", base::Sha256Hex("h5")},
                         {"bytes", 2}}});
  }

  json Finish(const json& job, const json& files, int* status) {
    return Post(
        "/api/workers/finish",
        {{"job", job["id"]}, {"lease", job["lease"]}, {"outcome", "done"}, {"files", files}},
        status);
  }

  std::string JobState(const json& job) {
    auto r = client_->Get("/api/jobs/" + std::to_string(job["id"].get<std::int64_t>()));
    return r.ok() ? r->json.value("state", "") : "";
  }

  gs::testing::TempDir dir_{"gs-hostile-worker"};
  int port_ = 0;
  std::unique_ptr<gs::testing::Process> serve_;
  std::unique_ptr<api::ApiClient> client_;
};

TEST_F(HostileWorker, ALinkToAFileOutsideIsNeverOpenedNorDescribed) {
  const json job = ClaimPrep();
  const std::string outside = dir_.File("passwd");
  const std::string secret = "root:x:0:0:root:/root:/bin/bash\n";
  std::ofstream(outside) << secret;
  json files = PrepFiles(job, "guess");
  fs::create_symlink(outside, Data() + "/" + files[0]["path"].get<std::string>());
  int status = 0;
  json reply = Finish(job, files, &status);
  EXPECT_EQ(status, 422) << reply.dump();
  const std::string error = reply.value("error", "");
  EXPECT_NE(error.find("symbolic link"), std::string::npos) << error;
  EXPECT_EQ(error.find(base::Sha256Hex(secret)), std::string::npos) << error;
  EXPECT_EQ(error.find(outside), std::string::npos) << error;
  EXPECT_EQ(JobState(job), "running");
}

TEST_F(HostileWorker, AFifoAndALinkToDevZeroHoldNoHandlerAndTheDaemonAnswersMeanwhile) {
  const json job = ClaimPrep();
  json files = PrepFiles(job, "x");
  const std::string state = Data() + "/" + files[0]["path"].get<std::string>();
  ASSERT_EQ(mkfifo(state.c_str(), 0600), 0);
  // Eight reports at once, as many as the server has handler threads: a FIFO opened to be read
  // would hold each of them for good, and the health route behind them.
  std::vector<std::thread> reports;
  std::vector<int> statuses(8, 0);
  for (int i = 0; i < 8; ++i) {
    reports.emplace_back([&, i] {
      api::ApiClient c(Url(), kToken);
      json body = {{"worker", kWorker},
                   {"job", job["id"]},
                   {"lease", job["lease"]},
                   {"outcome", "done"},
                   {"files", files}};
      auto r = c.Post("/api/workers/finish", body.dump());
      statuses[static_cast<std::size_t>(i)] = r.ok() ? r->status : 0;
    });
  }
  for (auto& t : reports) t.join();
  for (int s : statuses) EXPECT_EQ(s, 422);
  const auto t0 = Clock::now();
  EXPECT_TRUE(Healthy());
  EXPECT_LT(std::chrono::duration<double>(Clock::now() - t0).count(), 1.0);
  fs::remove(state);
  fs::create_symlink("/dev/zero", state);
  int status = 0;
  const auto t1 = Clock::now();
  json reply = Finish(job, files, &status);
  EXPECT_EQ(status, 422) << reply.dump();
  EXPECT_LT(std::chrono::duration<double>(Clock::now() - t1).count(), 5.0) << "/dev/zero was read";
  EXPECT_EQ(JobState(job), "running");
}

TEST_F(HostileWorker, WithoutItsLeaseTheWorkerIdIsNoCredential) {
  const json job = ClaimPrep();
  auto view = client_->Get("/api/jobs/" + std::to_string(job["id"].get<std::int64_t>()));
  ASSERT_TRUE(view.ok());
  EXPECT_EQ(view->body.find(job["lease"].get<std::string>()), std::string::npos);
  json forged = job;
  forged["lease"] = std::string(32, 'a');
  int status = 0;
  Post("/api/workers/finish",
       {{"job", job["id"]}, {"lease", forged["lease"]}, {"outcome", "failed"}, {"reason", "x"}},
       &status);
  EXPECT_EQ(status, 409);
  Post("/api/workers/finish", {{"job", job["id"]}, {"outcome", "failed"}, {"reason", "x"}},
       &status);
  EXPECT_EQ(status, 422);
  EXPECT_EQ(JobState(job), "running");
  // The real holder finishes.
  const std::string text = "state";
  json files = PrepFiles(job, text);
  std::ofstream(Data() + "/" + files[0]["path"].get<std::string>()) << text;
  json reply = Finish(job, files, &status);
  EXPECT_EQ(status, 200) << reply.dump();
  EXPECT_EQ(JobState(job), "done");
}

// A fake daemon hands `grainsweep worker` claims whose keys would be paths outside --data.
TEST(HostileDaemon, TheWorkerRefusesAClaimWhoseKeyIsNoKeyAndWritesNothing) {
  gs::testing::TempDir dir("gs-hostile-daemon");
  for (const std::string& key : {std::string("../../escaped"), dir.File("absolute")}) {
    http::Router router;
    int claims = 0;
    router.Add("POST", "/api/workers/claim", [&](const http::Request&) {
      ++claims;
      json job = {{"id", 7},       {"kind", "shear"},     {"key", key},
                  {"attempts", 1}, {"params_json", "{}"}, {"lease", std::string(32, 'b')}};
      return http::Response{200, "application/json", json{{"job", job}}.dump(), {}};
    });
    http::ServerOptions so;
    so.port = 0;
    http::Server server(std::move(router), so);
    ASSERT_TRUE(server.Start().ok());
    const std::string data = dir.File("data");
    fs::create_directories(data);
    gs::testing::Process worker(
        {GRAINSWEEP_BIN, "worker", "--server", "http://127.0.0.1:" + std::to_string(server.port()),
         "--data", data, "--idle-exit", "1", "--retry-for", "1"},
        {}, dir.File("worker.out"), dir.File("worker.err"));
    const int exit = worker.WaitOrKill(30);
    server.Stop();
    EXPECT_EQ(exit, 2) << worker.Stderr();
    EXPECT_NE(worker.Stderr().find("not 64 hex digits"), std::string::npos) << worker.Stderr();
    EXPECT_EQ(claims, 1);
    EXPECT_FALSE(fs::exists(dir.File("escaped")));
    EXPECT_FALSE(fs::exists(dir.File("absolute")));
    EXPECT_TRUE(fs::is_empty(data)) << "nothing written under --data either";
  }
}

}  // namespace
}  // namespace gs::e2e
