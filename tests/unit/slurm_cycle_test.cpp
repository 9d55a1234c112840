// The Slurm executor's decisions without a cluster: the pure cycle (executor/slurm_cycle.h) from
// tables — a pilot pending, running, completing, requeued, held or ended, called in or not — and
// the executor around it on a real store with a FakeSlurmClient (tests/common/fake_slurm_client.h).
#include "executor/slurm_cycle.h"

#include <gtest/gtest.h>

#include <chrono>
#include <string>
#include <thread>
#include <vector>

#include "common/fake_slurm_client.h"
#include "common/temp_dir.h"
#include "executor/slurm_executor.h"
#include "graph/graph.h"
#include "service/service.h"
#include "spec/spec.h"
#include "store/store.h"

namespace gs::executor {
namespace {

using Kind = Action::Kind;

enum class CallIn { kNone, kRecent, kLongAgo };

struct Row {
  const char* what;
  const char* state;
  const char* reason;
  std::int64_t elapsed_s;
  CallIn call_in;
  bool holds_job;  // the pilot holds a running job of the store
  bool listed;     // squeue lists the pilot
  bool already_cancelled;
  std::int64_t runnable, running;
  bool campaign_cancelled;
  // What is expected.
  const char* slurm_side;  // "" when the pilot is not in the decision's pilots
  const char* daemon_side;
  bool give_back, pending_again;
  bool cancel;
  CancelWhy why;
  int submit;  // pilots submitted
};

void PrintTo(const Row& r, std::ostream* os) {
  *os << r.what;
}

constexpr double kNow = 1000;

Observed ObservedOf(const Row& r) {
  Observed o;
  o.now_s = kNow;
  o.watching_since_s = 0;
  o.config.max_pilots = 4;
  o.config.loops_per_pilot = 1;
  o.config.call_in_bound_s = 60;
  if (r.listed) o.pilots.push_back({"7", 1, r.state, r.reason, r.elapsed_s});
  if (r.call_in == CallIn::kRecent) o.last_call_in["7"] = kNow - 5;
  if (r.call_in == CallIn::kLongAgo) o.last_call_in["7"] = kNow - 100;
  if (r.holds_job) o.held.push_back({11, "slurm:7:node1:99:5#abc", "7"});
  if (r.already_cancelled) o.already_cancelled.insert("7");
  o.campaigns.push_back({1, r.runnable, r.running, r.campaign_cancelled});
  return o;
}

// clang-format off
const Row kRows[] = {
  // what                                state         reason         el   call-in          job    listed cancd  rbl run  ccl  slurm         daemon             back   again  cancel why                               submit
  {"pending, work for it",               "PENDING",    "Resources",   0,   CallIn::kNone,   false, true,  false, 1,  0,   false, "pending",   "never_called_in", false, false, false, CancelWhy::kNothingLeft,       0},
  {"pending, nothing left",              "PENDING",    "Resources",   0,   CallIn::kNone,   false, true,  false, 0,  0,   false, "pending",   "never_called_in", false, false, true,  CancelWhy::kNothingLeft,       0},
  {"pending, campaign cancelled",        "PENDING",    "Priority",    0,   CallIn::kNone,   false, true,  false, 1,  0,   true,  "pending",   "never_called_in", false, false, true,  CancelWhy::kCampaignCancelled, 0},
  {"running 30 s, not called in yet",    "RUNNING",    "None",        30,  CallIn::kNone,   false, true,  false, 1,  0,   false, "running",   "never_called_in", false, false, false, CancelWhy::kNothingLeft,       0},
  {"running 120 s, never called in",     "RUNNING",    "None",        120, CallIn::kNone,   false, true,  false, 1,  0,   false, "running",   "never_called_in", false, false, true,  CancelWhy::kLaunchFailure,     1},
  {"running, called in, idle",           "RUNNING",    "None",        120, CallIn::kRecent, false, true,  false, 1,  0,   false, "running",   "idle",            false, false, false, CancelWhy::kNothingLeft,       0},
  {"running, working",                   "RUNNING",    "None",        120, CallIn::kRecent, true,  true,  false, 0,  1,   false, "running",   "working",         false, false, false, CancelWhy::kNothingLeft,       0},
  {"running, nothing left: exits alone", "RUNNING",    "None",        120, CallIn::kRecent, false, true,  false, 0,  0,   false, "running",   "idle",            false, false, false, CancelWhy::kNothingLeft,       0},
  {"running, silent for long",           "RUNNING",    "None",        900, CallIn::kLongAgo,false, true,  false, 1,  0,   false, "running",   "gone",            false, false, false, CancelWhy::kNothingLeft,       0},
  {"completing, never called in",        "COMPLETING", "None",        120, CallIn::kNone,   false, true,  false, 1,  0,   false, "completing","never_called_in", false, false, false, CancelWhy::kNothingLeft,       1},
  {"completing, holding a job",          "COMPLETING", "None",        120, CallIn::kRecent, true,  true,  false, 0,  1,   false, "completing","working",         false, false, false, CancelWhy::kNothingLeft,       0},
  {"completing, cancelled before",       "COMPLETING", "None",        120, CallIn::kNone,   false, true,  true,  0,  0,   false, "completing","never_called_in", false, false, false, CancelWhy::kNothingLeft,       0},
  {"requeued (BeginTime), held a job",   "PENDING",    "BeginTime",   0,   CallIn::kLongAgo,true,  true,  false, 0,  1,   false, "held",      "working",         true,  true,  true,  CancelWhy::kHeld,              0},
  {"held by a user",                     "PENDING",    "JobHeldUser", 0,   CallIn::kNone,   false, true,  false, 1,  0,   false, "held",      "never_called_in", false, false, true,  CancelWhy::kHeld,              1},
  {"launch failed, requeued held",       "PENDING",    "launch_failed_requeued_held", 0, CallIn::kNone, false, true, false, 1, 0, false, "held", "never_called_in", false, false, true, CancelWhy::kHeld,             1},
  {"REQUEUE_HOLD",                       "REQUEUE_HOLD","None",       0,   CallIn::kNone,   false, true,  false, 1,  0,   false, "held",      "never_called_in", false, false, true,  CancelWhy::kHeld,              1},
  {"held, cancelled before",             "PENDING",    "BeginTime",   0,   CallIn::kNone,   false, true,  true,  1,  0,   false, "held",      "never_called_in", false, false, false, CancelWhy::kNothingLeft,       1},
  {"ended COMPLETED, held a job",        "COMPLETED",  "None",        0,   CallIn::kRecent, true,  true,  false, 0,  1,   false, "",          "",                true,  false, false, CancelWhy::kNothingLeft,       0},
  {"gone from the queue, held a job",    "",           "",            0,   CallIn::kRecent, true,  false, false, 0,  1,   false, "",          "",                true,  false, false, CancelWhy::kNothingLeft,       0},
  {"pending, scancelled before",         "PENDING",    "Resources",   0,   CallIn::kNone,   false, true,  true,  1,  0,   false, "pending",   "never_called_in", false, false, false, CancelWhy::kNothingLeft,       1},
  {"unknown state, holding a job",       "WEIRD",      "None",        0,   CallIn::kRecent, true,  true,  false, 0,  1,   false, "unknown",   "working",         false, false, false, CancelWhy::kNothingLeft,       0},
};
// clang-format on

class CycleTable : public ::testing::TestWithParam<Row> {};

TEST_P(CycleTable, DecidesFromBothSidesOfThePilot) {
  const Row& r = GetParam();
  const Decision d = Decide(ObservedOf(r));
  int give_backs = 0, cancels = 0, submitted = 0;
  for (const Action& a : d.actions) {
    switch (a.kind) {
      case Kind::kGiveBack:
        ++give_backs;
        EXPECT_EQ(a.slurm_job, "7");
        EXPECT_EQ(a.job_id, 11);
        EXPECT_EQ(a.pending_again, r.pending_again);
        break;
      case Kind::kCancel:
        ++cancels;
        EXPECT_EQ(a.slurm_job, "7");
        EXPECT_EQ(a.why, r.why) << CancelWhyName(a.why);
        break;
      case Kind::kSubmit:
        EXPECT_EQ(a.campaign, 1);
        submitted += a.count;
        break;
    }
  }
  EXPECT_EQ(give_backs, r.give_back ? 1 : 0);
  EXPECT_EQ(cancels, r.cancel ? 1 : 0);
  EXPECT_EQ(submitted, r.submit);
  if (std::string(r.slurm_side).empty()) {
    EXPECT_TRUE(d.pilots.empty());
  } else {
    ASSERT_EQ(d.pilots.size(), 1u);
    EXPECT_STREQ(SlurmSideName(d.pilots[0].slurm), r.slurm_side);
    EXPECT_STREQ(DaemonSideName(d.pilots[0].daemon), r.daemon_side);
  }
}

INSTANTIATE_TEST_SUITE_P(Pilots, CycleTable, ::testing::ValuesIn(kRows),
                         [](const ::testing::TestParamInfo<Row>& row) {
                           std::string name;
                           for (const char* c = row.param.what; *c != '\0'; ++c) {
                             name += std::isalnum(static_cast<unsigned char>(*c)) ? *c : '_';
                           }
                           return name;
                         });

Observed Empty() {
  Observed o;
  o.now_s = kNow;
  o.config.max_pilots = 8;
  return o;
}

int SubmittedFor(const Decision& d, std::int64_t campaign) {
  int n = 0;
  for (const Action& a : d.actions) {
    if (a.kind == Kind::kSubmit && a.campaign == campaign) n += a.count;
  }
  return n;
}

TEST(Cycle, PilotsOfKLoopsAreSubmittedForTheJobsDividedByK) {
  Observed o = Empty();
  o.campaigns = {{1, 10, 0, false}};
  o.config.loops_per_pilot = 1;
  EXPECT_EQ(SubmittedFor(Decide(o), 1), 8);  // within max_pilots
  o.config.loops_per_pilot = 2;
  EXPECT_EQ(SubmittedFor(Decide(o), 1), 5);
  o.config.loops_per_pilot = 4;
  EXPECT_EQ(SubmittedFor(Decide(o), 1), 3);  // ceil(10 / 4)
  o.config.loops_per_pilot = 16;
  EXPECT_EQ(SubmittedFor(Decide(o), 1), 1);
  // Running jobs count as needing their pilots: 3 running + 1 runnable in 1 pilot of 4 loops.
  o.config.loops_per_pilot = 4;
  o.campaigns = {{1, 1, 3, false}};
  o.pilots = {{"5", 1, "RUNNING", "None", 30}};
  o.held = {{1, "slurm:5:n:1:2#a", "5"}, {2, "slurm:5:n:1:2#b", "5"}, {3, "slurm:5:n:1:2#c", "5"}};
  EXPECT_EQ(SubmittedFor(Decide(o), 1), 0);
}

TEST(Cycle, TheMaximumHoldsOverAllCampaignsAndHeldPilotsDoNotCount) {
  Observed o = Empty();
  o.config.max_pilots = 3;
  o.campaigns = {{1, 2, 0, false}, {2, 5, 0, false}};
  o.pilots = {{"5", 1, "PENDING", "BeginTime", 0}};  // held: cancelled, not counted
  const Decision d = Decide(o);
  EXPECT_EQ(SubmittedFor(d, 1), 2);
  EXPECT_EQ(SubmittedFor(d, 2), 1);
}

TEST(Cycle, PendingPilotsBeyondTheNeedAreCancelledNewestFirst) {
  Observed o = Empty();
  o.campaigns = {{1, 1, 1, false}};
  o.pilots = {{"20", 1, "RUNNING", "None", 50},
              {"21", 1, "PENDING", "Resources", 0},
              {"22", 1, "PENDING", "Resources", 0},
              {"23", 1, "PENDING", "Resources", 0}};
  o.held = {{9, "slurm:20:n:1:2#a", "20"}};
  std::vector<std::string> cancelled;
  for (const Action& a : Decide(o).actions) {
    if (a.kind == Kind::kCancel) {
      cancelled.push_back(a.slurm_job);
      EXPECT_EQ(a.why, CancelWhy::kSurplus);
    }
  }
  EXPECT_EQ(cancelled, (std::vector<std::string>{"23", "22"}));
}

TEST(Cycle, TheCallInBoundCountsFromWhenThisDaemonStartedWatching) {
  // A daemon restarted 10 s ago: a pilot running 500 s has not had the chance to call it.
  Observed o = Empty();
  o.watching_since_s = kNow - 10;
  o.campaigns = {{1, 1, 0, false}};
  o.pilots = {{"5", 1, "RUNNING", "None", 500}};
  for (const Action& a : Decide(o).actions) EXPECT_NE(a.kind, Kind::kCancel);
  o.watching_since_s = kNow - 61;
  bool failed = false;
  for (const Action& a : Decide(o).actions) {
    failed = failed || (a.kind == Kind::kCancel && a.why == CancelWhy::kLaunchFailure);
  }
  EXPECT_TRUE(failed);
}

TEST(Cycle, AJobIsGivenBackOncePerOwner) {
  Observed o = Empty();
  o.held = {{1, "slurm:5:n:1:2#a", "5"}, {1, "slurm:5:n:1:2#a", "5"}, {2, "slurm:5:n:1:2#b", "5"}};
  int n = 0;
  for (const Action& a : Decide(o).actions) n += a.kind == Kind::kGiveBack;
  EXPECT_EQ(n, 2);
}

// ---- the executor around the cycle, on a real store ----------------------------------------

class Executor : public ::testing::Test {
 protected:
  void SetUp() override {
    auto opened = store::Store::Open(dir_.File("db"));
    ASSERT_TRUE(opened.ok()) << opened.status().ToString();
    store_ = std::move(*opened);
    auto spec = ParseSweepSpec(R"({"name": "c", "grid": {"pressure_hat": [1e-3],
        "gamma0_eff": [1e-3, 2e-3], "omega_hat_over_2pi": [1e-3], "mu": [1.0]},
        "system": {"N": 64, "seeds": [1]}, "protocol": {"cycles_discard": 1, "cycles_average": 1}})");
    ASSERT_TRUE(spec.ok());
    auto submitted = graph::SubmitSpec(*store_, spec.value, 3);
    ASSERT_TRUE(submitted.ok());
    campaign_ = submitted->campaign_id;
  }

