// The worker pool with a scriptable fake runner: order, retries, failures, cancel/resume,
// shutdown and restart, dead owners, no double completion, fits when a group completes.
#include "pool/pool.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <mutex>
#include <set>
#include <stdexcept>
#include <string>
#include <thread>
#include <tuple>
#include <vector>

#include "common/fake_runner.h"
#include "common/temp_dir.h"
#include "common/wait.h"
#include "graph/graph.h"
#include "pool/fits.h"
#include "service/fits.h"
#include "service/service.h"
#include "service/views.h"
#include "spec/spec.h"
#include "store/store.h"

// The views and fits of campaigns moved to the service layer; the tests name them as before.
using namespace gs::service;

namespace gs::pool {
namespace {

namespace fs = std::filesystem;
using store::JobState;

// A temp dir named gs-pool-XXXXXX.
struct TempDir : gs::testing::TempDir {
  TempDir() : gs::testing::TempDir("gs-pool") {}
};

std::string SpecText(const std::string& name, const std::string& pressures,
                     const std::string& gammas, const std::string& seeds = "[1]") {
  return R"({"name": ")" + name + R"(", "grid": {"pressure_hat": )" + pressures +
         R"(, "gamma0_eff": )" + gammas +
         R"(, "omega_hat_over_2pi": [1e-3], "mu": [1.0]}, "system": {"N": 64, "seeds": )" + seeds +
         R"(}, "protocol": {"cycles_discard": 1, "cycles_average": 1}})";
}

std::int64_t Submit(store::Store& s, const std::string& text, int max_attempts = 3) {
  auto spec = ParseSweepSpec(text);
  EXPECT_TRUE(spec.ok()) << FormatProblems(spec.problems);
  auto r = graph::SubmitSpec(s, spec.value, max_attempts);
  EXPECT_TRUE(r.ok()) << r.status().ToString();
  return r.ok() ? r->campaign_id : 0;
}

// What the fake runner does with the job whose key is in a set, and what it saw.
struct Script {
  std::mutex mu;
  std::set<std::string> always_fail, hang, nan_result, throws;
  std::map<std::string, int> fail_first;          // fail this many attempts, then succeed
  std::map<std::string, base::Status> fail_with;  // fail every attempt with this status
  std::map<std::string, int> attempts;
  std::map<std::string, int> completions;
  std::vector<std::pair<std::string, bool>> started;  // (key, is_prep) in start order
  std::map<std::string, bool> resumed_from_checkpoint;
  std::atomic<int> running{0}, max_running{0};
  std::chrono::milliseconds work{5};
  std::atomic<bool> release_hang{false};

  base::Status Step(const std::string& key, bool prep, const JobPaths& paths,
                    const RunControl& control) {
    const fs::path checkpoint = fs::path(paths.job_dir) / "checkpoint";
    bool hang_this = false, fail_this = false, throw_this = false;
    base::Status scripted;
    {
      std::lock_guard<std::mutex> l(mu);
      if (auto it = fail_with.find(key); it != fail_with.end()) scripted = it->second;
      started.emplace_back(key, prep);
      int n = ++attempts[key];
      fail_this = always_fail.count(key) || (fail_first.count(key) && n <= fail_first[key]);
      hang_this = hang.count(key) > 0;
      throw_this = throws.count(key) > 0;
      resumed_from_checkpoint[key] = control.resume && fs::exists(checkpoint);
    }
    int now = ++running;
    int prev = max_running.load();
    while (now > prev && !max_running.compare_exchange_weak(prev, now)) {
    }
    struct Done {
      std::atomic<int>& r;
      ~Done() { --r; }
    } done{running};
    if (control.progress) control.progress({"shear", 0.5, 1, 1000, 1});
    std::this_thread::sleep_for(work);
    if (hang_this) {
      { std::ofstream(checkpoint) << "1\n"; }
      while (!control.cancel->load() && !release_hang.load()) {
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
      }
      if (control.cancel->load()) return base::Status::Aborted("cancelled");
    }
    if (throw_this) throw std::runtime_error("runner threw");
    if (!scripted.ok()) return scripted;
    if (fail_this) return base::Status::Internal("scripted failure of " + key);
    return base::Status::Ok();
  }

