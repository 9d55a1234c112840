// The Slurm vocabulary without a cluster: the sbatch line, what squeue and sacct print and what
// their states mean, time limits and --slurm-extra, and the command runner's deadline. The same
// calls against a real cluster are in tests/e2e/slurm_e2e_test.cpp.
#include "slurm/slurm.h"

#include <gtest/gtest.h>

#include <chrono>

#include "slurm/command.h"

namespace gs::slurm {
namespace {

using std::chrono::milliseconds;

TEST(SlurmTimeLimit, ReadsEverySyntaxSlurmAccepts) {
  EXPECT_EQ(ParseTimeLimit("90"), 90 * 60);
  EXPECT_EQ(ParseTimeLimit("5:30"), 5 * 60 + 30);
  EXPECT_EQ(ParseTimeLimit("02:00:00"), 7200);
  EXPECT_EQ(ParseTimeLimit("1-0"), 86400);
  EXPECT_EQ(ParseTimeLimit("1-2:30"), 86400 + 2 * 3600 + 30 * 60);
  EXPECT_EQ(ParseTimeLimit("2-01:00:05"), 2 * 86400 + 3600 + 5);
  for (const char* bad : {"", "abc", "1:2:3:4", "-5", "1-", "1-2:3:4:5", "UNLIMITED", "1.5"}) {
    EXPECT_FALSE(ParseTimeLimit(bad).has_value()) << bad;
  }
}

TEST(SlurmOptions, EveryProblemNamesItsFlag) {
  SlurmOptions o;
  o.log_dir = "/tmp";
  EXPECT_TRUE(ValidateOptions(o).ok());
  auto message = [&](SlurmOptions bad) { return ValidateOptions(bad).message(); };
  SlurmOptions t = o;
  t.time_limit = "two hours";
  EXPECT_NE(message(t).find("--slurm-time"), std::string::npos);
  t.time_limit = "1";  // 60 s, less than the 120 s warning
  EXPECT_NE(message(t).find("leaves no time"), std::string::npos);
  SlurmOptions m = o;
  m.max_jobs = 0;
  EXPECT_NE(message(m).find("--slurm-max-jobs"), std::string::npos);
  SlurmOptions p = o;
  p.partition = "--wrap=rm";
  EXPECT_NE(message(p).find("--slurm-partition"), std::string::npos);
  SlurmOptions e = o;
  e.extra = {"--mem=2G", "--job-name=x"};
  EXPECT_NE(message(e).find("--job-name is set by grainsweep"), std::string::npos);
}

TEST(SlurmExtra, SplitsLikeAShell) {
  auto a = SplitArguments(R"(--mem=2G  --constraint="a b" --comment='it''s' x\ y "q\"q")");
  ASSERT_TRUE(a.ok()) << a.status().message();
  EXPECT_EQ(*a, (std::vector<std::string>{"--mem=2G", "--constraint=a b", "--comment=its", "x y",
                                          "q\"q"}));
  EXPECT_TRUE(SplitArguments("").value().empty());
  EXPECT_EQ(SplitArguments("--x='open").status().code(), base::StatusCode::kInvalidArgument);
}

TEST(SlurmPilots, NamesCarryTheDaemonAndTheCampaign) {
  EXPECT_EQ(PilotName("a1b2", 17), "gs-a1b2-c17");
  EXPECT_EQ(CampaignOfPilot("a1b2", "gs-a1b2-c17"), 17);
  EXPECT_FALSE(CampaignOfPilot("a1b2", "gs-zzzz-c17").has_value());  // another daemon's
  EXPECT_FALSE(CampaignOfPilot("a1b2", "gs-a1b2-cx").has_value());
  EXPECT_FALSE(CampaignOfPilot("a1b2", "my-job").has_value());
}

TEST(SlurmPilots, TheSbatchLineExecsTheWorkerAndWarnsBeforeTheLimit) {
  SlurmOptions o;
  o.partition = "short";
  o.account = "phys";
  o.time_limit = "02:00:00";
  o.extra = {"--mem=2G"};
  o.log_dir = "/data/slurm";
  const auto argv =
      SbatchArgv(o, "gs-t-c3", {"/opt/gs/grainsweep", "worker", "--server", "http://h:1"});
  const std::vector<std::string> expected = {
      "sbatch",
      "--parsable",
      "--job-name=gs-t-c3",
      "--requeue",
      "--signal=B:USR1@120",
      "--output=/data/slurm/%x-%j.out",
      "--partition=short",
      "--account=phys",
      "--time=02:00:00",
      "--mem=2G",
      "--wrap=exec /opt/gs/grainsweep worker --server http://h:1"};
  EXPECT_EQ(argv, expected);
  const auto array = SbatchArgv(o, "gs-t-c3", {"w"}, 4);
  EXPECT_NE(std::find(array.begin(), array.end(), "--array=0-3%4"), array.end());
  EXPECT_NE(std::find(array.begin(), array.end(), "--output=/data/slurm/%x-%A_%a.out"),
            array.end());
}

TEST(SlurmPilots, SbatchAnswersAreAnIdOrSbatchsOwnWords) {
  EXPECT_EQ(ParseSbatch({0, "1234\n", ""}).value(), "1234");
  EXPECT_EQ(ParseSbatch({0, "1234;cluster2\n", ""}).value(), "1234");
  const auto refused = ParseSbatch({1, "", "sbatch: error: invalid partition specified: nope\n"});
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find("invalid partition specified: nope"),
            std::string::npos);
  EXPECT_FALSE(ParseSbatch({0, "Submitted batch job\n", ""}).ok());
}

TEST(SlurmQueue, ReadsOneLinePerJobOrArrayTask) {
  const CommandOutput out{0,
                          "12|RUNNING|None|gs-t-c3|node07\n"
                          "13_2|PENDING|Resources|gs-t-c3|\n"
                          "14|PENDING|BeginTime|odd|name|n/a\n",
                          ""};
  const auto q = ParseSqueue(out);
  ASSERT_TRUE(q.ok()) << q.status().message();
  ASSERT_EQ(q->size(), 3u);
  EXPECT_EQ((*q)[0].job_id, "12");
  EXPECT_EQ((*q)[0].node, "node07");
  EXPECT_EQ((*q)[1].job_id, "13_2");
  EXPECT_EQ((*q)[1].reason, "Resources");
  EXPECT_EQ((*q)[1].node, "");
  EXPECT_EQ((*q)[2].name, "odd|name");
  EXPECT_EQ((*q)[2].node, "");
  EXPECT_TRUE(ParseSqueue({0, "", ""}).value().empty());  // nothing queued
}

TEST(SlurmQueue, AFailedOrGarbledAnswerIsAnErrorNotAnEmptyQueue) {
  // Read as "no pilots", a controller that does not answer would make every job look lost.
  EXPECT_FALSE(
      ParseSqueue({1, "", "slurm_load_jobs error: Unable to contact slurm controller"}).ok());
  EXPECT_FALSE(ParseSqueue({0, "garbage\n", ""}).ok());
  // On one line, as the health route and the page show it.
  EXPECT_EQ(ParseSqueue({1, "", "squeue: error: a\n  squeue: error: b \n\n"}).status().message(),
            "squeue failed: squeue: error: a; squeue: error: b");
}

TEST(SlurmAccounting, ReadsTheTextOutputAndSaysWhenThereIsNone) {
  const auto a = ParseSacct({0, "18|FAILED|3:0\n19|CANCELLED by 0|0:15\n", ""});
  ASSERT_TRUE(a.ok());
  ASSERT_EQ(a->size(), 2u);
  EXPECT_EQ((*a)[0].exit_code, "3:0");
  EXPECT_EQ(PhaseOf((*a)[1].state), Phase::kEnded);
  EXPECT_EQ(ParseSacct({1, "", "Slurm accounting storage is disabled\n"}).status().code(),
            base::StatusCode::kFailedPrecondition);
  EXPECT_EQ(SacctArgv({"1", "2_3"}),
            (std::vector<std::string>{"sacct", "-n", "-P", "-X", "-j", "1,2_3", "-o",
                                      "JobID,State,ExitCode"}));
}

TEST(SlurmStates, PreemptedAndRequeuedArePendingNotEnded) {
  for (const char* s : {"PENDING", "REQUEUED", "REQUEUE_HOLD", "PREEMPTED", "CONFIGURING"}) {
    EXPECT_EQ(PhaseOf(s), Phase::kPending) << s;
  }
  for (const char* s : {"RUNNING", "COMPLETING", "SUSPENDED"})
    EXPECT_EQ(PhaseOf(s), Phase::kRunning) << s;
  for (const char* s :
       {"COMPLETED", "FAILED", "TIMEOUT", "NODE_FAIL", "OUT_OF_MEMORY", "CANCELLED by 0"}) {
    EXPECT_EQ(PhaseOf(s), Phase::kEnded) << s;
  }
  EXPECT_EQ(PhaseOf(""), Phase::kUnknown);
  EXPECT_EQ(PhaseOf("SOMETHING_NEW"), Phase::kUnknown);
  EXPECT_EQ(EndReason("TIMEOUT"), "the Slurm job reached its time limit");
  EXPECT_EQ(EndReason("OUT_OF_MEMORY"), "the Slurm job ran out of memory");
  EXPECT_EQ(EndReason("NODE_FAIL"), "the Slurm job's node failed");
  EXPECT_EQ(EndReason("CANCELLED by 0"), "the Slurm job was cancelled");
  EXPECT_EQ(EndReason("FAILED", "3:0"), "the Slurm job ended in state FAILED (exit code 3:0)");
  EXPECT_EQ(EndReason("COMPLETED"), "");
}

TEST(Command, CapturesOutputAndExitStatus) {
  const auto r = RunCommand({"sh", "-c", "echo out; echo err >&2; exit 3"}, milliseconds(5000));
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_EQ(r->exit_code, 3);
  EXPECT_EQ(r->out, "out\n");
  EXPECT_EQ(r->err, "err\n");
}

TEST(Command, AProgramPastItsDeadlineIsKilledWithItsChildren) {
  const auto start = std::chrono::steady_clock::now();
  const auto r = RunCommand({"sh", "-c", "sleep 30 & sleep 30"}, milliseconds(300));
  const auto took = std::chrono::steady_clock::now() - start;
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), base::StatusCode::kIOError);
  EXPECT_NE(r.status().message().find("did not finish"), std::string::npos);
  EXPECT_LT(took, std::chrono::seconds(5));  // generous: the deadline is 0.3 s
}

TEST(Command, AMissingProgramIsNotFound) {
  const auto r = RunCommand({"no-such-program-gs"}, milliseconds(1000));
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), base::StatusCode::kNotFound);
  EXPECT_EQ(CommandLine({"a", "b c", "it's"}), "a 'b c' 'it'\\''s'");
}

}  // namespace
}  // namespace gs::slurm
