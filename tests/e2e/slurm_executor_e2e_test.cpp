// The Slurm executor against a real single-node cluster (../shared/slurm/start-slurm.sh,
// started by scripts/test.sh): `grainsweep serve --executor slurm --workers 0` with the shipped
// binary and the real engine; the pilots are real Slurm jobs running `grainsweep worker`.
// Every campaign's results and fits are compared byte for byte with the same campaign run by
// `grainsweep run` on threads, uninterrupted. Each test prints what it measured.
#include <gtest/gtest.h>
#include <signal.h>

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "e2e/e2e_common.h"
#include "executor/slurm_executor.h"
#include "slurm/slurm.h"

namespace gs::e2e {
namespace {

using namespace std::chrono_literals;

double Seconds(Clock::time_point since) {
  return std::chrono::duration<double>(Clock::now() - since).count();
}

// 2 pressures x 14 amplitudes of 64 grains: 2 preparations and 28 shear jobs of a fraction of
// a second each.
const char* kManySpec = R"({"name": "slurm-many",
  "grid": {"pressure_hat": [1e-3, 4e-3],
           "gamma0_over_pressure": {"logspace": {"from": 0.01, "to": 100, "num": 14}},
           "omega_hat_over_2pi": [1e-3], "mu": [1.0]},
  "system": {"N": 64, "seeds": [1]}, "protocol": {"cycles_discard": 1, "cycles_average": 1}})";

// One preparation and two shear jobs long enough to be interrupted in the middle (a checkpoint
// every 0.2 s) after the test has looked at them, and to hear of a cancel from a heartbeat
// (every 2 s) well before they end: 24 averaged cycles, about 6-7 s a job on an idle 2-core
// machine. (At 8 cycles a job took 2-3 s with the faster engine, and on an idle machine it could
// finish before the test's scancel or its pilot's next heartbeat.)
const char* kLongSpec = R"({"name": "slurm-long",
  "grid": {"pressure_hat": [2e-3], "gamma0_eff": [1e-3, 4e-3],
           "omega_hat_over_2pi": [2e-4], "mu": [1.0]},
  "system": {"N": 128, "seeds": [1]}, "protocol": {"cycles_discard": 1, "cycles_average": 24}})";

// The outcome of `grainsweep run SPEC --workers 2`, once per spec for the whole suite.
const Outcome& ThreadsReference(const std::string& spec) {
  static std::map<std::string, Outcome> cache;
  static std::vector<std::unique_ptr<TempDir>> dirs;
  auto it = cache.find(spec);
  if (it != cache.end()) return it->second;
  dirs.push_back(std::make_unique<TempDir>());
  double seconds = 0;
  Outcome o = Reference(*dirs.back(), spec, &seconds);
  std::cout << "[ measured ] reference run on threads: " << seconds << " s\n";
  return cache[spec] = std::move(o);
}

