// The Slurm vocabulary without a cluster: the pilot's batch script and sbatch line, the shell
// quoting of both (checked by a real /bin/sh and bash), what squeue and sacct print and what
// their states mean, time limits and --slurm-extra, and the command runner's deadline. The same
// calls against a real cluster are in tests/e2e/slurm_e2e_test.cpp.
#include "slurm/slurm.h"

#include <gtest/gtest.h>
#include <stdlib.h>
#include <sys/stat.h>

#include <chrono>
#include <filesystem>
#include <fstream>

#include "base/durable_file.h"
#include "common/temp_dir.h"
#include "slurm/command.h"

namespace gs::slurm {
namespace {

using std::chrono::milliseconds;

// Words a shell would expand, split or read as something else, each on its own and together.
const std::vector<std::string> kHostileWords = {"[",
                                                "]",
                                                "{",
                                                "}",
                                                "{a,b}",
                                                "{x}",
                                                "d[0-9A]",
                                                "*",
                                                "?",
                                                "$",
                                                "$HOME",
                                                "${HOME}",
                                                "$(id)",
                                                "\\",
                                                "\\n",
                                                "`",
                                                "`id`",
                                                "'",
                                                "''",
                                                "it's",
                                                "\"",
                                                "\"dq\"",
                                                "a b",
                                                " lead",
                                                "trail ",
                                                "a\tb",
                                                "\t",
                                                "a\nb",
                                                "\n",
                                                "x\n",
                                                "",
                                                "-",
                                                "-n",
                                                "-e",
                                                "--data=x",
                                                "~",
                                                "~root",
                                                "#x",
                                                "a#b",
                                                "!",
                                                "!!",
                                                ";",
                                                "&",
                                                "|",
                                                "<",
                                                ">",
                                                "(",
                                                ")",
                                                "A=1",
                                                "%1",
                                                "\xc3\xbc\xe6\x97\xa5",
                                                "d[0-9A] {x} $HOME 'q' \"dq\" *",
                                                "plain-word_1.2/x:y,z+w@h"};

// A directory where the globs above would match something: "dA", "x", "q".
class ShellDir {
 public:
  ShellDir() {
    for (const char* name : {"dA", "x", "q", "lead"}) std::ofstream(dir_.File(name)) << name;
  }
  std::string File(const std::string& name) const { return dir_.File(name); }
  // `line` run by `shell -c` in this directory.
  std::string Run(const std::string& shell, const std::string& line) const {
    auto r = RunCommand({shell, "-c", "cd \"$1\" && " + line, shell, dir_.File("")},
                        milliseconds(10000));
    EXPECT_TRUE(r.ok()) << r.status().message();
    if (!r.ok()) return "";
    EXPECT_EQ(r->exit_code, 0) << line << "\n" << r->err;
    return r->out;
  }

