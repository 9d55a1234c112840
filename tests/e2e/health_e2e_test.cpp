// A real `grainsweep serve` (the real engine) whose data directory, or whose database, is on a
// 1 MiB tmpfs: GET /api/health says "degraded" with the reason, /metrics counts it, and
// `status --server` prints it first. The tmpfs is mounted in a private mount namespace
// (`unshare -m`, root as CI runs) by the shell that starts serve, so it goes with that shell's
// process group however the test ends; where mounting is not allowed the tests skip.
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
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
using gs::testing::WriteFile;

struct TempDir : gs::testing::TempDir {
  TempDir() : gs::testing::TempDir("gs-health") {}
};

constexpr int kNoMount = 97;  // the script's exit status when the tmpfs cannot be mounted

// Polls `probe` until it is true or `seconds` pass.
bool Eventually(const std::function<bool()>& probe, double seconds) {
  const auto until = Clock::now() + std::chrono::duration<double>(seconds);
  while (Clock::now() < until) {
    if (probe()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return probe();
}

// `grainsweep serve` in a private mount namespace where `tmpfs_dir` is a 1 MiB tmpfs. Once the
// test creates <dir>/fill-now, the shell fills the tmpfs to the last byte (after serve's own
// check that its data directory is writable) and creates <dir>/filled.
class ServeOnTmpfs {
 public:
  ServeOnTmpfs(const TempDir& dir, const std::string& tmpfs_dir, const std::string& db,
               const std::string& data, int workers)
      : dir_(dir), port_(FreePort()) {
    fs::create_directories(tmpfs_dir);
    const std::string script =
        "mount -t tmpfs -o size=1m tmpfs '" + tmpfs_dir + "' || exit " + std::to_string(kNoMount) +
        "\n'" + GRAINSWEEP_BIN + "' serve --db '" + db + "' --data '" + data + "' --workers " +
        std::to_string(workers) + " --port " + std::to_string(port_) + " &\nwhile [ ! -e '" +
        dir.File("fill-now") + "' ]; do sleep 0.05; done\n" + "dd if=/dev/zero of='" + tmpfs_dir +
        "/fill' bs=4k 2>/dev/null\ntouch '" + dir.File("filled") + "'\nwait\n";
    WriteFile(dir.File("serve.sh"), script);
    const std::string unshare = fs::exists("/usr/bin/unshare") ? "/usr/bin/unshare" : "";
    if (unshare.empty() || geteuid() != 0) {
      skip_ = "needs root and unshare to mount a tmpfs";
      return;
    }
    process_ = std::make_unique<gs::testing::Process>(
        std::vector<std::string>{unshare, "-m", "/bin/sh", dir.File("serve.sh")},
        std::vector<std::string>{}, dir.File("serve.out"), dir.File("serve.err"));
    const bool up = Eventually(
        [&] {
          int status = 0;
          if (process_->WaitFor(0, status)) {
            if (status == kNoMount) skip_ = "mount -t tmpfs refused: " + process_->Stderr();
            return true;
          }
          auto r = api::ApiClient(Url()).Get("/api/health");
          return r.ok() && r->status == 200;
        },
        20);
    if (!up) ADD_FAILURE() << "serve did not come up: " << process_->Stderr();
  }

  const std::string& skip() const { return skip_; }
  std::string Url() const { return "http://127.0.0.1:" + std::to_string(port_); }
  std::string Stderr() const { return process_ ? process_->Stderr() : ""; }
  json Health() {
    auto r = api::ApiClient(Url()).Get("/api/health");
    EXPECT_TRUE(r.ok() && r->status == 200) << (r.ok() ? r->body : r.status().ToString());
    return r.ok() ? r->json : json();
  }
  std::string Metrics() {
    auto r = api::ApiClient(Url()).Get("/metrics");
    return r.ok() ? r->body : "";
  }
  bool Fill() {
    WriteFile(dir_.File("fill-now"), "");
    return Eventually([&] { return fs::exists(dir_.File("filled")); }, 20);
  }

 private:
  const TempDir& dir_;
  int port_;
  std::string skip_;
  std::unique_ptr<gs::testing::Process> process_;  // killed, with its namespace, at the end
};

std::string Reason(const json& health) {
  return health["problems"].size() == 1 ? health["problems"][0].value("reason", "") : "";
}

// `grainsweep status --server URL`'s output.
std::string StatusOutput(const TempDir& dir, const std::string& url,
                         const std::vector<std::string>& extra = {}) {
  std::vector<std::string> args = {GRAINSWEEP_BIN, "status", "--server", url};
  args.insert(args.end(), extra.begin(), extra.end());
  gs::testing::Process status(args, {}, dir.File("status.out"), dir.File("status.err"));
  EXPECT_EQ(status.Wait(), 0) << status.Stderr();
  const std::string out = status.Stdout();
  fs::remove(dir.File("status.out"));
  return out;
}

const char* kTinySpec = R"({"name": "tiny", "grid": {"pressure_hat": [1e-3], "gamma0_eff": [1e-4],
    "omega_hat_over_2pi": [1e-3], "mu": [1.0]}, "system": {"N": 64, "seeds": [1]}})";