class SlurmExecutor : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_NE(std::getenv("SLURM_CONF"), nullptr)
        << "no Slurm cluster: run eval \"$(../shared/slurm/start-slurm.sh)\" first "
           "(scripts/test.sh does)";
    port_ = FreePort();
    tag_ = executor::DaemonTag(dir_.File("db"));
  }
  void TearDown() override {
    if (serve_) {
      serve_->Signal(SIGTERM);
      serve_->WaitOrKill(30);
    }
    if (HasFailure() || std::getenv("GS_SHOW_SERVE_LOG") != nullptr) {
      std::cout << "---- serve's log\n" << ReadFile(dir_.File("serve.err")) << "---- events\n";
      if (fs::exists(Db())) {
        std::cout << Sql(Db(),
                         "SELECT printf('%.1f', at - (SELECT MIN(at) FROM events)) || ' ' || "
                         "COALESCE(job_id, '-') || ' ' || COALESCE(from_state, '-') || '>' || "
                         "to_state || ' ' || COALESCE(owner, '-') || ' ' || COALESCE(reason, '') "
                         "FROM events ORDER BY id")
                  << "\n----\n";
      }
    }
    // No pilot outlives its test.
    slurm::CommandSlurmClient client({});
    if (auto q = client.Queue(); q.ok()) {
      std::vector<std::string> mine;
      for (const auto& e : *q) {
        if (slurm::CampaignOfPilot(tag_, e.name)) mine.push_back(e.job_id);
      }
      if (!mine.empty()) (void)client.Cancel(mine);
    }
  }

  // serve with the suite's options; `overrides` replaces or adds "--flag value" pairs.
  void StartServe(const std::map<std::string, std::string>& overrides = {}) {
    std::map<std::string, std::string> flags = {{"--executor", "slurm"},
                                                {"--workers", "0"},
                                                {"--db", dir_.File("db")},
                                                {"--data", data_},
                                                {"--port", std::to_string(port_)},
                                                {"--checkpoint-seconds", "0.2"},
                                                {"--slurm-time", "10"},
                                                {"--slurm-max-jobs", "2"},
                                                {"--worker-idle-exit", "3"}};
    for (const auto& [k, v] : common_) flags[k] = v;
    for (const auto& [k, v] : overrides) flags[k] = v;
    std::vector<std::string> args = {"serve"};
    for (const auto& [k, v] : flags) {
      args.push_back(k);
      args.push_back(v);
    }
    // With fake_ms_, grainsweep-fake: its pilots run the fake runner too (sbatch passes the
    // environment on).
    std::vector<std::string> env = env_;
    if (fake_ms_ > 0) env.push_back("GRAINSWEEP_FAKE_RUNNER_MS=" + std::to_string(fake_ms_));
    serve_ = std::make_unique<Grainsweep>(args, env, dir_.File("serve.out"), dir_.File("serve.err"),
                                          fake_ms_ > 0);
    api::ApiClient client(Url());
    for (auto until = Clock::now() + 20s; Clock::now() < until; std::this_thread::sleep_for(50ms)) {
      auto r = client.Get("/api/health");
      if (r.ok() && r->status == 200) return;
      int status = 0;
      if (serve_->WaitFor(0, status)) break;
    }
    FAIL() << "serve did not come up: " << ReadFile(dir_.File("serve.err"));
  }
  std::string Url() const { return "http://127.0.0.1:" + std::to_string(port_); }

  // The running job of `campaign` once its progress passed `progress` and it has a checkpoint.
  json WaitRunningJob(api::ApiClient& c, std::int64_t campaign, double progress) {
    for (auto until = Clock::now() + 300s; Clock::now() < until;
         std::this_thread::sleep_for(50ms)) {
      auto r = c.Get("/api/campaigns/" + std::to_string(campaign) + "/jobs?state=running");
      if (!r.ok() || r->status != 200) continue;
      for (const json& j : r->json["jobs"]) {
        if (j["kind"] == "shear" && j["progress"].get<double>() > progress &&
            !j["checkpoint"].is_null() && j["slurm_job"].is_string()) {
          return j;
        }
      }
    }
    ADD_FAILURE() << "no shear job ran past " << progress;
    return nullptr;
  }

  std::string Db() const { return dir_.File("db"); }

  // kLongSpec submitted to a Slurm serve (with `overrides`) and one of its shear jobs running
  // past `progress`: the start of every interruption test.
  json StartLongCampaignAndWaitForAJob(api::ApiClient& c, std::int64_t& id, double progress,
                                       const std::map<std::string, std::string>& overrides = {}) {
    (void)ThreadsReference(kLongSpec);
    StartServe(overrides);
    if (HasFatalFailure()) return nullptr;
    id = SubmitOk(c, kLongSpec);
    return WaitRunningJob(c, id, progress);
  }
  // The campaign finishes with all three jobs done, as the threads did them.
  void ExpectLongCampaignLikeReference(api::ApiClient& c, std::int64_t id) {
    json s = WaitCampaign(c, id, Finished, 600);
    EXPECT_EQ(s["jobs"]["done"], 3);
    ExpectLikeReference(kLongSpec);
  }

  void ExpectLikeReference(const std::string& spec) {
    const Outcome& ref = ThreadsReference(spec);
    // The final fit is stored just after the group's last job is recorded done.
    Outcome got = OutcomeOf(Db(), data_);
    for (auto until = Clock::now() + 60s; got.fits != ref.fits && Clock::now() < until;
         std::this_thread::sleep_for(100ms)) {
      got = OutcomeOf(Db(), data_);
    }
    EXPECT_EQ(Sql(Db(), "PRAGMA integrity_check"), "ok");
    EXPECT_EQ(got.results, ref.results) << "results byte-identical to the thread executor's";
    EXPECT_EQ(got.files, ref.files) << "result.json byte-identical";
    EXPECT_EQ(got.fits, ref.fits) << "fits identical";
    EXPECT_FALSE(ref.fits.empty());
    EXPECT_EQ(Sql(Db(),
                  "SELECT job_id FROM events WHERE to_state = 'done' GROUP BY job_id "
                  "HAVING COUNT(*) > 1"),
              "")
        << "no job done twice";
    // The event log says which worker finished what: a Slurm pilot, for every job.
    EXPECT_EQ(Sql(Db(),
                  "SELECT COUNT(*) FROM events WHERE to_state = 'done' AND job_id IS NOT NULL "
                  "AND (owner IS NULL OR owner NOT LIKE 'slurm:%')"),
              "0");
  }

  TempDir dir_;
  std::string data_ = dir_.File("data");  // serve's --data
  int port_ = 0;
  std::string tag_;
  std::map<std::string, std::string> common_;  // options of every StartServe of a test
  int fake_ms_ = 0;               // > 0: grainsweep-fake with jobs of this many milliseconds
  std::vector<std::string> env_;  // NAME=value for every StartServe of a test
  std::unique_ptr<Grainsweep> serve_;
};

