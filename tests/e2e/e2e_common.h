// What the end-to-end suites share: the grainsweep and grainsweep-fake processes, a server on
// a free port, polling the API, and reading the database directly.
#pragma once

#include <gtest/gtest.h>
#include <signal.h>
#include <sqlite3.h>

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "api/client.h"
#include "common/process.h"
#include "common/sql_text.h"
#include "common/temp_dir.h"

#if !defined(GRAINSWEEP_BIN) || !defined(GRAINSWEEP_FAKE_BIN)
#error "GRAINSWEEP_BIN and GRAINSWEEP_FAKE_BIN must name grainsweep and grainsweep-fake"
#endif

namespace gs::e2e {

namespace fs = std::filesystem;
using nlohmann::json;
using Clock = std::chrono::steady_clock;
using gs::testing::FreePort;
using gs::testing::ReadFile;
using gs::testing::WriteFile;

// The grainsweep binary (or grainsweep-fake, with `fake`) run with `args`.
struct Grainsweep : gs::testing::Process {
  Grainsweep(std::vector<std::string> args, const std::vector<std::string>& env, std::string out,
             std::string err, bool fake = false)
      : gs::testing::Process(WithProgram(std::move(args), fake), env, std::move(out),
                             std::move(err)) {}
  static std::vector<std::string> WithProgram(std::vector<std::string> args, bool fake) {
    args.insert(args.begin(), fake ? GRAINSWEEP_FAKE_BIN : GRAINSWEEP_BIN);
    return args;
  }
};
// grainsweep-fake with a fake job time of `ms`.
struct FakeGrainsweep : Grainsweep {
  FakeGrainsweep(std::vector<std::string> args, int ms, std::string out, std::string err)
      : Grainsweep(std::move(args), {"GRAINSWEEP_FAKE_RUNNER_MS=" + std::to_string(ms)},
                   std::move(out), std::move(err), true) {}
};

// A temp dir named gs-e2e-XXXXXX.
struct TempDir : gs::testing::TempDir {
  TempDir() : gs::testing::TempDir("gs-e2e") {}
};

inline std::string SpecText(const std::string& name, int amplitudes = 6,
                            const std::string& pressures = "[1e-3, 2e-3]") {
  return R"({"name": ")" + name + R"(", "grid": {"pressure_hat": )" + pressures +
         R"(, "gamma0_eff": {"logspace": {"from": 1e-5, "to": 1e-1, "num": )" +
         std::to_string(amplitudes) +
         R"(}}, "omega_hat_over_2pi": [1e-3], "mu": [1.0]}, "system": {"N": 64, "seeds": [1]},
            "protocol": {"cycles_discard": 1, "cycles_average": 1}})";
}

// How a test's server runs: grainsweep-fake with fake jobs of fake_ms, or (engine) the shipped
// grainsweep; extra arguments after the usual ones.
struct ServeConfig {
  int workers = 2;
  int fake_ms = 300;
  std::string token_file;
  bool engine = false;
  std::vector<std::string> extra;
};

// A `grainsweep serve` (by default grainsweep-fake, the fake runner) on a free port.
class Server {
 public:
  Server(const TempDir& dir, int workers = 2, int fake_ms = 300, std::string token_file = {})
      : Server(dir, ServeConfig{workers, fake_ms, std::move(token_file), false, {}}) {}
  Server(const TempDir& dir, ServeConfig config)
      : dir_(dir),
        workers_(config.workers),
        fake_ms_(config.fake_ms),
        token_file_(std::move(config.token_file)),
        engine_(config.engine),
        extra_(std::move(config.extra)) {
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
    args.insert(args.end(), extra_.begin(), extra_.end());
    if (engine_) {
      process_ = std::make_unique<Grainsweep>(args, std::vector<std::string>{},
                                              dir_.File("serve.out"), dir_.File("serve.err"));
    } else {
      process_ = std::make_unique<FakeGrainsweep>(args, fake_ms_, dir_.File("serve.out"),
                                                  dir_.File("serve.err"));
    }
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
  bool running() {
    int status = 0;
    return !process_->WaitFor(0, status);
  }

 private:
  const TempDir& dir_;
  int workers_, fake_ms_;
  std::string token_file_;
  bool engine_ = false;
  std::vector<std::string> extra_;
  int port_ = 0;
  std::unique_ptr<Grainsweep> process_;
};

inline json GetJson(api::ApiClient& c, const std::string& path) {
  auto r = c.Get(path);
  EXPECT_TRUE(r.ok()) << r.status().ToString();
  if (!r.ok()) return nullptr;
  EXPECT_EQ(r->status, 200) << path << ": " << r->body;
  return r->json;
}

// Polls the campaign until `done(summary)` or the timeout; returns the last summary.
template <class F>
inline json WaitCampaign(api::ApiClient& c, std::int64_t id, F&& done, double timeout_s = 60) {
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

inline bool Finished(const json& s) {
  return s["jobs"]["pending"] == 0 && s["jobs"]["running"] == 0;
}

// key -> result JSON text of every result of the campaign.
inline std::map<std::string, std::string> Results(api::ApiClient& c, std::int64_t id) {
  std::map<std::string, std::string> out;
  json r = GetJson(c, "/api/campaigns/" + std::to_string(id) + "/results");
  for (const auto& row : r["results"]) out[row["key"]] = row["result"].dump();
  return out;
}

inline std::int64_t SubmitOk(api::ApiClient& c, const std::string& spec) {
  auto r = c.Post("/api/campaigns", spec);
  EXPECT_TRUE(r.ok()) << r.status().ToString();
  if (!r.ok()) return 0;
  EXPECT_EQ(r->status, 201) << r->body;
  return r->json.value("id", 0LL);
}

// What a finished campaign left: results by key, fits by group, result.json bytes by key.
struct Outcome {
  std::map<std::string, std::string> results, fits, files;
};

inline Outcome OutcomeOf(const std::string& db, const std::string& data) {
  Outcome o;
  std::istringstream rows(Sql(db,
                              "SELECT j.key || ' ' || r.result_json FROM results r JOIN jobs j "
                              "ON j.id = r.job_id ORDER BY j.key"));
  for (std::string line; std::getline(rows, line);) {
    const std::string key = line.substr(0, line.find(' '));
    o.results[key] = line.substr(line.find(' ') + 1);
    o.files[key] = ReadFile(data + "/jobs/" + key + "/result.json");
  }
  std::istringstream fits(Sql(db,
                              "SELECT group_key || ' ' || status || ' ' || fit_json "
                              "FROM fits ORDER BY group_key"));
  for (std::string line; std::getline(fits, line);) {
    o.fits[line.substr(0, line.find(' '))] = line.substr(line.find(' ') + 1);
  }
  return o;
}

// `grainsweep run SPEC --workers 2` to the end in `dir` (db, data), uninterrupted.
inline Outcome Reference(const TempDir& dir, const std::string& spec, double* seconds = nullptr) {
  WriteFile(dir.File("spec.json"), spec);
  const auto t0 = Clock::now();
  Grainsweep run({"run", dir.File("spec.json"), "--db", dir.File("db"), "--data", dir.File("data"),
                  "--workers", "2"},
                 {}, dir.File("ref.out"), dir.File("ref.err"));
  int status = -1;
  EXPECT_TRUE(run.WaitFor(900, status));
  EXPECT_EQ(status, 0) << run.Stderr();
  if (seconds) *seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  return OutcomeOf(dir.File("db"), dir.File("data"));
}

}  // namespace gs::e2e