TEST(HealthE2E, ADataDirectoryOnAFullFileSystemIsDegradedNamingTheAttemptsThatFailed) {
  TempDir dir;
  const std::string data = dir.File("data");
  ServeOnTmpfs serve(dir, data, dir.File("db"), data, 1);
  if (!serve.skip().empty()) GTEST_SKIP() << serve.skip();
  // 1 MiB is below the floor (64 MiB) from the start.
  json health = serve.Health();
  EXPECT_EQ(health["status"], "degraded") << health.dump();
  EXPECT_EQ(Reason(health).rfind("the data directory " + data +
                                     " is nearly full: its file system has 1.0 MiB free, below "
                                     "the floor of 64.0 MiB",
                                 0),
            0u)
      << health.dump();
  const double since = health["problems"][0]["since"];
  ASSERT_TRUE(serve.Fill());
  auto submitted = api::ApiClient(serve.Url()).Post("/api/campaigns", kTinySpec);
  ASSERT_TRUE(submitted.ok() && submitted->status == 201) << submitted->body;
  // The preparation's three attempts fail writing its state: No space left on device.
  ASSERT_TRUE(Eventually(
      [&] {
        health = serve.Health();
        return Reason(health).find("3 job attempts failed writing there") != std::string::npos;
      },
      120))
      << health.dump() << serve.Stderr();
  const std::string reason = Reason(health);
  EXPECT_EQ(reason.rfind("the data directory " + data + " is full: 3 job attempts failed", 0), 0u)
      << reason;
  EXPECT_NE(reason.find("No space left on device)"), std::string::npos) << reason;
  EXPECT_NE(reason.find("its file system has 0.0 MiB free"), std::string::npos) << reason;
  EXPECT_EQ(health["problems"][0]["what"], "data_disk");
  EXPECT_EQ(health["problems"][0]["since"], since) << "the problem began when first seen";
  const std::string metrics = serve.Metrics();
  for (const char* line :
       {"\ngrainsweep_health_degraded 1\n", "\ngrainsweep_problem{what=\"data_disk\"} 1\n",
        "\ngrainsweep_problem{what=\"database\"} 0\n", "\ngrainsweep_data_disk_free_bytes 0\n",
        "\ngrainsweep_jobs_failed_resource_exhausted_total 3\n",
        "\ngrainsweep_jobs_failed_no_space_total 3\n"}) {
    EXPECT_NE(metrics.find(line), std::string::npos) << line << metrics;
  }
  const std::string status = StatusOutput(dir, serve.Url());
  EXPECT_EQ(status.rfind("degraded: " + reason + "\n", 0), 0u) << status;
  const json as_json = json::parse(StatusOutput(dir, serve.Url(), {"--json"}), nullptr, false);
  EXPECT_EQ(as_json["health"]["status"], "degraded") << as_json.dump();
  EXPECT_EQ(as_json["health"]["problems"][0]["what"], "data_disk");
}

TEST(HealthE2E, ADatabaseOnAFullFileSystemRefusesSubmissionsWith503AndHealthSaysWhy) {
  TempDir dir;
  const std::string db_dir = dir.File("dbfs");
  ServeOnTmpfs serve(dir, db_dir, db_dir + "/db", dir.File("data"), 0);
  if (!serve.skip().empty()) GTEST_SKIP() << serve.skip();
  ASSERT_TRUE(serve.Fill());
  const std::string big = R"({"name": "big", "grid": {"pressure_hat": [1e-3, 2e-3, 3e-3, 4e-3],
      "gamma0_eff": {"logspace": {"from": 1e-6, "to": 1, "num": 500}},
      "omega_hat_over_2pi": [1e-3], "mu": [1.0]}, "system": {"N": 64, "seeds": [1]}})";
  auto refused = api::ApiClient(serve.Url()).Post("/api/campaigns", big);
  ASSERT_TRUE(refused.ok());
  EXPECT_EQ(refused->status, 503) << refused->body;
  EXPECT_NE(refused->body.find("database or disk is full"), std::string::npos) << refused->body;
  const json health = serve.Health();
  EXPECT_EQ(health["status"], "degraded") << health.dump();
  ASSERT_EQ(health["problems"].size(), 1u) << health.dump();
  EXPECT_EQ(health["problems"][0]["what"], "database");
  const std::string reason = Reason(health);
  EXPECT_EQ(reason.rfind("the database " + db_dir + "/db is full: a write ", 0), 0u) << reason;
  EXPECT_NE(reason.find("ago found no room (database or disk is full"), std::string::npos)
      << reason;
  EXPECT_NE(reason.find("submissions and job updates fail until there is room"), std::string::npos);
  const std::string metrics = serve.Metrics();
  EXPECT_NE(metrics.find("\ngrainsweep_problem{what=\"database\"} 1\n"), std::string::npos)
      << metrics;
  EXPECT_NE(metrics.find("\ngrainsweep_store_write_failures_total{reason=\"full\"} 1\n"),
            std::string::npos)
      << metrics;
  EXPECT_EQ(StatusOutput(dir, serve.Url()).rfind("degraded: the database " + db_dir, 0), 0u);
}

}  // namespace
}  // namespace gs::e2e