// 1. A campaign of 30 small real-engine jobs through Slurm: the same bits as on threads, in a
//    handful of pilots rather than one Slurm job per grainsweep job. The data directory is named
//    as a shell glob that matches a sibling (`d[0-9A]` beside `dA`): the pilots, run from their
//    batch script with the --slurm-setup lines before the worker, use it as named.
TEST_F(SlurmExecutor, ACampaignThroughPilotsGivesTheThreadExecutorsBits) {
  (void)ThreadsReference(kManySpec);
  data_ = dir_.File("d[0-9A]");
  fs::create_directories(dir_.File("dA/jobs"));
  WriteFile(dir_.File("setup.sh"), "echo \"setup ran in $SLURM_JOB_ID\"\n");
  ASSERT_NO_FATAL_FAILURE(StartServe({{"--slurm-setup", dir_.File("setup.sh")}}));
  api::ApiClient c(Url());
  const auto t0 = Clock::now();
  const std::int64_t id = SubmitOk(c, kManySpec);
  json s = WaitCampaign(c, id, Finished, 600);
  EXPECT_EQ(s["jobs"]["done"], 30);
  std::cout << "[ measured ] 30 jobs through Slurm pilots: " << Seconds(t0) << " s\n";
  ExpectLikeReference(kManySpec);
  const std::string pilots = Sql(Db(),
                                 "SELECT COUNT(DISTINCT substr(owner, 1, instr(substr(owner, 7), "
                                 "':') + 5)) FROM events WHERE to_state = 'done'");
  std::cout << "[ measured ] distinct pilots that finished jobs: " << pilots << "\n";
  EXPECT_LE(std::stoi(pilots), 10) << "pilots claim job after job";
  EXPECT_NE(ReadFile(dir_.File("serve.err")).find("submitted"), std::string::npos);
  EXPECT_TRUE(fs::is_empty(dir_.File("dA/jobs"))) << "nothing went to the glob's match";
  // The batch script: where the health route says, beside the pilots' output, mode 0700.
  const json executor = c.Get("/api/health")->json["executor"];
  ASSERT_TRUE(executor["pilot_script"].is_string()) << executor.dump();
  const std::string script = executor["pilot_script"];
  EXPECT_EQ(script, data_ + "/slurm-logs/" + slurm::PilotName(tag_, id) + ".sh");
  EXPECT_EQ(fs::status(script).permissions(), fs::perms::owner_all);
  const std::string text = ReadFile(script);
  std::cout << "[ measured ] pilot script:\n" << text;
  EXPECT_EQ(text.rfind("#!/bin/bash\n", 0), 0u) << text;
  EXPECT_NE(text.find("echo \"setup ran in $SLURM_JOB_ID\"\nexec "), std::string::npos) << text;
  EXPECT_NE(text.find(" --data " + slurm::ShellQuote(data_) + " "), std::string::npos) << text;
  int outputs = 0;
  for (const auto& e : fs::directory_iterator(data_ + "/slurm-logs")) {
    if (e.path().extension() != ".out") continue;
    ++outputs;
    EXPECT_NE(ReadFile(e.path().string()).find("setup ran in "), std::string::npos)
        << e.path().string();
  }
  EXPECT_GE(outputs, 1);
}