  JobRunner Runner() {
    JobRunner r;
    r.prepare = [this](const dem::JobParams&, const JobPaths& paths, const CheckpointPolicy&,
                       const RunControl& control) -> base::Result<JobOutput> {
      const std::string key = fs::path(paths.job_dir).filename().string();
      base::Status s = Step(key, true, paths, control);
      if (!s.ok()) return s;
      std::lock_guard<std::mutex> l(mu);
      ++completions[key];
      return JobOutput{};
    };
    r.shear = [this](const dem::JobParams& job, const JobPaths& paths, const CheckpointPolicy&,
                     const RunControl& control) -> base::Result<JobOutput> {
      const std::string key = fs::path(paths.job_dir).filename().string();
      base::Status s = Step(key, false, paths, control);
      if (!s.ok()) return s;
      nlohmann::json result = FakeResult(job);
      std::lock_guard<std::mutex> l(mu);
      if (nan_result.count(key))
        result["storage_modulus"] = std::numeric_limits<double>::quiet_NaN();
      ++completions[key];
      return JobOutput{result, {}};
    };
    return r;
  }
};

PoolOptions FastOptions(const TempDir& dir, int workers, const std::string& owner = "pool-a") {
  PoolOptions o;
  o.workers = workers;
  o.data_dir = dir.File("data");
  o.owner = owner;
  o.heartbeat_seconds = 0.02;
  o.idle_poll_seconds = 0.02;
  o.lease_seconds = 30;
  o.log = [](const std::string&) {};
  return o;
}

// Waits until the campaign has no pending or running job (or the timeout, saying what it saw).
::testing::AssertionResult WaitFinished(store::Store& s, std::int64_t id, double timeout_s = 20) {
  auto counts = [&s, id] {
    auto sum = s.Summarize(id);
    if (!sum.ok()) return sum.status().ToString();
    return std::to_string(sum->counts.pending) + " pending, " +
           std::to_string(sum->counts.running) + " running";
  };
  return gs::testing::WaitUntil(
      [&s, id] {
        auto sum = s.Summarize(id);
        return sum.ok() && sum->counts.pending + sum->counts.running == 0;
      },
      std::chrono::duration<double>(timeout_s), "campaign " + std::to_string(id) + " to finish",
      counts);
}

template <class F>
::testing::AssertionResult WaitFor(F&& condition, double timeout_s = 10) {
  return gs::testing::WaitUntil(std::forward<F>(condition),
                                std::chrono::duration<double>(timeout_s), "the condition");
}

std::string KeyOfState(store::Store& s, std::int64_t campaign, const char* kind, int index = 0) {
  auto page = s.ListCampaignJobs(campaign, std::nullopt, 0, 1000);
  int seen = 0;
  for (const auto& j : page->jobs) {
    if (std::string(store::KindName(j.kind)) == kind && seen++ == index) return j.key;
  }
  return "";
}

std::unique_ptr<store::Store> Open(const TempDir& dir) {
  auto s = store::Store::Open(dir.File("db"));
  EXPECT_TRUE(s.ok()) << s.status().ToString();
  return std::move(s).value();
}

TEST(PoolWithFakeRunner, RunsPreparationsFirstThenShearJobs) {
  TempDir dir;
  auto s = Open(dir);
  auto id = Submit(*s, SpecText("order", "[1e-3, 2e-3, 5e-3]", "[1e-5, 1e-4]"));
  Script script;
  WorkerPool pool(*s, script.Runner(), FastOptions(dir, 1));
  ASSERT_TRUE(pool.Start().ok());
  ASSERT_TRUE(WaitFinished(*s, id));
  pool.Shutdown();
  ASSERT_EQ(script.started.size(), 9u);
  for (std::size_t i = 0; i < 3; ++i) EXPECT_TRUE(script.started[i].second) << i;
  for (std::size_t i = 3; i < 9; ++i) EXPECT_FALSE(script.started[i].second) << i;
  auto sum = s->Summarize(id);
  EXPECT_EQ(sum->counts.done, 9);
  EXPECT_EQ(sum->state, "done");
  EXPECT_EQ(sum->progress, 1.0);
  EXPECT_EQ(s->CampaignResults(id)->size(), 6u);
  EXPECT_EQ(pool.Metrics().jobs_done, 9);
}

TEST(PoolWithFakeRunner, ShearJobsStartOnlyWhenTheirPreparationIsDone) {
  TempDir dir;
  auto s = Open(dir);
  auto id = Submit(*s, SpecText("dep", "[1e-3, 2e-3]", "[1e-5, 1e-4]"));
  Script script;
  script.work = std::chrono::milliseconds(20);
  WorkerPool pool(*s, script.Runner(), FastOptions(dir, 4));
  ASSERT_TRUE(pool.Start().ok());
  ASSERT_TRUE(WaitFinished(*s, id));
  pool.Shutdown();
  // Every shear job's first event comes after its preparation's 'done' event.
  auto page = s->ListCampaignJobs(id, std::nullopt, 0, 100);
  for (const auto& j : page->jobs) {
    if (j.kind != store::JobKind::kShear) continue;
    auto prep_events = s->JobEvents(*j.prep_job_id);
    auto events = s->JobEvents(j.id);
    ASSERT_FALSE(events->empty());
    EXPECT_GT(events->front().id, prep_events->back().id);
    EXPECT_EQ(prep_events->back().to_state, "done");
  }
}

TEST(PoolWithFakeRunner, RetriesUpToMaxAttemptsThenFailsWithTheReason) {
  TempDir dir;
  auto s = Open(dir);
  auto id = Submit(*s, SpecText("retry", "[1e-3]", "[1e-5, 1e-4, 1e-3]"));
  Script script;
  const std::string bad = KeyOfState(*s, id, "shear", 0);
  const std::string flaky = KeyOfState(*s, id, "shear", 1);
  script.always_fail.insert(bad);
  script.fail_first[flaky] = 2;
  WorkerPool pool(*s, script.Runner(), FastOptions(dir, 2));
  ASSERT_TRUE(pool.Start().ok());
  ASSERT_TRUE(WaitFinished(*s, id));
  pool.Shutdown();
  auto bad_job = s->FindJobByKey(bad);
  EXPECT_EQ((*bad_job)->state, JobState::kFailed);
  EXPECT_EQ((*bad_job)->attempts, 3);
  EXPECT_EQ(script.attempts[bad], 3);
  EXPECT_NE((*bad_job)->error.find("scripted failure"), std::string::npos) << (*bad_job)->error;
  auto flaky_job = s->FindJobByKey(flaky);
  EXPECT_EQ((*flaky_job)->state, JobState::kDone);
  EXPECT_EQ((*flaky_job)->attempts, 3);
  auto sum = s->Summarize(id);
  EXPECT_EQ(sum->counts.done, 3);  // prep + flaky + the third one
  EXPECT_EQ(sum->counts.failed, 1);
  EXPECT_EQ(sum->state, "failed");
  EXPECT_EQ(pool.Metrics().attempts_failed, 5);
}

TEST(PoolWithFakeRunner, CountsAttemptsThatFoundNoSpaceApartFromOtherResourceLimits) {
  TempDir dir;
  auto s = Open(dir);
  auto id = Submit(*s, SpecText("nospace", "[1e-3]", "[1e-5, 1e-4]"));
  Script script;
  const std::string disk = KeyOfState(*s, id, "shear", 0);
  const std::string engine = KeyOfState(*s, id, "shear", 1);
  script.fail_with[disk] = base::Status::ResourceExhausted(
      "cannot write " + dir.File("data") + "/jobs/x/checkpoint: No space left on device");
  script.fail_with[engine] = base::Status::ResourceExhausted("random placement: no room for grain");
  WorkerPool pool(*s, script.Runner(), FastOptions(dir, 1));
  ASSERT_TRUE(pool.Start().ok());
  ASSERT_TRUE(WaitFinished(*s, id));
  // The pool counts an attempt just after the store records it.
  ASSERT_TRUE(WaitFor([&] { return pool.Metrics().attempts_failed == 6; }));
  PoolMetrics m = pool.Metrics();
  EXPECT_EQ(m.attempts_resource_exhausted, 6);
  EXPECT_EQ(m.no_space.total, 3);
  EXPECT_EQ(m.no_space.episode, 3);
  EXPECT_TRUE(m.no_space.Live(s->Now()));
  EXPECT_FALSE(m.no_space.Live(m.no_space.last_at + kNoSpaceEpisodeSeconds));
  EXPECT_LE(m.no_space.episode_since, m.no_space.last_at);
  EXPECT_NE(m.no_space.last_reason.find("No space left on device"), std::string::npos)
      << m.no_space.last_reason;
  // Room again: a job done ends the episode; the total stays.
  {
    std::lock_guard<std::mutex> l(script.mu);
    script.fail_with.erase(disk);
  }
  ASSERT_TRUE(s->ResumeCampaign(id, "test").ok());
  pool.Notify();
  ASSERT_TRUE(WaitFinished(*s, id));
  ASSERT_TRUE(WaitFor([&] { return pool.Metrics().attempts_failed == 9; }));
  pool.Shutdown();
  EXPECT_EQ(s->FindJobByKey(disk)->value().state, JobState::kDone);
  m = pool.Metrics();
  EXPECT_EQ(m.no_space.total, 3);
  EXPECT_EQ(m.no_space.episode, 0);
  EXPECT_FALSE(m.no_space.Live(s->Now()));
  EXPECT_EQ(pool.NoSpace().total, 3);
}

TEST(Pool, IsNoSpaceReadsTheErrnoTextWhateverTheCode) {
  EXPECT_TRUE(IsNoSpace(base::Status::ResourceExhausted("write x: No space left on device")));
  EXPECT_TRUE(IsNoSpace(base::Status::IOError("H5Dwrite x: Disk quota exceeded")));
  EXPECT_FALSE(IsNoSpace(base::Status::ResourceExhausted("step cap reached")));
  EXPECT_FALSE(IsNoSpace(base::Status::Ok()));
}

TEST(PoolWithFakeRunner, ExceptionsAndNonFiniteModuliAreFailedAttempts) {
  TempDir dir;
  auto s = Open(dir);
  auto id = Submit(*s, SpecText("nan", "[1e-3]", "[1e-5, 1e-4]"), 1);
  Script script;
  const std::string throws = KeyOfState(*s, id, "shear", 0);
  const std::string nan = KeyOfState(*s, id, "shear", 1);
  script.throws.insert(throws);
  script.nan_result.insert(nan);
  WorkerPool pool(*s, script.Runner(), FastOptions(dir, 2));
  ASSERT_TRUE(pool.Start().ok());
  ASSERT_TRUE(WaitFinished(*s, id));
  pool.Shutdown();
  auto t = s->FindJobByKey(throws);
  EXPECT_EQ((*t)->state, JobState::kFailed);
  EXPECT_NE((*t)->error.find("runner threw"), std::string::npos) << (*t)->error;
  auto n = s->FindJobByKey(nan);
  EXPECT_EQ((*n)->state, JobState::kFailed);
  EXPECT_NE((*n)->error.find("not finite"), std::string::npos) << (*n)->error;
  EXPECT_TRUE(s->CampaignResults(id)->empty());
}

TEST(PoolWithFakeRunner, APreparationFailedForGoodFailsItsDependants) {
  TempDir dir;
  auto s = Open(dir);
  auto id = Submit(*s, SpecText("prepfail", "[1e-3, 2e-3]", "[1e-5, 1e-4]"), 2);
  Script script;
  const std::string prep = KeyOfState(*s, id, "prep", 0);
  script.always_fail.insert(prep);
  WorkerPool pool(*s, script.Runner(), FastOptions(dir, 2));
  ASSERT_TRUE(pool.Start().ok());
  ASSERT_TRUE(WaitFinished(*s, id));
  pool.Shutdown();
  auto sum = s->Summarize(id);
  EXPECT_EQ(sum->counts.failed, 3);  // the prep and its two shear jobs
  EXPECT_EQ(sum->counts.done, 3);    // the other prep and its two shear jobs
  auto failed = s->ListCampaignJobs(id, JobState::kFailed, 0, 10);
  int dependants = 0;
  for (const auto& j : failed->jobs) {
    if (j.kind == store::JobKind::kShear) {
      ++dependants;
      EXPECT_NE(j.error.find("preparation job"), std::string::npos) << j.error;
      EXPECT_EQ(j.attempts, 0);  // never started
    }
  }
  EXPECT_EQ(dependants, 2);
}

TEST(PoolWithFakeRunner, CancelStopsRunningJobsAtTheirCheckpointAndResumeFinishesThem) {
  TempDir dir;
  auto s = Open(dir);
  auto id = Submit(*s, SpecText("cancel", "[1e-3]", "[1e-5, 1e-4, 1e-3]"));
  Script script;
  for (int i = 0; i < 3; ++i) script.hang.insert(KeyOfState(*s, id, "shear", i));
  WorkerPool pool(*s, script.Runner(), FastOptions(dir, 2));
  ASSERT_TRUE(pool.Start().ok());
  ASSERT_TRUE(WaitFor([&] { return s->Summarize(id)->counts.running == 2; }));
  ASSERT_TRUE(s->CancelCampaign(id, "test").ok());
  pool.Notify();
  ASSERT_TRUE(WaitFinished(*s, id, 10));
  auto sum = s->Summarize(id);
  EXPECT_EQ(sum->counts.done, 1);       // the preparation is kept
  EXPECT_EQ(sum->counts.cancelled, 3);  // two stopped at their checkpoint, one never started
  EXPECT_EQ(sum->state, "cancelled");
  // The counter follows the store's commit: on a slow run (a sanitizer) it may lag behind.
  EXPECT_TRUE(WaitFor([&] { return pool.Metrics().jobs_cancelled == 2; }))
      << pool.Metrics().jobs_cancelled;
  // Resume: all three run again, the two from their checkpoints.
  script.release_hang = true;
  ASSERT_TRUE(s->ResumeCampaign(id, "test").ok());
  pool.Notify();
  ASSERT_TRUE(WaitFinished(*s, id, 10));
  pool.Shutdown();
  sum = s->Summarize(id);
  EXPECT_EQ(sum->counts.done, 4);
  EXPECT_EQ(sum->state, "done");
  int resumed = 0;
  for (auto& [key, from_checkpoint] : script.resumed_from_checkpoint) resumed += from_checkpoint;
  EXPECT_EQ(resumed, 2);
}

TEST(PoolWithFakeRunner, ShutdownHandsJobsBackAndTheNextPoolContinuesThem) {
  TempDir dir;
  auto s = Open(dir);
  auto id = Submit(*s, SpecText("restart", "[1e-3]", "[1e-5, 1e-4]"));
  Script script;
  script.hang.insert(KeyOfState(*s, id, "shear", 0));
  script.hang.insert(KeyOfState(*s, id, "shear", 1));
  {
    WorkerPool pool(*s, script.Runner(), FastOptions(dir, 2, "first"));
    ASSERT_TRUE(pool.Start().ok());
    ASSERT_TRUE(WaitFor([&] { return s->Summarize(id)->counts.running == 2; }));
    pool.Shutdown();
    EXPECT_EQ(pool.Metrics().jobs_released, 2);
  }
  auto sum = s->Summarize(id);
  EXPECT_EQ(sum->counts.pending, 2);
  EXPECT_EQ(sum->counts.done, 1);
  auto page = s->ListCampaignJobs(id, JobState::kPending, 0, 10);
  for (const auto& j : page->jobs) EXPECT_EQ(j.attempts, 0) << "a shutdown is not an attempt";
  script.release_hang = true;
  WorkerPool second(*s, script.Runner(), FastOptions(dir, 2, "second"));
  ASSERT_TRUE(second.Start().ok());
  ASSERT_TRUE(WaitFinished(*s, id));
  second.Shutdown();
  EXPECT_EQ(s->Summarize(id)->counts.done, 3);
  for (auto& [key, n] : script.completions) EXPECT_EQ(n, 1) << key;
}

TEST(PoolWithFakeRunner, ReclaimsRunningJobsOfADeadOwnerAtStart) {
  TempDir dir;
  auto s = Open(dir);
  auto id = Submit(*s, SpecText("dead", "[1e-3]", "[1e-5]"));
  // A process on this host that no longer exists held the preparation.
  char host[256] = {};
  gethostname(host, sizeof host - 1);
  const std::string dead = std::string(host) + ":999999999:12345";
  EXPECT_TRUE(OwnerIsDead(dead));
  EXPECT_FALSE(OwnerIsDead(MakeOwnerId()));
  EXPECT_FALSE(OwnerIsDead("elsewhere:1:1"));
  auto claimed = s->ClaimNext(dead, 3600);
  ASSERT_TRUE(claimed.ok() && claimed->has_value());
  Script script;
  WorkerPool pool(*s, script.Runner(), FastOptions(dir, 1, MakeOwnerId()));
  ASSERT_TRUE(pool.Start().ok());
  ASSERT_TRUE(WaitFinished(*s, id));
  pool.Shutdown();
  EXPECT_EQ(s->Summarize(id)->counts.done, 2);
  auto job = s->GetJob((*claimed)->id);
  EXPECT_EQ(job->interruptions, 1);
  EXPECT_EQ(job->attempts, 1);
}

TEST(PoolWithFakeRunner, NoJobIsCompletedTwiceWithManyWorkers) {
  TempDir dir;
  auto s = Open(dir);
  auto id = Submit(*s, SpecText("many", "[1e-3, 2e-3, 3e-3, 4e-3]",
                                R"({"logspace": {"from": 1e-5, "to": 1e-1, "num": 10}})"));
  Script script;
  // Long enough that runs overlap even when a sanitizer slows every claim down.
  script.work = std::chrono::milliseconds(5);
  // Two pools on the same database, four workers each.
  WorkerPool a(*s, script.Runner(), FastOptions(dir, 4, "a"));
  auto s2 = Open(dir);
  WorkerPool b(*s2, script.Runner(), FastOptions(dir, 4, "b"));
  ASSERT_TRUE(a.Start().ok());
  ASSERT_TRUE(b.Start().ok());
  ASSERT_TRUE(WaitFinished(*s, id, 30));
  a.Shutdown();
  b.Shutdown();
  EXPECT_EQ(s->Summarize(id)->counts.done, 44);
  EXPECT_EQ(script.completions.size(), 44u);
  for (auto& [key, n] : script.completions) EXPECT_EQ(n, 1) << key;
  EXPECT_GT(script.max_running.load(), 1);
  auto done_events = s->QueryTextForTest(
      "SELECT COUNT(*) FROM events WHERE to_state = 'done' GROUP BY job_id HAVING COUNT(*) > 1");
  EXPECT_EQ(*done_events, "");
}

TEST(PoolWithFakeRunner, StoresTheFitWhenAGroupCompletesAndShowsProvisionalFitsBefore) {
  TempDir dir;
  auto s = Open(dir);
  auto id = Submit(*s, SpecText("fit", "[1e-3, 2e-3]", "[1e-5, 1e-4]"));
  std::mutex mu;
  std::vector<std::pair<std::size_t, bool>> calls;  // (points, provisional)
  Fitter fitter = [&](const std::vector<store::ResultRow>& rows, const FitRequest& r) {
    std::lock_guard<std::mutex> l(mu);
    calls.emplace_back(rows.size(), r.provisional);
    nlohmann::json ids = nlohmann::json::array();
    for (const auto& row : rows) ids.push_back(row.job_id);
    return nlohmann::json::array(
        {{{"mu", rows.front().point.mu},
          {"omega_hat_over_2pi", rows.front().point.omega_hat_over_2pi},
          {"N", rows.front().point.N},
          {"status", r.provisional ? "provisional" : "final"},
          {"beta_prime", {{"value", 1.0}, {"error", 0.1}, {"quality", 1.0}}},
          {"beta_range", {r.beta_min, r.beta_max}},
          {"job_ids", ids}}});
  };
  Script script;
  const std::string last = KeyOfState(*s, id, "shear", 3);
  script.hang.insert(last);
  WorkerPool pool(*s, script.Runner(), FastOptions(dir, 2), fitter);
  ASSERT_TRUE(pool.Start().ok());
  ASSERT_TRUE(WaitFor([&] { return s->Summarize(id)->counts.done == 5; }));
  // Incomplete group: no stored fit, a provisional one on demand.
  EXPECT_TRUE(s->CampaignFits(id)->empty());
  auto fits = CampaignFitsJson(*s, id, fitter);
  ASSERT_TRUE(fits.ok());
  ASSERT_EQ(fits->size(), 1u);
  EXPECT_EQ((*fits)[0]["status"], "provisional");
  EXPECT_EQ((*fits)[0]["jobs_done"], 3);
  EXPECT_EQ((*fits)[0]["jobs_total"], 4);
  // The hanging job's pressure is the one not finished; the other has both its amplitudes.
  const double hung_pressure = s->FindJobByKey(last).value()->point.pressure_hat;
  EXPECT_EQ((*fits)[0]["pressures_total"], 2);
  EXPECT_EQ((*fits)[0]["pressures_finished"], 1);
  ASSERT_EQ((*fits)[0]["pressure_jobs"].size(), 2u);
  for (const nlohmann::json& p : (*fits)[0]["pressure_jobs"]) {
    const bool hung = p["pressure_hat"].get<double>() == hung_pressure;
    EXPECT_EQ(p["finished"], !hung) << p;
    EXPECT_EQ(p["jobs_done"], hung ? 1 : 2) << p;
    EXPECT_EQ(p["jobs_total"], 2) << p;
  }
  EXPECT_LT((*fits)[0]["pressure_jobs"][0]["pressure_hat"].get<double>(),
            (*fits)[0]["pressure_jobs"][1]["pressure_hat"].get<double>());
  script.release_hang = true;
  ASSERT_TRUE(WaitFinished(*s, id));
  ASSERT_TRUE(WaitFor([&] { return s->CampaignFits(id)->size() == 1; }));
  pool.Shutdown();
  auto stored = s->CampaignFits(id);
  EXPECT_EQ((*stored)[0].status, "final");
  EXPECT_EQ((*stored)[0].job_ids.size(), 4u);
  fits = CampaignFitsJson(*s, id, fitter);
  EXPECT_EQ((*fits)[0]["status"], "final");
  EXPECT_EQ((*fits)[0]["jobs_done"], 4);
  EXPECT_EQ((*fits)[0]["pressures_finished"], 2);
  EXPECT_EQ((*fits)[0]["beta_range"], nlohmann::json::array({0.5, 2.0}));
}

TEST(PoolWithFakeRunner, MeasuresWorkerAndSchedulerCpu) {
  TempDir dir;
  auto s = Open(dir);
  auto id = Submit(*s, SpecText("cpu", "[1e-3]", "[1e-5, 1e-4]"));
  JobRunner busy;
  auto spin = [] {  // 100 ms of this thread's CPU time, however busy the machine is
    auto cpu = [] {
      timespec ts{};
      clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
      return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
    };
    const double until = cpu() + 0.1;
    volatile double x = 0;
    while (cpu() < until) x = x + std::sqrt(x + 1.0);
  };
  busy.prepare = [spin](const dem::JobParams&, const JobPaths&, const CheckpointPolicy&,
                        const RunControl&) -> base::Result<JobOutput> {
    spin();
    return JobOutput{};
  };
  busy.shear = [spin](const dem::JobParams& job, const JobPaths&, const CheckpointPolicy&,
                      const RunControl&) -> base::Result<JobOutput> {
    spin();
    return JobOutput{FakeResult(job), {}};
  };
  WorkerPool pool(*s, busy, FastOptions(dir, 1));
  ASSERT_TRUE(pool.Start().ok());
  ASSERT_TRUE(WaitFinished(*s, id));
  spin();  // 100 ms more on this thread, no worker: the scheduler's share of the process
  PoolMetrics m = pool.Metrics();
  pool.Shutdown();
  EXPECT_GT(m.worker_cpu_s, 0.25);
  EXPECT_LT(m.worker_cpu_s, 0.25 + 0.1) << "the workers' own time, not this thread's";
  EXPECT_GE(m.process_cpu_s, m.worker_cpu_s + 0.1);
  EXPECT_GT(m.scheduler_cpu_s, 0.09) << "the time of the threads that are not workers";
  EXPECT_NEAR(m.scheduler_cpu_s, m.process_cpu_s - m.worker_cpu_s, 1e-9);
  auto text = MetricsText(*s->CountAllJobs(), *s->QueueDepth(), 0, m);
  EXPECT_NE(text.find("grainsweep_jobs{state=\"done\"} 3"), std::string::npos) << text;
  EXPECT_NE(text.find("grainsweep_worker_cpu_seconds_total"), std::string::npos);
  EXPECT_NE(text.find("grainsweep_scheduler_cpu_seconds_total"), std::string::npos);
}

TEST(FakeRunner, ResumesFromItsCheckpointWithTheSameFakeResult) {
  TempDir dir;
  auto gate = std::make_shared<FakeGate>();
  JobRunner fake = FakeRunner({std::chrono::milliseconds(100), 10, gate});
  dem::JobParams job;
  JobPaths paths{dir.File("job"), dir.File("prepared")};
  std::atomic<bool> cancel{false};
  std::vector<std::string> notices;
  std::vector<double> fractions;
  RunControl control;
  control.cancel = &cancel;
  control.notice = [&](const std::string& n) { notices.push_back(n); };
  control.progress = [&](const JobProgress& p) { fractions.push_back(p.fraction); };
  // Held at the gate after its first step (one checkpoint written), then cancelled there.
  std::thread stopper([&] {
    EXPECT_TRUE(gs::testing::WaitUntil([&] { return gate->held() == 1; }, std::chrono::seconds(30),
                                       "the job at the gate"));
    cancel = true;
  });
  auto first = fake.shear(job, paths, {}, control);
  stopper.join();
  ASSERT_FALSE(first.ok());
  EXPECT_EQ(first.status().code(), base::StatusCode::kAborted);
  EXPECT_TRUE(fs::exists(fs::path(paths.job_dir) / "checkpoint"));
  EXPECT_EQ(fractions, std::vector<double>{0.1});
  EXPECT_TRUE(notices.empty()) << "nothing to resume from the first time";
  cancel = false;
  fractions.clear();
  gate->Open();
  auto second = fake.shear(job, paths, {}, control);
  ASSERT_TRUE(second.ok());
  // From step 2, not from the start: a restart from zero gives the same result, but neither the
  // notice nor a first step of 0.1.
  ASSERT_EQ(notices, std::vector<std::string>{"resumed from checkpoint at step 1 of 10"});
  ASSERT_FALSE(fractions.empty());
  EXPECT_DOUBLE_EQ(fractions.front(), 0.2);
  EXPECT_EQ(fractions.size(), 9u) << "the nine steps left, each once";
  EXPECT_EQ(gate->reached(), 2) << "resumed where it was held, it passes the gate, open now";
  nlohmann::json expected = FakeResult(job);
  expected["job_key"] = "job";  // the folder's name, as the real runner's key
  EXPECT_EQ(second->result.dump(), expected.dump());
  EXPECT_EQ(second->result["engine_version"], kFakeEngineVersion);
}

// The start-up reclaim: a job whose lease expired while no pool ran (its owner on another host,
// so not known dead) is pending again as soon as Start() returns, before any heartbeat.
TEST(PoolWithFakeRunner, ReclaimsExpiredLeasesAtStartBeforeAnyHeartbeat) {
  TempDir dir;
  auto s = Open(dir);
  Submit(*s, SpecText("expired-at-start", "[1e-3]", "[1e-5]"));
  auto claimed = s->ClaimNext("elsewhere:1:1", 0.05);
  ASSERT_TRUE(claimed.ok() && claimed->has_value());
  const std::int64_t job = (*claimed)->id;
  const double expires = (*claimed)->lease_expires_at;
  ASSERT_TRUE(gs::testing::WaitUntil([&] { return s->Now() > expires; }, std::chrono::seconds(30),
                                     "the lease to expire"));
  PoolOptions o = FastOptions(dir, 0, MakeOwnerId());
  o.heartbeat_seconds = 3600;  // no periodic reclaim within the test
  WorkerPool pool(*s, Script().Runner(), o);
  ASSERT_TRUE(pool.Start().ok());
  auto j = s->GetJob(job);
  pool.Shutdown();
  ASSERT_TRUE(j.ok());
  EXPECT_EQ(j->state, JobState::kPending);
  EXPECT_EQ(j->interruptions, 1);
}

// The periodic reclaim, by the real clock: a job claimed while the pool runs, by an owner that
// never renews it, stays its owner's until the lease expires and is then reclaimed by the
// heartbeat thread.
TEST(PoolWithFakeRunner, ReclaimsALeaseThatExpiresWhileItRunsAfterItExpiresNotBefore) {
  TempDir dir;
  auto s = Open(dir);
  Submit(*s, SpecText("expires-later", "[1e-3]", "[1e-5]"));
  WorkerPool pool(*s, Script().Runner(), FastOptions(dir, 0, MakeOwnerId()));
  ASSERT_TRUE(pool.Start().ok());
  constexpr double kLease = 0.5;
  const auto claimed_at = std::chrono::steady_clock::now();
  auto claimed = s->ClaimNext("elsewhere:1:1", kLease);
  ASSERT_TRUE(claimed.ok() && claimed->has_value());
  const std::int64_t job = (*claimed)->id;
  auto state = [&] {
    auto j = s->GetJob(job);
    return j.ok() ? std::string(store::StateName(j->state)) : j.status().ToString();
  };
  EXPECT_TRUE(gs::testing::WaitUntil([&] { return state() != "running"; }, std::chrono::seconds(30),
                                     "the expired lease reclaimed", state));
  const double held =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - claimed_at).count();
  pool.Shutdown();
  EXPECT_EQ(state(), "pending");
  EXPECT_GE(held, kLease - 0.01) << "reclaimed before its lease expired";
  EXPECT_EQ(s->GetJob(job)->interruptions, 1);
  EXPECT_EQ(*s->QueryTextForTest("SELECT reason FROM events WHERE job_id = " + std::to_string(job) +
                                 " AND to_state = 'pending'"),
            "lease expired; reclaimed");
}

}  // namespace
}  // namespace gs::pool