  std::unique_ptr<SlurmExecutor> Make(double call_in_bound_s = 60, int loops = 1) {
    SlurmExecutorOptions o;
    o.slurm.log_dir = dir_.File("logs");
    o.slurm.max_jobs = 4;
    o.daemon_tag = "t1";
    o.worker_argv = {"/bin/grainsweep", "worker"};
    o.call_in_bound_s = call_in_bound_s;
    o.loops_per_pilot = loops;
    o.log = [](const std::string&) {};
    return std::make_unique<SlurmExecutor>(
        *store_, o, std::make_unique<testing::FakeSlurmClient>(slurm_, o.slurm));
  }
  std::string Pilot(std::int64_t campaign) const { return slurm::PilotName("t1", campaign); }
  void List(const std::string& id, std::int64_t campaign, const std::string& state,
            const std::string& reason = "None", std::int64_t elapsed = 0) {
    base::MutexLock lock(slurm_.mu);
    slurm_.queue.push_back({id, state, reason, elapsed, Pilot(campaign), ""});
  }

  testing::TempDir dir_;
  std::unique_ptr<store::Store> store_;
  std::int64_t campaign_ = 0;
  testing::FakeSlurm slurm_;
};

TEST_F(Executor, StartRefusesOptionsSlurmRefusesNamingTheFlag) {
  {
    base::MutexLock lock(slurm_.mu);
    slurm_.refusal = "sbatch: error: invalid partition specified: nope";
  }
  auto e = Make();
  base::Status s = e->Start();
  EXPECT_EQ(s.code(), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(s.message().rfind("--slurm-partition: ", 0), 0u) << s.message();
  EXPECT_NE(s.message().find("invalid partition specified: nope"), std::string::npos);
  EXPECT_EQ(slurm_.Submitted(), 0);
}

TEST_F(Executor, StartRefusesWithoutSbatch) {
  {
    base::MutexLock lock(slurm_.mu);
    slurm_.fail["sbatch"] = "cannot run sbatch: No such file or directory";
  }
  base::Status s = Make()->Start();
  EXPECT_EQ(s.code(), base::StatusCode::kNotFound);  // serve exits 2
  EXPECT_NE(s.message().find("cannot run sbatch"), std::string::npos) << s.message();
}

TEST_F(Executor, APilotIsCancelledOnceAndCompletingIsLeftAlone) {
  {
    base::MutexLock lock(slurm_.mu);
    slurm_.cancel_ends_pilots = false;  // scancel takes its time: squeue still lists them
  }
  List("50", campaign_ + 1, "PENDING", "Priority");  // a campaign this store does not have
  List("51", campaign_ + 1, "COMPLETING");
  auto e = Make();
  for (int k = 0; k < 5; ++k) e->Cycle();
  EXPECT_EQ(slurm_.Cancelled(), (std::vector<std::string>{"50"}));
  EXPECT_EQ(e->Snapshot().cancelled, 1);
}

TEST_F(Executor, APilotThatNeverCallsInIsALaunchFailureAndReplaced) {
  auto e = Make(/*call_in_bound_s=*/0.05);
  e->Cycle();
  ASSERT_EQ(slurm_.Submitted(), 1);  // one preparation runnable
  const std::string first = slurm_.Ids().at(0);
  slurm_.Set(first, "RUNNING", "None", 100);
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (e->Snapshot().launch_failures == 0 && std::chrono::steady_clock::now() < until) {
    e->Cycle();
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  const ExecutorSnapshot s = e->Snapshot();
  EXPECT_EQ(s.launch_failures, 1);
  EXPECT_EQ(slurm_.Cancelled(), (std::vector<std::string>{first}));
  EXPECT_EQ(slurm_.Submitted(), 2);
  EXPECT_EQ(s.submitted, 2);
  e->Cycle();  // the replacement, seen in the queue
  const nlohmann::json j = SnapshotJson(e->Snapshot());
  EXPECT_EQ(j["launch_failures"], 1);
  EXPECT_EQ(j["pilot_states"]["pending/never_called_in"], 1);
}

TEST_F(Executor, APilotThatCalledInIsNoLaunchFailure) {
  auto e = Make(/*call_in_bound_s=*/0.5);
  e->Cycle();
  const std::string first = slurm_.Ids().at(0);
  slurm_.Set(first, "RUNNING", "None", 100);
  e->CalledIn("slurm:" + first + ":node1:123:456");
  e->Cycle();
  EXPECT_EQ(e->Snapshot().launch_failures, 0);
  EXPECT_EQ(e->Snapshot().states.at("running/idle"), 1);
  EXPECT_TRUE(slurm_.Cancelled().empty());
  e->CalledIn("worker:laptop:1:2");  // outside Slurm: ignored
}

TEST_F(Executor, AHeldPilotIsCancelledAndSubmittedAfresh) {
  auto e = Make();
  e->Cycle();
  const std::string first = slurm_.Ids().at(0);
  slurm_.Set(first, "PENDING", "BeginTime");
  e->Cycle();
  EXPECT_EQ(slurm_.Cancelled(), (std::vector<std::string>{first}));
  EXPECT_EQ(slurm_.Submitted(), 2);
}

TEST_F(Executor, FailedCallsAreCountedByCommandAndShownInHealthAndMetrics) {
  {
    base::MutexLock lock(slurm_.mu);
    slurm_.fail["squeue"] = "squeue: error: Unable to contact slurm controller";
  }
  auto e = Make();
  e->Cycle();
  e->Cycle();
  {
    base::MutexLock lock(slurm_.mu);
    slurm_.fail.erase("squeue");
    slurm_.fail["sbatch"] = "sbatch: error: Batch job submission failed";
  }
  e->Cycle();
  const ExecutorSnapshot s = e->Snapshot();
  EXPECT_EQ(s.failed_calls.at("squeue"), 2);
  EXPECT_EQ(s.failed_calls.at("sbatch"), 1);
  const nlohmann::json j = SnapshotJson(s);
  auto health = service::Health(*store_, nullptr, j);
  ASSERT_TRUE(health.ok());
  EXPECT_EQ((*health)["status"], "degraded");
  auto metrics = service::Metrics(*store_, nullptr, j);
  ASSERT_TRUE(metrics.ok());
  EXPECT_NE(metrics->find("grainsweep_slurm_failed_calls_total{command=\"squeue\"} 2"),
            std::string::npos)
      << *metrics;
  EXPECT_NE(metrics->find("grainsweep_slurm_failed_calls_total{command=\"sbatch\"} 1"),
            std::string::npos);
  EXPECT_NE(metrics->find("grainsweep_slurm_launch_failures_total 0"), std::string::npos);
}

TEST_F(Executor, PilotStatesReachTheMetrics) {
  auto e = Make();
  e->Cycle();
  e->Cycle();
  auto metrics = service::Metrics(*store_, nullptr, SnapshotJson(e->Snapshot()));
  ASSERT_TRUE(metrics.ok());
  EXPECT_NE(metrics->find(
                "grainsweep_slurm_pilot_states{slurm=\"pending\",daemon=\"never_called_in\"} 1"),
            std::string::npos)
      << *metrics;
}

}  // namespace
}  // namespace gs::executor