// 1b. Pilots of 2 worker loops (--slurm-cpus-per-pilot 2): the same bits as on threads, no more
//     pilots than the jobs need (jobs / 2, within --slurm-max-jobs; those still pending when the
//     work shrinks are cancelled), and every pilot that ran, its queue empty, exits 0 and ends
//     COMPLETED (Slurm's job completion log says so: the cluster has no accounting).
TEST_F(SlurmExecutor, PilotsOfTwoLoopsGiveTheSameBitsAndEndCompleted) {
  (void)ThreadsReference(kManySpec);
  ASSERT_NO_FATAL_FAILURE(StartServe({{"--slurm-cpus-per-pilot", "2"}, {"--slurm-max-jobs", "8"}}));
  api::ApiClient c(Url());
  const auto t0 = Clock::now();
  const std::int64_t id = SubmitOk(c, kManySpec);
  json s = WaitCampaign(c, id, Finished, 600);
  EXPECT_EQ(s["jobs"]["done"], 30);
  std::cout << "[ measured ] 30 jobs through pilots of 2 loops: " << Seconds(t0) << " s\n";
  ExpectLikeReference(kManySpec);
  const json executor = c.Get("/api/health")->json["executor"];
  std::cout << "[ measured ] executor: " << executor.dump() << "\n";
  EXPECT_LE(executor["submitted"].get<int>(), 8);
  const std::string script = ReadFile(executor["pilot_script"].get<std::string>());
  EXPECT_NE(script.find(" --loops 2"), std::string::npos) << script;
  // The pilots leave the queue by themselves, --worker-idle-exit after the last job.
  slurm::CommandSlurmClient client({});
  int left = -1;
  for (auto until = Clock::now() + 60s; Clock::now() < until && left != 0;
       std::this_thread::sleep_for(200ms)) {
    auto q = client.Queue();
    if (!q.ok()) continue;
    left = 0;
    for (const auto& e : *q) left += slurm::CampaignOfPilot(tag_, e.name).has_value();
  }
  EXPECT_EQ(left, 0);
  const std::string completions =
      ReadFile(std::string(std::getenv("SLURM_TEST_DIR") ? std::getenv("SLURM_TEST_DIR") : "") +
               "/log/jobcomp.txt");
  int completed = 0, other = 0;
  std::istringstream lines(completions);
  for (std::string line; std::getline(lines, line);) {
    if (line.find("Name=" + slurm::PilotName(tag_, id) + " ") == std::string::npos) continue;
    if (line.find("NodeList=(null)") != std::string::npos) continue;  // cancelled before it ran
    (line.find("JobState=COMPLETED ") != std::string::npos ? completed : other)++;
  }
  std::cout << "[ measured ] pilots COMPLETED: " << completed << ", other: " << other << "\n";
  EXPECT_GE(completed, 1);
  EXPECT_EQ(other, 0) << "a pilot that ran, its queue empty, exits 0: not cancelled";
}

// 1d. A pilot that Slurm runs but that never calls in (here a worker command that only sleeps,
//     as a node that cannot launch the worker would leave it) is a launch failure after
//     --slurm-call-in-bound: scancelled, reported, and replaced by a fresh pilot.
TEST_F(SlurmExecutor, APilotThatNeverCallsInIsCancelledAndReplaced) {
  WriteFile(dir_.File("silent-worker.sh"), "#!/bin/sh\nexec sleep 600\n");
  fs::permissions(dir_.File("silent-worker.sh"), fs::perms::owner_all);
  ASSERT_NO_FATAL_FAILURE(StartServe({{"--worker-command", dir_.File("silent-worker.sh")},
                                      {"--slurm-call-in-bound", "5"},
                                      {"--slurm-max-jobs", "1"}}));
  api::ApiClient c(Url());
  (void)SubmitOk(c, kLongSpec);
  const auto t0 = Clock::now();
  bool seen_silent = false;
  json executor;
  for (auto until = Clock::now() + 90s; Clock::now() < until; std::this_thread::sleep_for(100ms)) {
    auto r = c.Get("/api/health");
    if (!r.ok() || r->status != 200) continue;
    executor = r->json["executor"];
    seen_silent = seen_silent || executor["pilot_states"].contains("running/never_called_in");
    if (executor["launch_failures"].get<int>() >= 1 && executor["submitted"].get<int>() >= 2) break;
  }
  std::cout << "[ measured ] launch failure detected and replaced after " << Seconds(t0)
            << " s: " << executor.dump() << "\n";
  EXPECT_TRUE(seen_silent) << "the health route showed the pilot running, never called in";
  EXPECT_GE(executor["launch_failures"].get<int>(), 1);
  EXPECT_GE(executor["submitted"].get<int>(), 2);
  EXPECT_EQ(executor["cancelled"].get<int>(), executor["launch_failures"].get<int>());
  const std::string log = ReadFile(dir_.File("serve.err"));
  EXPECT_NE(log.find("launch failure"), std::string::npos) << log;
  auto metrics = c.Get("/metrics");
  ASSERT_TRUE(metrics.ok());
  EXPECT_NE(metrics->body.find("grainsweep_slurm_launch_failures_total "), std::string::npos);
}

// 1c. Options Slurm refuses: serve refuses to start, exit 2, naming the flag and Slurm's words.
TEST_F(SlurmExecutor, APartitionSlurmRefusesStopsServeAtStart) {
  Grainsweep serve(
      {"serve", "--executor", "slurm", "--workers", "0", "--db", dir_.File("db"), "--data", data_,
       "--port", std::to_string(port_), "--slurm-partition", "nosuchpartition"},
      env_, dir_.File("bad.out"), dir_.File("bad.err"));
  EXPECT_EQ(serve.WaitOrKill(60), 2);
  const std::string err = ReadFile(dir_.File("bad.err"));
  EXPECT_NE(err.find("--slurm-partition"), std::string::npos) << err;
  EXPECT_NE(err.find("invalid partition"), std::string::npos) << err;
}