namespace gs::pool {
namespace {

TEST(PoolWithFakeRunner, RefitsFitsStoredByAnotherFitVersion) {
  TempDir dir;
  auto s = Open(dir);
  auto id = Submit(*s, SpecText("refit", "[1e-3, 2e-3]", "[1e-5, 1e-4]"));
  std::string version = "old";
  int calls = 0;
  Fitter fitter = [&](const std::vector<store::ResultRow>& rows, const FitRequest&) {
    ++calls;
    return nlohmann::json::array({{{"mu", rows.front().point.mu},
                                   {"omega_hat_over_2pi", rows.front().point.omega_hat_over_2pi},
                                   {"N", rows.front().point.N},
                                   {"status", "final"},
                                   {"fit_version", version}}});
  };
  JobRunner fast = FakeRunner({});
  {
    WorkerPool pool(*s, fast, FastOptions(dir, 2), fitter);
    ASSERT_TRUE(pool.Start().ok());
    ASSERT_TRUE(WaitFinished(*s, id));
    pool.Shutdown();
  }
  ASSERT_EQ(s->CampaignFits(id)->size(), 1u);
  EXPECT_EQ(*RefitStale(*s, "old", fitter), 0);  // current: nothing to do
  const int before = calls;
  version = "new";
  EXPECT_EQ(*RefitStale(*s, "new", fitter), 1);
  EXPECT_EQ(calls, before + 1);
  const auto stored = s->CampaignFits(id);
  ASSERT_EQ(stored->size(), 1u);
  EXPECT_EQ(nlohmann::json::parse(stored->front().fit_json)["fit_version"], "new");
  EXPECT_EQ(*RefitStale(*s, "new", fitter), 0);
}

}  // namespace
}  // namespace gs::pool