 private:
  gs::testing::TempDir dir_{"gs-shell"};
};

// A program that prints its arguments each followed by a NUL (so that newlines show too).
std::string WriteArgvDumper(const std::string& path) {
  std::ofstream(path) << "#!/bin/sh\nfor a in \"$@\"; do printf '%s\\0' \"$a\"; done\n";
  std::filesystem::permissions(path, std::filesystem::perms::owner_all);
  return path;
}

std::vector<std::string> SplitNul(const std::string& out) {
  std::vector<std::string> words;
  for (std::size_t start = 0; start < out.size();) {
    const std::size_t end = out.find('\0', start);
    words.push_back(out.substr(start, end - start));
    start = end + 1;
  }
  return words;
}

TEST(ShellQuote, EveryWordComesBackFromARealShellByteForByte) {
  ShellDir dir;
  for (const char* shell : {"/bin/sh", "/bin/bash"}) {
    for (const std::string& w : kHostileWords) {
      EXPECT_EQ(dir.Run(shell, "printf '%s\\n' " + ShellQuote(w)), w + "\n")
          << shell << " word [" << w << "] quoted as " << ShellQuote(w);
    }
  }
}

TEST(ShellQuote, PlainWordsStayReadableAndTheRestAreSingleQuoted) {
  EXPECT_EQ(ShellQuote("/opt/gs/grainsweep"), "/opt/gs/grainsweep");
  EXPECT_EQ(ShellQuote("--server=http://h:8321"), "'--server=http://h:8321'");  // '=' is quoted
  EXPECT_EQ(ShellQuote(""), "''");
  EXPECT_EQ(ShellQuote("it's"), "'it'\\''s'");
  EXPECT_EQ(ShellQuote("d[0-9A]"), "'d[0-9A]'");
  EXPECT_EQ(ShellQuote("\xc3\xbc"), "'\xc3\xbc'");  // bytes past ASCII are quoted, not judged
}

TEST(ShellQuote, ACommandLineRunsAsItsArgv) {
  ShellDir dir;
  std::filesystem::create_directory(dir.File("bin [x] $y"));
  std::vector<std::string> argv = {WriteArgvDumper(dir.File("bin [x] $y/dump args"))};
  argv.insert(argv.end(), kHostileWords.begin(), kHostileWords.end());
  for (const char* shell : {"/bin/sh", "/bin/bash"}) {
    EXPECT_EQ(SplitNul(dir.Run(shell, CommandLine(argv))),
              std::vector<std::string>(argv.begin() + 1, argv.end()))
        << shell << ": " << CommandLine(argv);
  }
}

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
  e.extra = {"--wrap=hostname"};
  EXPECT_NE(message(e).find("--slurm-setup"), std::string::npos) << message(e);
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

TEST(SlurmPilots, TheSbatchLineRunsThePilotScriptAndWarnsBeforeTheLimit) {
  SlurmOptions o;
  o.partition = "short";
  o.account = "phys";
  o.time_limit = "02:00:00";
  o.extra = {"--mem=2G"};
  o.log_dir = "/data/slurm";
  EXPECT_EQ(PilotScriptPath(o, "gs-t-c3"), "/data/slurm/gs-t-c3.sh");
  const auto argv = SbatchArgv(o, "gs-t-c3", "/data/slurm/gs-t-c3.sh");
  const std::vector<std::string> expected = {"sbatch",
                                             "--parsable",
                                             "--job-name=gs-t-c3",
                                             "--requeue",
                                             "--signal=B:USR1@120",
                                             "--output=/data/slurm/%x-%j.out",
                                             "--partition=short",
                                             "--account=phys",
                                             "--time=02:00:00",
                                             "--mem=2G",
                                             "/data/slurm/gs-t-c3.sh"};
  EXPECT_EQ(argv, expected);
  const auto array = SbatchArgv(o, "gs-t-c3", "/data/slurm/gs-t-c3.sh", 4);
  EXPECT_NE(std::find(array.begin(), array.end(), "--array=0-3%4"), array.end());
  EXPECT_NE(std::find(array.begin(), array.end(), "--output=/data/slurm/%x-%A_%a.out"),
            array.end());
}

TEST(SlurmPilots, ResourcesByNameAndCpusPerPilotReachSbatch) {
  SlurmOptions o;
  o.log_dir = "/data/slurm";
  o.mem = "4G";
  o.qos = "long";
  o.constraint = "skylake&ib";
  o.gres = "gpu:1";
  o.cpus_per_pilot = 8;
  const auto argv = SbatchArgv(o, "gs-t-c3", "/data/slurm/gs-t-c3.sh");
  for (const char* want :
       {"--mem=4G", "--qos=long", "--constraint=skylake&ib", "--gres=gpu:1", "--cpus-per-task=8"}) {
    EXPECT_NE(std::find(argv.begin(), argv.end(), want), argv.end()) << want;
  }
  EXPECT_EQ(argv.back(), "/data/slurm/gs-t-c3.sh");
  o.exclusive = true;
  const auto whole = SbatchArgv(o, "gs-t-c3", "/data/slurm/gs-t-c3.sh");
  EXPECT_NE(std::find(whole.begin(), whole.end(), "--exclusive"), whole.end());
  EXPECT_EQ(std::find(whole.begin(), whole.end(), "--cpus-per-task=8"), whole.end());
  o.cpus_per_pilot = 1;
  o.exclusive = false;
  const auto one = SbatchArgv(o, "gs-t-c3", "/data/slurm/gs-t-c3.sh");
  for (const std::string& a : one) EXPECT_NE(a.rfind("--cpus-per-task", 0), 0u) << a;
  o.qos = "-x";
  EXPECT_EQ(ValidateOptions(o).message().rfind("--slurm-qos: ", 0), 0u)
      << ValidateOptions(o).message();
  o.qos = "";
  o.cpus_per_pilot = 0;
  EXPECT_FALSE(ValidateOptions(o).ok());
}

TEST(SlurmPilots, TestOnlyTellsARefusalFromAControllerThatDoesNotAnswer) {
  EXPECT_TRUE(ParseTestOnly({0, "", "sbatch: Job 3 to start at 2026-12-22T11:00:00 on vm"}).ok());
  base::Status refused = ParseTestOnly({1, "", "sbatch: error: invalid partition specified: x"});
  EXPECT_EQ(refused.code(), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(refused.message(), "sbatch: error: invalid partition specified: x");
  base::Status away = ParseTestOnly(
      {1, "", "allocation failure: Unable to contact slurm controller (connect failure)"});
  EXPECT_EQ(away.code(), base::StatusCode::kIOError) << away.message();
}

TEST(SlurmPilots, ARefusalIsPinnedOnTheFlagItsWordsName) {
  EXPECT_EQ(FlagOfRefusal("sbatch: error: invalid partition specified: nope"), "--slurm-partition");
  EXPECT_EQ(FlagOfRefusal("sbatch: error: Invalid account or account/partition combination"),
            "--slurm-account");
  EXPECT_EQ(FlagOfRefusal("sbatch: error: Invalid qos specification"), "--slurm-qos");
  EXPECT_EQ(FlagOfRefusal("sbatch: error: Invalid feature specification"), "--slurm-constraint");
  EXPECT_EQ(FlagOfRefusal("sbatch: error: Invalid generic resource (gres) specification"),
            "--slurm-gres");
  EXPECT_EQ(FlagOfRefusal("sbatch: error: Memory specification can not be satisfied"),
            "--slurm-mem");
  EXPECT_EQ(FlagOfRefusal("sbatch: error: Something else"), "");
}

// A stand-in worker that prints its arguments one per line, as the review's reproduction did.
std::string WriteFakeWorker(const std::string& path) {
  std::ofstream(path) << "#!/bin/sh\nfor a in \"$@\"; do printf '%s\\n' \"$a\"; done\n";
  std::filesystem::permissions(path, std::filesystem::perms::owner_all);
  return path;
}

TEST(SlurmPilotScript, BashPassesEveryArgumentToTheWorkerByteForByte) {
  ShellDir dir;
  const std::vector<std::string> argv = {WriteFakeWorker(dir.File("fake worker")),
                                         "worker",
                                         "--server",
                                         "http://127.0.0.1:8321",
                                         "--data",
                                         "d[0-9A] {x} $HOME 'q' \"dq\" *",
                                         "--data",
                                         "d[0-9A]",
                                         "--token-file",
                                         "/t/{a,b}/$(id)/tok",
                                         "--campaign",
                                         "3"};
  const std::string script = dir.File("gs-t-c3.sh");
  ASSERT_TRUE(WritePilotScript(script, PilotScript(argv, "echo setup ran")).ok());
  std::string expected = "setup ran\n";
  for (std::size_t k = 1; k < argv.size(); ++k) expected += argv[k] + "\n";
  EXPECT_EQ(dir.Run("/bin/bash", "bash gs-t-c3.sh"), expected)
      << base::ReadWholeFile(script).value();
}

TEST(SlurmPilotScript, IsABashScriptThatExecsTheWorkerAfterTheSetupLines) {
  const std::string text = PilotScript({"/opt/gs/grainsweep", "worker", "--data", "/d [1]"},
                                       "module load gcc/12\n# a comment\n");
  EXPECT_EQ(text.rfind("#!/bin/bash\n", 0), 0u) << text;
  EXPECT_EQ(text.find("#SBATCH"), std::string::npos) << "sbatch's options are on its command line";
  const std::string tail =
      "module load gcc/12\n# a comment\nexec /opt/gs/grainsweep worker "
      "--data '/d [1]'\n";
  ASSERT_GE(text.size(), tail.size());
  EXPECT_EQ(text.substr(text.size() - tail.size()), tail) << text;
  EXPECT_NE(PilotScript({"w"}, "no newline at the end").find("no newline at the end\nexec w\n"),
            std::string::npos);
}

TEST(SlurmPilotScript, IsWrittenWholeWithMode0700AndNothingBesideIt) {
  gs::testing::TempDir dir("gs-pilot");
  const std::string path = dir.File("gs-t-c3.sh");
  ::umask(022);
  ASSERT_TRUE(WritePilotScript(path, "#!/bin/bash\nexec old\n").ok());
  ASSERT_TRUE(WritePilotScript(path, "#!/bin/bash\nexec new\n").ok());
  EXPECT_EQ(base::ReadWholeFile(path).value(), "#!/bin/bash\nexec new\n");
  struct stat st {};
  ASSERT_EQ(::stat(path.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 07777, 0700u);
  int files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir.File(""))) {
    EXPECT_EQ(e.path().filename().string(), "gs-t-c3.sh") << "no temporary file left";
    ++files;
  }
  EXPECT_EQ(files, 1);
  const base::Status missing = WritePilotScript(dir.File("no/such/dir/p.sh"), "x");
  EXPECT_EQ(missing.code(), base::StatusCode::kIOError);
  EXPECT_NE(missing.message().find("no/such/dir/p.sh"), std::string::npos) << missing.message();
}

// Submit against a stand-in sbatch on PATH, which records its arguments and the script it got.
TEST(SlurmPilotScript, SubmitWritesTheScriptAndHandsSbatchItsPath) {
  ShellDir dir;
  std::filesystem::create_directory(dir.File("bin"));
  const std::string sbatch = dir.File("bin/sbatch");
  std::ofstream(sbatch) << "#!/bin/sh\nfor a in \"$@\"; do printf '%s\\0' \"$a\"; done > \""
                        << dir.File("sbatch.args") << "\"\n"
                        << "for a in \"$@\"; do last=$a; done\ncp \"$last\" \""
                        << dir.File("submitted.sh") << "\"\necho 42\n";
  std::filesystem::permissions(sbatch, std::filesystem::perms::owner_all);
  const std::string path = std::getenv("PATH") ? std::getenv("PATH") : "/usr/bin:/bin";
  ::setenv("PATH", (dir.File("bin") + ":" + path).c_str(), 1);
  SlurmOptions o;
  o.log_dir = dir.File("");
  o.setup = "echo setup ran";
  CommandSlurmClient client(o);
  const std::vector<std::string> argv = {WriteFakeWorker(dir.File("fake worker")), "--data",
                                         "d[0-9A]"};
  auto id = client.Submit("gs-t-c5", argv);
  ::setenv("PATH", path.c_str(), 1);
  ASSERT_TRUE(id.ok()) << id.status().message();
  EXPECT_EQ(*id, "42");
  const auto args = SplitNul(base::ReadWholeFile(dir.File("sbatch.args")).value());
  ASSERT_FALSE(args.empty());
  EXPECT_EQ(args.back(), PilotScriptPath(o, "gs-t-c5"));
  for (const std::string& a : args) EXPECT_EQ(a.rfind("--wrap", 0), std::string::npos) << a;
  EXPECT_EQ(base::ReadWholeFile(dir.File("submitted.sh")).value(), PilotScript(argv, o.setup));
  EXPECT_EQ(dir.Run("/bin/bash", "bash submitted.sh"), "setup ran\n--data\nd[0-9A]\n");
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
                          "12|RUNNING|None|1:02:03|gs-t-c3|node07\n"
                          "13_2|PENDING|Resources|0:00|gs-t-c3|\n"
                          "14|PENDING|BeginTime|2-01:00:05|odd|name|n/a\n"
                          "15|RUNNING|None|4:07|gs-t-c3|node07\n",
                          ""};
  const auto q = ParseSqueue(out);
  ASSERT_TRUE(q.ok()) << q.status().message();
  ASSERT_EQ(q->size(), 4u);
  EXPECT_EQ((*q)[0].job_id, "12");
  EXPECT_EQ((*q)[0].elapsed_s, 3723);
  EXPECT_EQ((*q)[1].elapsed_s, 0);
  EXPECT_EQ((*q)[2].elapsed_s, 2 * 86400 + 3600 + 5);
  EXPECT_EQ((*q)[3].elapsed_s, 247);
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