// 2. scancel of a pilot in the middle of a job: the job goes back to pending at once and
//    resumes from its checkpoint in another pilot, with the same bits.
TEST_F(SlurmExecutor, AScancelledPilotsJobResumesFromItsCheckpointElsewhere) {
  api::ApiClient c(Url());
  std::int64_t id = 0;
  json job = StartLongCampaignAndWaitForAJob(c, id, 0.3);
  ASSERT_TRUE(job.is_object());
  const std::string pilot = job["slurm_job"];
  EXPECT_FALSE(job["node"].get<std::string>().empty());
  // The CLI shows where the job runs.
  Grainsweep status({"status", "1", "--server", Url()}, {}, dir_.File("status.out"),
                    dir_.File("status.err"));
  EXPECT_EQ(status.WaitOrKill(30), 0) << status.Stderr();
  EXPECT_NE(status.Stdout().find("in Slurm job " + pilot + " on " + job["node"].get<std::string>()),
            std::string::npos)
      << status.Stdout();
  // The health route and the status line say how the pilots stand.
  auto health = c.Get("/api/health");
  ASSERT_TRUE(health.ok());
  const json executor = health->json["executor"];
  std::cout << "[ measured ] executor while the job runs: " << executor.dump() << "\n";
  EXPECT_EQ(executor["kind"], "slurm");
  EXPECT_EQ(executor["queue_known"], true);
  EXPECT_GE(executor["pilots"]["running"].get<int>(), 1);
  EXPECT_GE(executor["submitted"].get<int>(), 1);
  EXPECT_TRUE(executor["last_error"].is_null());
  EXPECT_NE(status.Stdout().find(" pilot(s) running, "), std::string::npos) << status.Stdout();
  slurm::CommandSlurmClient client({});
  ASSERT_TRUE(client.Cancel({pilot}).ok());
  json s = WaitCampaign(c, id, Finished, 600);
  EXPECT_EQ(s["jobs"]["done"], 3);
  const std::string jid = std::to_string(job["id"].get<std::int64_t>());
  const std::string back =
      Sql(Db(), "SELECT reason FROM events WHERE job_id = " + jid +
                    " AND from_state = 'running' AND to_state = 'pending' ORDER BY id LIMIT 1");
  std::cout << "[ measured ] given back: " << back << "\n";
  EXPECT_FALSE(back.empty());
  EXPECT_NE(Sql(Db(), "SELECT COUNT(*) FROM events WHERE job_id = " + jid +
                          " AND to_state = 'notice' AND reason LIKE '%checkpoint%'"),
            "0")
      << "resumed from its checkpoint";
  ExpectLikeReference(kLongSpec);
}

// 2b. A pilot killed without a word (kill -9 of its worker: what a node failure or the OOM
//     killer does): the daemon notices at its next squeue, not after the 180 s lease, and the
//     job continues from its checkpoint elsewhere.
TEST_F(SlurmExecutor, AJobOfAPilotThatDiedWithoutAWordIsGivenBackAtOnce) {
  api::ApiClient c(Url());
  std::int64_t id = 0;
  json job = StartLongCampaignAndWaitForAJob(c, id, 0.3);
  ASSERT_TRUE(job.is_object());
  // slurm:<job>:<node>:<pid>:<start>
  const std::string owner = job["lease_owner"];
  std::vector<std::string> parts;
  std::stringstream in(owner);
  for (std::string part; std::getline(in, part, ':');) parts.push_back(part);
  ASSERT_EQ(parts.size(), 5u) << owner;
  const auto t0 = Clock::now();
  ASSERT_EQ(::kill(std::stoi(parts[3]), SIGKILL), 0);
  const std::string jid = std::to_string(job["id"].get<std::int64_t>());
  std::string back;
  for (auto until = Clock::now() + 120s; back.empty() && Clock::now() < until;
       std::this_thread::sleep_for(100ms)) {
    back = Sql(Db(), "SELECT reason FROM events WHERE job_id = " + jid +
                         " AND from_state = 'running' AND to_state = 'pending' LIMIT 1");
  }
  std::cout << "[ measured ] given back " << Seconds(t0) << " s after the kill: " << back << "\n";
  EXPECT_NE(back.find("its Slurm job " + parts[1]), std::string::npos) << back;
  EXPECT_LT(Seconds(t0), 60) << "well before the lease would expire";
  EXPECT_GE(c.Get("/api/health")->json["executor"]["given_back"].get<int>(), 1);
  ExpectLongCampaignLikeReference(c, id);
}