namespace gs::pool {
namespace {

// A fitter that records whether each call was a quick one and answers like the real one does:
// "final" unless the request is provisional.
struct RecordingFitter {
  std::mutex mu;
  std::vector<bool> quick;
  Fitter Get() {
    return [this](const std::vector<store::ResultRow>& rows, const FitRequest& r) {
      std::lock_guard<std::mutex> l(mu);
      quick.push_back(r.quick);
      return nlohmann::json::array({{{"mu", rows.front().point.mu},
                                     {"omega_hat_over_2pi", rows.front().point.omega_hat_over_2pi},
                                     {"N", rows.front().point.N},
                                     {"status", r.provisional ? "provisional" : "final"},
                                     {"quick", r.quick}}});
    };
  }
  int Full() {
    std::lock_guard<std::mutex> l(mu);
    return static_cast<int>(std::count(quick.begin(), quick.end(), false));
  }
};

TEST(PoolWithFakeRunner, ACampaignDoneByEarlierCampaignsGetsItsFullFitOnceWithoutRunning) {
  TempDir dir;
  auto s = Open(dir);
  RecordingFitter fitter;
  const std::string grid_p = "[1e-3, 2e-3]", grid_g = "[1e-5, 1e-4]";
  const auto first = Submit(*s, SpecText("first", grid_p, grid_g));
  {
    WorkerPool pool(*s, FakeRunner({std::chrono::milliseconds(5), 1}), FastOptions(dir, 2),
                    fitter.Get());
    ASSERT_TRUE(pool.Start().ok());
    ASSERT_TRUE(WaitFinished(*s, first));
    ASSERT_TRUE(WaitFor([&] { return s->CampaignFits(first)->size() == 1; }));
  }
  // The same jobs under another name: every job is done already, nothing runs for it.
  const auto second = Submit(*s, SpecText("second", grid_p, grid_g));
  EXPECT_EQ(s->Summarize(second)->state, "done");
  ASSERT_EQ(s->GroupsNeedingFit(second)->size(), 1u);
  // Read before any full fit: a quick fit, never called final.
  auto quick = CampaignFitsJson(*s, second, fitter.Get());
  ASSERT_TRUE(quick.ok());
  EXPECT_EQ((*quick)[0]["status"], "provisional");
  EXPECT_TRUE((*quick)[0]["quick"].get<bool>());
  EXPECT_NE((*quick)[0]["reason"].get<std::string>().find("full fit is not stored yet"),
            std::string::npos);
  const int full_before = fitter.Full();
  {
    Script script;
    WorkerPool pool(*s, script.Runner(), FastOptions(dir, 2), fitter.Get());
    ASSERT_TRUE(pool.Start().ok());
    ASSERT_TRUE(WaitFor([&] { return s->CampaignFits(second)->size() == 1; }));
    pool.Notify();  // another look finds nothing left to fit
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    pool.Shutdown();
    EXPECT_TRUE(script.started.empty()) << "nothing was run";
  }
  EXPECT_EQ(fitter.Full(), full_before + 1) << "one full fit, computed once";
  auto stored = s->CampaignFits(second);
  EXPECT_EQ((*stored)[0].status, "final");
  auto fits = CampaignFitsJson(*s, second, fitter.Get());
  EXPECT_EQ((*fits)[0]["status"], "final");
  EXPECT_FALSE((*fits)[0]["quick"].get<bool>());
  EXPECT_TRUE(s->GroupsNeedingFit(std::nullopt)->empty());
  // A fit at start-up also covers the other campaign; FitCompleteGroups then has nothing to do.
  EXPECT_EQ(*FitCompleteGroups(*s, fitter.Get()), 0);
}

// A fake of the fitter with "refine": beta' and beta'' with the error 1 / (points of the fit),
// and, when asked, one amplitude per pressure (at most batch, within the budget): the geometric
// middle of the pressure's widest gap, so that its proposals follow from the finished points.
Fitter FakeRefiningFitter() {
  return [](const std::vector<store::ResultRow>& rows, const FitRequest& r) {
    const double error = 1.0 / static_cast<double>(rows.size());
    nlohmann::json group = {{"mu", rows.front().point.mu},
                            {"omega_hat_over_2pi", rows.front().point.omega_hat_over_2pi},
                            {"N", rows.front().point.N},
                            {"status", r.provisional ? "provisional" : "final"},
                            {"beta_prime", {{"value", 1.0}, {"error", error}}},
                            {"beta_double_prime", {{"value", 1.0}, {"error", error}}}};
    if (!r.refine) return nlohmann::json::array({group});
    std::map<double, std::vector<double>> gammas;
    for (const auto& row : rows) gammas[row.point.pressure_hat].push_back(row.point.gamma0_eff);
    nlohmann::json plan = {{"done", false}, {"why_done", ""}, {"add", nlohmann::json::array()}};
    const int batch = r.refine->batch > 0 ? r.refine->batch : static_cast<int>(gammas.size());
    if (error <= r.refine->target_beta_prime && error <= r.refine->target_beta_double_prime) {
      plan = {{"done", true}, {"why_done", "target reached"}, {"add", nlohmann::json::array()}};
    } else if (r.refine->budget <= 0) {
      plan = {{"done", true}, {"why_done", "budget spent"}, {"add", nlohmann::json::array()}};
    } else {
      for (auto& [p, g] : gammas) {
        if (static_cast<int>(plan["add"].size()) == std::min(batch, r.refine->budget)) break;
        std::sort(g.begin(), g.end());
        std::size_t widest = 0;
        for (std::size_t k = 0; k + 1 < g.size(); ++k) {
          if (g[k + 1] / g[k] > g[widest + 1] / g[widest]) widest = k;
        }
        plan["add"].push_back({{"pressure_hat", p},
                               {"gamma0_eff", std::sqrt(g[widest] * g[widest + 1])},
                               {"reason", "widest gap at P = " + std::to_string(p)}});
      }
    }
    group["refine_plan"] = plan;
    return nlohmann::json::array({group});
  };
}

// 2 pressures x 3 amplitudes; refine to an error of 1/12 with at most 5 jobs, 2 a round: rounds
// of 2, 2 and 1 jobs, then "budget spent" at 11 points (the fake's error 1/11 > 1/12).
std::string RefineSpecText(const std::string& name) {
  nlohmann::json spec = nlohmann::json::parse(SpecText(name, "[1e-3, 2e-3]", "[1e-5, 1e-4, 1e-3]"));
  spec["refine"] = {{"target_error", 1.0 / 12}, {"max_jobs", 5}, {"batch", 2}};
  return spec.dump();
}

bool RefineEnded(store::Store& s, std::int64_t id) {
  auto rounds = s.RefineRounds(id);
  return rounds.ok() && !rounds->empty() && !rounds->back().why_done.empty();
}

// The (P, gamma0) of the jobs the campaign's refine rounds added, with their reasons.
std::vector<std::tuple<double, double, std::string>> RefinePoints(store::Store& s,
                                                                  std::int64_t id) {
  std::vector<std::tuple<double, double, std::string>> out;
  const auto links = s.CampaignRefineLinks(id);
  EXPECT_TRUE(links.ok()) << links.status().ToString();
  if (!links.ok()) return out;
  for (const store::RefineLink& l : *links) {
    const store::Job job = *s.GetJob(l.job_id);
    out.emplace_back(job.point.pressure_hat, job.point.gamma0_eff, l.reason);
  }
  std::sort(out.begin(), out.end());
  return out;
}

TEST(PoolWithFakeRunner, RefineAddsRoundsWithTheirReasonsWithinTheBudget) {
  TempDir dir;
  auto s = Open(dir);
  const auto id = Submit(*s, RefineSpecText("refine"));
  {
    WorkerPool pool(*s, FakeRunner({std::chrono::milliseconds(5), 1}), FastOptions(dir, 2),
                    FakeRefiningFitter());
    ASSERT_TRUE(pool.Start().ok());
    ASSERT_TRUE(WaitFor([&] { return RefineEnded(*s, id); }, 30));
    ASSERT_TRUE(WaitFinished(*s, id));
  }
  const auto rounds = *s->RefineRounds(id);
  ASSERT_EQ(rounds.size(), 4u);
  const std::vector<std::int64_t> added = {2, 2, 1, 0}, fitted = {6, 8, 10, 11};
  for (std::size_t i = 0; i < rounds.size(); ++i) {
    EXPECT_EQ(rounds[i].round, static_cast<int>(i) + 1);
    EXPECT_EQ(rounds[i].jobs_added, added[i]) << "round " << i + 1;
    EXPECT_EQ(rounds[i].fit_jobs, fitted[i]) << "round " << i + 1;
  }
  EXPECT_EQ(rounds.back().why_done, "budget spent");
  EXPECT_EQ(s->Summarize(id)->shear_counts.done, 11);
  const auto links = *s->CampaignRefineLinks(id);
  ASSERT_EQ(links.size(), 5u);
  for (const store::RefineLink& l : links) {
    EXPECT_EQ(l.reason.rfind("refine round " + std::to_string(l.round) + ": widest gap", 0), 0u)
        << l.reason;
    const auto job = JobStatus(*s, l.job_id);
    ASSERT_TRUE(job.ok());
    EXPECT_EQ((*job)["added_by_refine"][0]["reason"], l.reason);
  }
  const auto fit = nlohmann::json::parse((*s->CampaignFits(id))[0].fit_json);
  EXPECT_EQ(fit["refine"]["jobs"], 11);
  EXPECT_EQ(fit["refine"]["jobs_added"], 5);
  EXPECT_EQ(fit["refine"]["rounds"], 3);
  EXPECT_TRUE(fit["refine"]["done"].get<bool>());
  EXPECT_EQ(fit["refine"]["why_done"], "budget spent");
  EXPECT_FALSE(fit.contains("refine_plan"));
  const auto status = CampaignStatus(*s, id);
  ASSERT_TRUE(status.ok());
  EXPECT_EQ((*status)["refine"]["jobs_added"], 5);
  EXPECT_EQ((*status)["refine"]["groups"][0]["why_done"], "budget spent");
  // A spec without "refine" has no rounds and no refine status.
  const auto plain = Submit(*s, SpecText("plain", "[1e-3]", "[1e-5]"));
  EXPECT_TRUE((*CampaignStatus(*s, plain))["refine"].is_null());
}

// A fake of the fitter that asks for packings: while the budget (in jobs) lasts, one a round at
// the first pressure's smallest amplitude, a seed above those measured there.
Fitter FakePackingFitter(std::vector<RefineAsk>* asks) {
  return [asks](const std::vector<store::ResultRow>& rows, const FitRequest& r) {
    nlohmann::json group = {{"mu", rows.front().point.mu},
                            {"omega_hat_over_2pi", rows.front().point.omega_hat_over_2pi},
                            {"N", rows.front().point.N},
                            {"status", r.provisional ? "provisional" : "final"},
                            {"beta_prime", {{"value", 1.0}, {"error", 0.5}}},
                            {"beta_double_prime", {{"value", 1.0}, {"error", 0.5}}}};
    if (!r.refine) return nlohmann::json::array({group});
    asks->push_back(*r.refine);
    double p = INFINITY, g = INFINITY;
    for (const auto& row : rows) p = std::min(p, row.point.pressure_hat);
    for (const auto& row : rows) {
      if (row.point.pressure_hat == p) g = std::min(g, row.point.gamma0_eff);
    }
    std::int64_t seed = 0;
    for (const auto& row : rows) {
      if (row.point.pressure_hat == p && row.point.gamma0_eff == g) {
        seed = std::max(seed, row.point.seed);
      }
    }
    nlohmann::json plan = {
        {"done", true}, {"why_done", "budget spent"}, {"add", nlohmann::json::array()}};
    if (r.refine->budget >= 1) {
      plan = {{"done", false},
              {"why_done", ""},
              {"add",
               {{{"pressure_hat", p},
                 {"gamma0_eff", g},
                 {"seed", static_cast<std::uint64_t>(seed + 1)},
                 {"reason", "a packing at P = " + std::to_string(p)}}}}};
    }
    group["refine_plan"] = plan;
    return nlohmann::json::array({group});
  };
}

// Seeds [1, 2]: an amplitude would cost 2 jobs, a packing costs 1. The fitter is asked with the
// budget in jobs (3) and the cost of an amplitude (2); each packing adds one job, with its seed.
TEST(PoolWithFakeRunner, RefineAddsAPackingAsOneJobWithItsNewSeed) {
  TempDir dir;
  auto s = Open(dir);
  nlohmann::json spec =
      nlohmann::json::parse(SpecText("packings", "[1e-3, 2e-3]", "[1e-5, 1e-4]", "[1, 2]"));
  spec["refine"] = {{"target_error", 0.01}, {"max_jobs", 3}};
  const auto id = Submit(*s, spec.dump());
  std::vector<RefineAsk> asks;
  {
    WorkerPool pool(*s, FakeRunner({std::chrono::milliseconds(5), 1}), FastOptions(dir, 1),
                    FakePackingFitter(&asks));  // one worker: the fitter's calls one at a time
    ASSERT_TRUE(pool.Start().ok());
    ASSERT_TRUE(WaitFor([&] { return RefineEnded(*s, id); }, 30));
    ASSERT_TRUE(WaitFinished(*s, id));
  }
  ASSERT_GE(asks.size(), 1u);
  EXPECT_EQ(asks.front().budget, 3);
  EXPECT_EQ(asks.front().jobs_per_amplitude, 2);
  const auto links = *s->CampaignRefineLinks(id);
  ASSERT_EQ(links.size(), 3u);
  std::vector<std::int64_t> seeds;
  for (const store::RefineLink& l : links) {
    const store::Job job = *s->GetJob(l.job_id);
    EXPECT_EQ(job.point.pressure_hat, 1e-3);
    EXPECT_EQ(job.point.gamma0_eff, 1e-5);
    seeds.push_back(job.point.seed);
    EXPECT_NE(l.reason.find("a packing at P"), std::string::npos) << l.reason;
  }
  std::sort(seeds.begin(), seeds.end());
  EXPECT_EQ(seeds, (std::vector<std::int64_t>{3, 4, 5}));
  const auto fit = nlohmann::json::parse((*s->CampaignFits(id))[0].fit_json);
  EXPECT_EQ(fit["refine"]["jobs_added"], 3);
  EXPECT_EQ(fit["refine"]["why_done"], "budget spent");
}

TEST(PoolWithFakeRunner, RefineAddsTheSameJobsWhateverTheWorkersAndAfterARestart) {
  std::vector<std::tuple<double, double, std::string>> expected;
  {
    TempDir dir;
    auto s = Open(dir);
    const auto id = Submit(*s, RefineSpecText("refine"));
    WorkerPool pool(*s, FakeRunner({std::chrono::milliseconds(5), 1}), FastOptions(dir, 1),
                    FakeRefiningFitter());
    ASSERT_TRUE(pool.Start().ok());
    ASSERT_TRUE(WaitFor([&] { return RefineEnded(*s, id); }, 30));
    expected = RefinePoints(*s, id);
  }
  ASSERT_EQ(expected.size(), 5u);
  {
    TempDir dir;
    auto s = Open(dir);
    const auto id = Submit(*s, RefineSpecText("refine"));
    WorkerPool pool(*s, FakeRunner({std::chrono::milliseconds(5), 1}), FastOptions(dir, 4),
                    FakeRefiningFitter());
    ASSERT_TRUE(pool.Start().ok());
    ASSERT_TRUE(WaitFor([&] { return RefineEnded(*s, id); }, 30));
    EXPECT_EQ(RefinePoints(*s, id), expected) << "four workers";
  }
  TempDir dir;
  auto s = Open(dir);
  const auto id = Submit(*s, RefineSpecText("refine"));
  {
    // The grid's jobs finish but no fit is stored: as a process killed after a group's last
    // job completed, before its fit and round were written.
    WorkerPool pool(*s, FakeRunner({std::chrono::milliseconds(5), 1}), FastOptions(dir, 2));
    ASSERT_TRUE(pool.Start().ok());
    ASSERT_TRUE(WaitFinished(*s, id));
  }
  EXPECT_TRUE(s->RefineRounds(id)->empty());
  {
    WorkerPool pool(*s, FakeRunner({std::chrono::milliseconds(5), 1}), FastOptions(dir, 2),
                    FakeRefiningFitter());
    ASSERT_TRUE(pool.Start().ok());
    ASSERT_TRUE(WaitFor([&] { return RefineEnded(*s, id); }, 30));
    ASSERT_TRUE(WaitFinished(*s, id));
  }
  EXPECT_EQ(RefinePoints(*s, id), expected) << "after the restart";
  // Fitting again (a restart, a refit) repeats no round and adds no job.
  EXPECT_EQ(*FitCompleteGroups(*s, FakeRefiningFitter()), 0);
  auto last = s->GetJob(s->CampaignRefineLinks(id)->back().job_id);
  ASSERT_TRUE(UpdateFitsAfterJob(*s, *last, FakeRefiningFitter()).ok());
  EXPECT_EQ(s->RefineRounds(id)->size(), 4u);
  EXPECT_EQ(RefinePoints(*s, id), expected);
  EXPECT_EQ(nlohmann::json::parse((*s->CampaignFits(id))[0].fit_json)["refine"]["why_done"],
            "budget spent");
}

TEST(PoolWithFakeRunner, RecordsTheRunnersNoticesAsEventsAndItsFilesWithTheResult) {
  TempDir dir;
  auto s = Open(dir);
  const auto id = Submit(*s, SpecText("files", "[1e-3]", "[1e-4]"));
  JobRunner r;
  r.prepare = [](const dem::JobParams&, const JobPaths&, const CheckpointPolicy&,
                 const RunControl&) -> base::Result<JobOutput> { return JobOutput{}; };
  r.shear = [](const dem::JobParams& job, const JobPaths& paths, const CheckpointPolicy&,
               const RunControl& control) -> base::Result<JobOutput> {
    control.notice("checkpoint damaged (test); resumed from checkpoint.prev at shear cycle 1");
    const std::string path = paths.job_dir + "/result.json";
    const nlohmann::json result = FakeResult(job);
    std::ofstream(path) << result.dump();
    auto d = DigestFile("result.json", path);
    if (!d.ok()) return d.status();
    return JobOutput{result, {*d}};
  };
  std::vector<std::string> log;
  std::mutex log_mu;
  PoolOptions o = FastOptions(dir, 1);
  o.log = [&](const std::string& line) {
    std::lock_guard<std::mutex> l(log_mu);
    log.push_back(line);
  };
  {
    WorkerPool pool(*s, r, o);
    ASSERT_TRUE(pool.Start().ok());
    ASSERT_TRUE(WaitFinished(*s, id));
  }
  auto done = s->DoneJobs(id);
  ASSERT_TRUE(done.ok());
  ASSERT_EQ(done->size(), 2u);
  const store::DoneJob& shear = (*done)[1];
  ASSERT_EQ(shear.files.size(), 1u);
  EXPECT_EQ(shear.files[0].path, "jobs/" + shear.job.key + "/result.json")
      << "relative to the data directory";
  EXPECT_EQ(shear.files[0].sha256,
            DigestFile("result.json", dir.File("data") + "/" + shear.files[0].path)->sha256);
  EXPECT_EQ(JobJson(shear.job)["result_sha256"], shear.files[0].sha256);
  auto events = s->JobEvents(shear.job.id);
  int notices = 0;
  for (const auto& e : *events) {
    if (e.to_state == "notice") {
      ++notices;
      EXPECT_EQ(e.from_state, "running");
      EXPECT_NE(e.reason.find("resumed from checkpoint.prev"), std::string::npos);
    }
  }
  EXPECT_EQ(notices, 1);
  EXPECT_EQ(s->CampaignNotices(id, 10)->size(), 1u);
  std::lock_guard<std::mutex> l(log_mu);
  EXPECT_TRUE(std::any_of(log.begin(), log.end(), [](const std::string& line) {
    return line.find("checkpoint damaged (test)") != std::string::npos;
  }));
}

// The real engine on 64 grains: what the runner finds on disk before the database knew of it.
TEST(PoolWithEngine, ResultFilesThatFailTheirChecksAreSetAsideRecomputedAndReported) {
  TempDir dir;
  const std::string spec = R"({"name": "engine", "grid": {"pressure_hat": [2e-3],
      "gamma0_eff": [2e-4], "omega_hat_over_2pi": [1e-2], "mu": [1.0]},
      "system": {"N": 64, "seeds": [1]}, "protocol": {"cycles_discard": 1, "cycles_average": 1}})";
  auto run = [&](const std::string& db) {
    auto s = store::Store::Open(dir.File(db));
    EXPECT_TRUE(s.ok());
    const auto id = Submit(**s, spec);
    PoolOptions o = FastOptions(dir, 1);
    {
      WorkerPool pool(**s, EngineRunner(), o);
      EXPECT_TRUE(pool.Start().ok());
      EXPECT_TRUE(WaitFinished(**s, id, 120));
    }
    auto rows = (*s)->CampaignResults(id);
    EXPECT_EQ(rows->size(), 1u);
    auto events = (*s)->JobEvents(rows->front().job_id);
    std::string notices;
    for (const auto& e : *events) {
      if (e.to_state == "notice") notices += e.reason + "\n";
    }
    return std::make_pair(rows->front(), notices);
  };
  const auto [first, none] = run("db1");
  EXPECT_EQ(none, "");
  const fs::path job_dir = fs::path(dir.File("data")) / "jobs" / first.key;
  // The data directory reused with a new database, result.json edited to G' = 999.
  nlohmann::json edited = nlohmann::json::parse(first.result_json);
  edited["storage_modulus"] = 999;
  std::ofstream(job_dir / "result.json") << edited.dump(2) << "\n";
  const auto [second, notices] = run("db2");
  EXPECT_EQ(second.columns.storage_modulus, first.columns.storage_modulus);
  EXPECT_EQ(second.result_json, first.result_json);
  EXPECT_NE(notices.find("result.json does not match its manifest"), std::string::npos) << notices;
  // An empty result.json and no manifest: the job used to fail on every attempt.
  fs::remove(job_dir / "manifest");
  std::ofstream(job_dir / "result.json") << "{}";
  const auto [third, notices3] = run("db3");
  EXPECT_EQ(third.result_json, first.result_json);
  EXPECT_NE(notices3.find("no manifest"), std::string::npos) << notices3;
  // Intact files with a new database: reused, and said so.
  const auto [fourth, notices4] = run("db4");
  EXPECT_EQ(fourth.result_json, first.result_json);
  EXPECT_NE(notices4.find("not computed again"), std::string::npos) << notices4;
}

}  // namespace
}  // namespace gs::pool
