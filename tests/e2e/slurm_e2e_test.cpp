// The Slurm commands against a real single-node cluster (../shared/slurm/start-slurm.sh, started
// by scripts/test.sh when SLURM_CONF is not set): a pilot is submitted, found by its name in one
// squeue call, running on a node, and cancelled; an array's tasks are listed one by one.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <thread>

#include "common/process.h"
#include "common/temp_dir.h"
#include "slurm/slurm.h"

namespace gs::slurm {
namespace {

using namespace std::chrono_literals;

class SlurmCluster : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_NE(std::getenv("SLURM_CONF"), nullptr)
        << "no Slurm cluster: run eval \"$(../shared/slurm/start-slurm.sh)\" first "
           "(scripts/test.sh does)";
    options_.log_dir = dir_.File("");
    options_.time_limit = "10";
    tag_ = "t" + std::to_string(::getpid());
  }

  // The entries of this test's pilots once `done` holds for them, polling squeue (10 s at most).
  template <class Pred>
  std::vector<QueueEntry> WaitFor(SlurmClient& client, Pred done) {
    std::vector<QueueEntry> mine;
    for (auto until = std::chrono::steady_clock::now() + 10s;
         std::chrono::steady_clock::now() < until; std::this_thread::sleep_for(200ms)) {
      auto q = client.Queue();
      if (!q.ok()) continue;
      mine.clear();
      for (const QueueEntry& e : *q) {
        if (CampaignOfPilot(tag_, e.name)) mine.push_back(e);
      }
      if (done(mine)) break;
    }
    return mine;
  }

  gs::testing::TempDir dir_{"gs-slurm"};
  SlurmOptions options_;
  std::string tag_;
};

TEST_F(SlurmCluster, APilotIsSubmittedFoundByItsNameRunningAndCancelled) {
  ASSERT_TRUE(ValidateOptions(options_).ok());
  CommandSlurmClient client(options_);
  const std::string marker = dir_.File("ran");
  auto id = client.Submit(PilotName(tag_, 7),
                          {"sh", "-c", "echo \"$SLURM_JOB_NAME\" > " + marker + "; sleep 60"});
  ASSERT_TRUE(id.ok()) << id.status().message();
  auto running = WaitFor(client, [](const std::vector<QueueEntry>& m) {
    return m.size() == 1 && PhaseOf(m[0].state) == Phase::kRunning;
  });
  ASSERT_EQ(running.size(), 1u);
  EXPECT_EQ(running[0].job_id, *id);
  EXPECT_EQ(CampaignOfPilot(tag_, running[0].name), 7);
  EXPECT_FALSE(running[0].node.empty());
  for (int k = 0; k < 50 && gs::testing::ReadFile(marker).empty(); ++k)
    std::this_thread::sleep_for(100ms);
  EXPECT_EQ(gs::testing::ReadFile(marker), PilotName(tag_, 7) + "\n");  // the wrapped command ran
  ASSERT_TRUE(client.Cancel({*id}).ok());
  auto after = WaitFor(client, [](const std::vector<QueueEntry>& m) {
    for (const QueueEntry& e : m) {
      if (PhaseOf(e.state) != Phase::kEnded) return false;
    }
    return true;
  });
  for (const QueueEntry& e : after) EXPECT_EQ(PhaseOf(e.state), Phase::kEnded) << e.state;
  EXPECT_TRUE(client.Cancel({*id}).ok());  // once more: the job is gone, which is no error
}

// The pilot's batch script hands its program every argument as given, whatever a shell would
// make of it, run by Slurm from a directory where the globs match.
TEST_F(SlurmCluster, ArgumentsAShellWouldExpandReachThePilotByteForByte) {
  std::ofstream(dir_.File("dA")) << "a file a glob would find";
  options_.extra = {"--chdir=" + dir_.File("")};
  const std::vector<std::string> words = {
      "d[0-9A] {x} $HOME 'q' \"dq\" *", "d[0-9A]",    "{a,b}", "$(id) `id`", "a\tb  c", "", "-n",
      "\xc3\xbc\xe6\x97\xa5",           "back\\slash"};
  std::vector<std::string> argv = {"/usr/bin/printf", "[%s]\n"};
  argv.insert(argv.end(), words.begin(), words.end());
  CommandSlurmClient client(options_);
  auto id = client.Submit(PilotName(tag_, 10), argv);
  ASSERT_TRUE(id.ok()) << id.status().message();
  std::string expected;
  for (const std::string& w : words) expected += "[" + w + "]\n";
  const std::string out = dir_.File(PilotName(tag_, 10) + "-" + *id + ".out");
  for (auto until = std::chrono::steady_clock::now() + 30s;
       std::chrono::steady_clock::now() < until && gs::testing::ReadFile(out) != expected;
       std::this_thread::sleep_for(200ms)) {
  }
  EXPECT_EQ(gs::testing::ReadFile(out), expected)
      << gs::testing::ReadFile(PilotScriptPath(options_, PilotName(tag_, 10)));
}

TEST_F(SlurmCluster, AnArraysTasksAreListedByTaskAndCancelledTogether) {
  CommandSlurmClient client(options_);
  auto id = client.Submit(PilotName(tag_, 8), {"sleep", "60"}, 2);
  ASSERT_TRUE(id.ok()) << id.status().message();
  auto tasks = WaitFor(client, [](const std::vector<QueueEntry>& m) { return m.size() == 2; });
  ASSERT_EQ(tasks.size(), 2u);
  for (const QueueEntry& e : tasks) EXPECT_EQ(e.job_id.rfind(*id + "_", 0), 0u) << e.job_id;
  ASSERT_TRUE(client.Cancel({*id}).ok());
  auto gone = WaitFor(client, [](const std::vector<QueueEntry>& m) {
    for (const QueueEntry& e : m) {
      if (PhaseOf(e.state) != Phase::kEnded) return false;
    }
    return true;
  });
  for (const QueueEntry& e : gone) EXPECT_EQ(PhaseOf(e.state), Phase::kEnded) << e.state;
}

TEST_F(SlurmCluster, ARefusedSubmissionSaysWhy) {
  options_.partition = "no-such-partition";
  CommandSlurmClient client(options_);
  auto id = client.Submit(PilotName(tag_, 9), {"true"});
  ASSERT_FALSE(id.ok());
  EXPECT_NE(id.status().message().find("sbatch refused the pilot"), std::string::npos);
  EXPECT_NE(id.status().message().find("partition"), std::string::npos) << id.status().message();
}

TEST_F(SlurmCluster, AccountingIsUnknownRatherThanAFailureWithoutADatabase) {
  CommandSlurmClient client(options_);
  auto a = client.Accounting({"1"});
  // This cluster runs without slurmdbd: sacct refuses, and that is reported as such.
  ASSERT_FALSE(a.ok());
  EXPECT_EQ(a.status().code(), base::StatusCode::kFailedPrecondition) << a.status().message();
}

}  // namespace
}  // namespace gs::slurm