// cancel of a campaign: its running jobs stop at a checkpoint, told by their heartbeat, and its
// pilots leave the queue (the pending ones scancelled, the running ones exiting by themselves). The
// jobs are the fake runner's, held running after their first step by a gate file nobody creates:
// the cancel always finds them running, however fast the machine.
TEST_F(SlurmExecutor, ACancelledCampaignsPilotsLeaveTheQueue) {
  fake_ms_ = 500;
  env_.push_back("GRAINSWEEP_FAKE_GATE=" + dir_.File("gate-never-opened"));
  ASSERT_NO_FATAL_FAILURE(StartServe({{"--slurm-max-jobs", "4"}}));
  api::ApiClient c(Url());
  const std::int64_t id = SubmitOk(c, kLongSpec);
  ASSERT_TRUE(WaitRunningJob(c, id, 0.1).is_object());
  auto r = c.Post("/api/campaigns/" + std::to_string(id) + "/cancel", "");
  ASSERT_TRUE(r.ok() && r->status == 200);
  const auto t0 = Clock::now();
  json s = WaitCampaign(c, id, Finished, 120);
  EXPECT_EQ(s["state"], "cancelled");
  slurm::CommandSlurmClient client({});
  int left = -1;
  for (auto until = Clock::now() + 60s; Clock::now() < until && left != 0;
       std::this_thread::sleep_for(200ms)) {
    auto q = client.Queue();
    if (!q.ok()) continue;
    left = 0;
    for (const auto& e : *q) {
      if (slurm::CampaignOfPilot(tag_, e.name) && slurm::PhaseOf(e.state) != slurm::Phase::kEnded &&
          e.state != "COMPLETING") {
        ++left;
      }
    }
  }
  std::cout << "[ measured ] campaign cancelled and its pilots gone after " << Seconds(t0)
            << " s\n";
  EXPECT_EQ(left, 0);
  EXPECT_NE(Sql(Db(),
                "SELECT COUNT(*) FROM events WHERE to_state = 'cancelled' AND owner LIKE "
                "'slurm:%' AND reason = 'cancelled at a checkpoint'"),
            "0")
      << "a running job stopped at a checkpoint when its pilot heard of the cancel";
}

// 3. scontrol requeue of a running pilot: its job is given back and continues elsewhere.
TEST_F(SlurmExecutor, ARequeuedPilotsJobContinuesElsewhere) {
  api::ApiClient c(Url());
  std::int64_t id = 0;
  json job = StartLongCampaignAndWaitForAJob(c, id, 0.3, {{"--slurm-max-jobs", "3"}});
  ASSERT_TRUE(job.is_object());
  const std::string pilot = job["slurm_job"];
  gs::testing::Process requeue({"/usr/bin/scontrol", "requeue", pilot}, {},
                               dir_.File("requeue.out"), dir_.File("requeue.err"));
  EXPECT_EQ(requeue.WaitOrKill(30), 0) << ReadFile(dir_.File("requeue.err"));
  ExpectLongCampaignLikeReference(c, id);
}

// 4. kill -9 of the daemon while pilots compute, then a restart on the same port: reconciled,
//    nothing lost, nothing completed twice.
TEST_F(SlurmExecutor, AKilledDaemonRestartsReconciledWithItsPilots) {
  api::ApiClient c(Url());
  std::int64_t id = 0;
  ASSERT_TRUE(StartLongCampaignAndWaitForAJob(c, id, 0.2).is_object());
  serve_->Signal(SIGKILL);
  serve_->Wait();
  std::this_thread::sleep_for(2s);
  ASSERT_NO_FATAL_FAILURE(StartServe());
  ExpectLongCampaignLikeReference(c, id);
}

// 5. A pilot with a one-minute time limit gets USR1 before it, checkpoints, gives its job
//    back and exits 0; the job continues from its checkpoint in the next pilot. The jobs are the
//    fake runner's, of 200 s each in 5 steps, so that the signal always finds one running however
//    fast the machine; the engine's own stop on a signal is the SIGTERM path of the tests above.
TEST_F(SlurmExecutor, APilotNearItsTimeLimitGivesItsJobBackAndExitsZero_FakeRunner) {
  fake_ms_ = 200000;
  ASSERT_NO_FATAL_FAILURE(StartServe(
      {{"--slurm-time", "1"}, {"--slurm-warn-before", "50"}, {"--slurm-max-jobs", "1"}}));
  api::ApiClient c(Url());
  const auto t0 = Clock::now();
  const std::int64_t id = SubmitOk(c, kLongSpec);
  // Given back on USR1, then claimed again by another pilot.
  std::string usr1, reclaimed;
  for (auto until = Clock::now() + 240s; Clock::now() < until; std::this_thread::sleep_for(500ms)) {
    usr1 = Sql(Db(),
               "SELECT job_id || ' ' || id || ' ' || owner FROM events WHERE to_state = 'pending' "
               "AND reason LIKE '%time limit (SIGUSR1)%' ORDER BY id LIMIT 1");
    if (usr1.empty()) continue;
    std::istringstream in(usr1);
    std::string job, event, owner;
    in >> job >> event >> owner;
    reclaimed = Sql(Db(), "SELECT owner FROM events WHERE job_id = " + job + " AND id > " + event +
                              " AND to_state = 'running' LIMIT 1");
    if (!reclaimed.empty()) {
      EXPECT_NE(reclaimed, owner) << "another pilot continues the job";
      break;
    }
  }
  std::cout << "[ measured ] USR1 give-back and reclaim after " << Seconds(t0) << " s: " << usr1
            << " -> " << reclaimed << "\n";
  ASSERT_FALSE(usr1.empty()) << ReadFile(dir_.File("serve.err"));
  ASSERT_FALSE(reclaimed.empty());
  EXPECT_EQ(Sql(Db(), "SELECT COUNT(*) FROM events WHERE to_state = 'failed'"), "0");
  // The pilot that got USR1 ended COMPLETED with exit code 0 (jobcomp: the record Slurm keeps
  // without accounting). It ends a moment after its report: wait for the record.
  const char* test_dir = std::getenv("SLURM_TEST_DIR");
  ASSERT_NE(test_dir, nullptr);
  const std::string slurm_job = usr1.substr(
      usr1.find("slurm:") + 6, usr1.find(':', usr1.find("slurm:") + 6) - usr1.find("slurm:") - 6);
  std::string record;
  for (auto until = Clock::now() + 60s; Clock::now() < until && record.empty();
       std::this_thread::sleep_for(500ms)) {
    std::istringstream lines(ReadFile(std::string(test_dir) + "/log/jobcomp.txt"));
    for (std::string line; std::getline(lines, line);) {
      if (line.find("JobId=" + slurm_job + " ") != std::string::npos) record = line;
    }
  }
  EXPECT_NE(record.find("JobState=COMPLETED"), std::string::npos) << record;
  EXPECT_NE(record.find("ExitCode=0:0"), std::string::npos) << record;
  (void)c.Post("/api/campaigns/" + std::to_string(id) + "/cancel", "");
}

// 6. A worker without the token, run by Slurm as a pilot is, is refused, changes nothing, and
//    exits after its retries. (The daemon is API-only here, so that nothing else moves.)
TEST_F(SlurmExecutor, AWorkerWithoutTheTokenIsRefusedAndChangesNothing) {
  WriteFile(dir_.File("token"), "s3cret-token-of-the-test\n");
  common_ = {{"--token-file", dir_.File("token")}, {"--executor", "threads"}};
  ASSERT_NO_FATAL_FAILURE(StartServe());
  api::ApiClient c(Url(), "s3cret-token-of-the-test");
  ASSERT_GT(SubmitOk(c, kLongSpec), 0);
  const std::string before = Sql(Db(), "SELECT COUNT(*) || ' ' || MAX(id) FROM events");
  slurm::SlurmOptions so;
  so.time_limit = "5";
  so.log_dir = dir_.File("");
  slurm::CommandSlurmClient client(so);
  auto pilot = client.Submit(slurm::PilotName(tag_, 999),
                             {GRAINSWEEP_BIN, "worker", "--server", Url(), "--data", data_,
                              "--retry-for", "2", "--idle-exit", "0"});
  ASSERT_TRUE(pilot.ok()) << pilot.status().message();
  std::string out;
  for (auto until = Clock::now() + 120s; Clock::now() < until; std::this_thread::sleep_for(200ms)) {
    out = ReadFile(dir_.File(slurm::PilotName(tag_, 999) + "-" + *pilot + ".out"));
    if (out.find("check --token-file") != std::string::npos) break;
  }
  EXPECT_NE(out.find("401"), std::string::npos) << out;
  EXPECT_NE(out.find("check --token-file"), std::string::npos) << out;
  EXPECT_EQ(Sql(Db(), "SELECT COUNT(*) || ' ' || MAX(id) FROM events"), before)
      << "the refused worker changed nothing";
  EXPECT_EQ(Sql(Db(), "SELECT COUNT(*) FROM jobs WHERE state <> 'pending'"), "0");
}

// 7. The daemon down for 30 s while pilots compute: they keep computing, retry, and report
//    once it is back.
TEST_F(SlurmExecutor, PilotsOutliveA30SecondDaemonOutageAndReportWhenItIsBack) {
  api::ApiClient c(Url());
  std::int64_t id = 0;
  json job = StartLongCampaignAndWaitForAJob(c, id, 0.1);
  ASSERT_TRUE(job.is_object());
  const double progress_before = job["progress"];
  serve_->Signal(SIGTERM);
  EXPECT_EQ(serve_->WaitOrKill(30), 0);
  std::this_thread::sleep_for(30s);
  ASSERT_NO_FATAL_FAILURE(StartServe());
  json s = WaitCampaign(c, id, Finished, 600);
  EXPECT_EQ(s["jobs"]["done"], 3);
  // The job that ran across the outage was not started over: its first attempt finished it,
  // or it continued from a checkpoint written while the daemon was away.
  const std::string jid = std::to_string(job["id"].get<std::int64_t>());
  const std::string claims =
      Sql(Db(), "SELECT COUNT(*) FROM events WHERE job_id = " + jid + " AND to_state = 'running'");
  std::cout << "[ measured ] progress at the outage " << progress_before << ", claims of job "
            << jid << ": " << claims << "\n";
  EXPECT_EQ(claims, "1") << "the pilot kept the job through the outage";
  ExpectLikeReference(kLongSpec);
}

// 8. A controller that does not answer: the daemon keeps the campaign's jobs pending, says why
//    in its health route and `status`, and once the cluster answers again the campaign runs
//    as on threads. The controller is the real one, reached through a slurm.conf beside it
//    whose controller port nothing listens on: squeue's own failure, not a stand-in.
TEST_F(SlurmExecutor, AControllerThatDoesNotAnswerIsShownAndNothingIsLost) {
  (void)ThreadsReference(kLongSpec);
  const fs::path conf = std::getenv("SLURM_CONF");
  const fs::path unreachable =
      conf.parent_path() / ("gs-unreachable-" + std::to_string(port_) + ".conf");
  {
    std::ifstream in(conf);
    std::ofstream out(unreachable);
    for (std::string line; std::getline(in, line);) {
      out << (line.rfind("SlurmctldPort=", 0) == 0 ? "SlurmctldPort=" + std::to_string(FreePort())
                                                   : line)
          << "\n";
    }
  }
  env_ = {"SLURM_CONF=" + unreachable.string()};
  ASSERT_NO_FATAL_FAILURE(StartServe());
  api::ApiClient c(Url());
  const std::int64_t id = SubmitOk(c, kLongSpec);
  json executor;
  for (auto until = Clock::now() + 90s; Clock::now() < until; std::this_thread::sleep_for(200ms)) {
    auto r = c.Get("/api/health");
    if (r.ok() && r->json["executor"]["last_error"].is_string()) {
      executor = r->json["executor"];
      break;
    }
  }
  std::cout << "[ measured ] executor without a controller: " << executor.dump() << "\n";
  ASSERT_TRUE(executor.is_object()) << "the health route never said what fails";
  EXPECT_EQ(executor["queue_known"], false);
  EXPECT_NE(executor["last_error"].get<std::string>().find("squeue failed"), std::string::npos);
  EXPECT_NE(c.Get("/metrics")->body.find("\ngrainsweep_slurm_queue_known 0\n"), std::string::npos);
  Grainsweep status({"status", std::to_string(id), "--server", Url()}, {}, dir_.File("status.out"),
                    dir_.File("status.err"));
  EXPECT_EQ(status.WaitOrKill(30), 0) << status.Stderr();
  EXPECT_NE(status.Stdout().find("slurm: the pilots' state is unknown: squeue failed"),
            std::string::npos)
      << status.Stdout();
  json s = c.Get("/api/campaigns/" + std::to_string(id))->json;
  EXPECT_EQ(s["jobs"].value("failed", 0), 0);
  EXPECT_EQ(s["jobs"].value("running", 0), 0);
  EXPECT_EQ(s["jobs"].value("done", 0), 0);
  serve_->Signal(SIGTERM);
  EXPECT_EQ(serve_->WaitOrKill(60), 0);
  fs::remove(unreachable);
  env_.clear();
  ASSERT_NO_FATAL_FAILURE(StartServe());
  ExpectLongCampaignLikeReference(c, id);
  EXPECT_TRUE(c.Get("/api/health")->json["executor"]["last_error"].is_null());
  const std::string metrics = c.Get("/metrics")->body;
  EXPECT_NE(metrics.find("\ngrainsweep_slurm_queue_known 1\n"), std::string::npos) << metrics;
  const std::string submitted = "grainsweep_slurm_pilots_total{action=\"submitted\"} ";
  const auto at = metrics.find(submitted);
  ASSERT_NE(at, std::string::npos) << metrics;
  EXPECT_GE(std::stoi(metrics.substr(at + submitted.size())), 1)
      << "the restarted daemon submitted the pilots that ran the campaign";
}

}  // namespace
}  // namespace gs::e2e
