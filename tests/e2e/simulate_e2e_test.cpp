// `grainsweep simulate` as a user runs it: a real process, killed with SIGKILL mid-run and
// resumed, gives bit-identical results; bad specs exit 2 naming the field; a finished output
// directory is not overwritten; another job's folder is not resumed.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "common/process.h"
#include "hdf5_file.h"

namespace {

namespace fs = std::filesystem;

using gs::testing::ReadFile;

pid_t Spawn(const std::vector<std::string>& args, const std::string& log) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    ::dup2(fd, 1);
    ::dup2(fd, 2);
    std::vector<char*> argv;
    for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  return pid;
}

int RunToExit(const std::vector<std::string>& args, const std::string& log) {
  const pid_t pid = Spawn(args, log);
  int status = 0;
  ::waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

struct Dirs {
  fs::path root;
  Dirs() {
    root = fs::temp_directory_path() / ("gs_sim_e2e_" + std::to_string(::getpid()));
    fs::remove_all(root);
    fs::create_directories(root);
  }
  ~Dirs() { fs::remove_all(root); }
  std::string operator/(const std::string& s) const { return (root / s).string(); }
};

const char* kJob = R"({"N": 256, "seed": 3, "mu": 1.0, "pressure_hat": 2e-3, "gamma0_eff": 4e-3,
  "omega_hat_over_2pi": 1e-3, "protocol": {"cycles_discard": 2, "cycles_average": 3}})";

TEST(SimulateE2E, KilledAndResumedIsBitIdentical) {
  Dirs d;
  std::ofstream(d / "job.json") << kJob;
  const std::string bin = GRAINSWEEP_BIN;
  ASSERT_EQ(RunToExit({bin, "simulate", d / "job.json", "--out", d / "straight"}, d / "log"), 0)
      << ReadFile(d / "log");
  // Kill -9 right after each new checkpoint, resuming each time, until it finishes: paced by the
  // job's own progress, not the clock, so every round kills a run that has moved on, however
  // fast the machine is.
  int kills = 0;
  const fs::path checkpoint = fs::path(d / "killed") / "checkpoint";
  const auto stamp = [&] {
    std::error_code ec;
    const auto t = fs::last_write_time(checkpoint, ec);
    return ec ? fs::file_time_type::min() : t;
  };
  for (int round = 0; round < 200; ++round) {
    const auto before = stamp();
    const pid_t pid = Spawn({bin, "simulate", d / "job.json", "--out", d / "killed", "--resume",
                             "--checkpoint-every", "0.1"},
                            d / "log2");
    int status = 0;
    bool exited = false;
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(120);
    while (std::chrono::steady_clock::now() < until) {
      if (::waitpid(pid, &status, WNOHANG) == pid) {
        exited = true;
        break;
      }
      if (stamp() != before) break;  // a checkpoint written in this round
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    if (!exited) {
      ::kill(pid, SIGKILL);
      ::waitpid(pid, &status, 0);
    }
    if (WIFEXITED(status)) {
      ASSERT_EQ(WEXITSTATUS(status), 0) << ReadFile(d / "log2");
      break;
    }
    ++kills;
  }
  EXPECT_GE(kills, 2);
  ASSERT_EQ(
      RunToExit({bin, "simulate", d / "job.json", "--out", d / "killed", "--resume"}, d / "log2"),
      0)
      << ReadFile(d / "log2");
  // The runs after a kill went on from its checkpoint (a restart from zero gives the same bytes):
  // each says where it resumed. But for the last kill, which can land just after the run wrote its
  // result (the removed checkpoint looks like a new one), so that the next run finds it finished.
  const std::string log = ReadFile(d / "log2");
  int resumes = 0;
  for (std::size_t at = log.find("resumed from checkpoint"); at != std::string::npos;
       at = log.find("resumed from checkpoint", at + 1)) {
    ++resumes;
  }
  EXPECT_GE(resumes, kills - 1) << log;
  EXPECT_EQ(ReadFile(d / "straight/result.json"), ReadFile(d / "killed/result.json"));
  auto a = dem::h5::File::Open(d / "straight/job.h5");
  auto b = dem::h5::File::Open(d / "killed/job.h5");
  ASSERT_TRUE(a.ok() && b.ok());
  for (const char* s : {"t", "sigma_xy", "sigma_yy", "R", "Ly", "phi", "z", "Vn", "Pw_top"}) {
    const std::string path = std::string("/series/") + s;
    EXPECT_EQ(*a->ReadDataset(path), *b->ReadDataset(path)) << path;
  }
}

TEST(SimulateE2E, H5pyAndH5dumpReadTheJobFile) {
  if (::access("/usr/bin/python3", X_OK) != 0 ||
      std::system("/usr/bin/python3 -c 'import h5py' 2>/dev/null") != 0) {
    GTEST_SKIP() << "Debian's python3-h5py is not installed";
  }
  Dirs d;
  std::ofstream(d / "job.json") << kJob;
  const std::string bin = GRAINSWEEP_BIN;
  ASSERT_EQ(RunToExit({bin, "simulate", d / "job.json", "--out", d / "out"}, d / "log"), 0);
  const std::string script = d / "read.py";
  std::ofstream(script) << "import h5py, json, sys\n"
                           "f = h5py.File(sys.argv[1], 'r')\n"
                           "r = json.load(open(sys.argv[2]))\n"
                           "assert f.attrs['N'] == 256\n"
                           "assert f['series/sigma_xy'].shape == (5 * 200,)\n"
                           "assert abs(f['moduli'].attrs['storage_modulus'] - "
                           "r['storage_modulus']) == 0\n"
                           "assert f['snapshots/3/contact_nx_ny_fn_ft'].shape[1] == 4\n"
                           "print('ok')\n";
  const std::string cmd = "/usr/bin/python3 " + script + " " + (d / "out/job.h5") + " " +
                          (d / "out/result.json") + " > " + (d / "py.log") + " 2>&1";
  EXPECT_EQ(std::system(cmd.c_str()), 0) << ReadFile(d / "py.log");
  if (::access("/usr/bin/h5dump", X_OK) == 0) {
    const std::string dump =
        "/usr/bin/h5dump -H " + (d / "out/job.h5") + " > " + (d / "dump") + " 2>&1";
    EXPECT_EQ(std::system(dump.c_str()), 0);
    EXPECT_NE(ReadFile(d / "dump").find("sigma_xy"), std::string::npos);
  }
}

TEST(SimulateE2E, RefusesToOverwriteAndRejectsBadSpecs) {
  Dirs d;
  const std::string bin = GRAINSWEEP_BIN;
  fs::create_directories(d / "out");
  std::ofstream(d / "out/result.json") << "{}";
  std::ofstream(d / "job.json") << kJob;
  EXPECT_EQ(RunToExit({bin, "simulate", d / "job.json", "--out", d / "out"}, d / "log"), 2);
  EXPECT_NE(ReadFile(d / "log").find("--resume"), std::string::npos);
  EXPECT_EQ(ReadFile(d / "out/result.json"), "{}");
  struct Bad {
    const char* spec;
    const char* field;
  } bad[] = {
      {R"({"N": 250, "mu": 1, "pressure_hat": 1e-3, "gamma0_eff": 1e-3, "omega_hat_over_2pi": 1e-3})",
       "N"},
      {R"({"N": 256, "mu": -1, "pressure_hat": 1e-3, "gamma0_eff": 1e-3, "omega_hat_over_2pi": 1e-3})",
       "mu"},
      {R"({"N": 256, "mu": 1, "pressure_hat": 1e-3, "gamma0_eff": 0, "omega_hat_over_2pi": 1e-3})",
       "gamma0_eff"},
      {R"({"N": 256, "mu": 1, "pressure_hat": "NaN", "gamma0_eff": 1e-3, "omega_hat_over_2pi": 1e-3})",
       "pressure_hat"},
      {R"({"N": 256, "mu": 1, "pressure_hat": 1e-3, "gamma0_eff": 1e-3, "omega_hat_over_2pi": 1e-3, "colour": 1})",
       "colour"},
  };
  for (const Bad& b : bad) {
    std::ofstream(d / "bad.json") << b.spec;
    fs::remove(d / "log");
    EXPECT_EQ(RunToExit({bin, "simulate", d / "bad.json", "--out", d / "badout"}, d / "log"), 2)
        << b.spec;
    EXPECT_NE(ReadFile(d / "log").find(b.field), std::string::npos) << ReadFile(d / "log");
    EXPECT_FALSE(fs::exists(d / "badout/result.json"));
  }
}

// --resume on a folder that holds another job's checkpoint used to continue that job and write
// this one's key and amplitude beside its moduli.
TEST(SimulateE2E, ResumingInAnotherJobsFolderIsRefusedNamingBothKeys) {
  Dirs d;
  const std::string bin = GRAINSWEEP_BIN;
  std::ofstream(d / "a.json") << kJob;
  std::string b = kJob;
  b.replace(b.find("4e-3"), 4, "8e-3");
  std::ofstream(d / "b.json") << b;
  // Job A, killed once it has a checkpoint.
  const pid_t pid = Spawn(
      {bin, "simulate", d / "a.json", "--out", d / "dir", "--checkpoint-every", "0.1"}, d / "log");
  for (int k = 0; k < 600 && !fs::exists(d / "dir/checkpoint"); ++k) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ::kill(pid, SIGKILL);
  ::waitpid(pid, nullptr, 0);
  ASSERT_TRUE(fs::exists(d / "dir/checkpoint")) << ReadFile(d / "log");
  const auto checkpoint = ReadFile(d / "dir/checkpoint");
  EXPECT_EQ(RunToExit({bin, "simulate", d / "b.json", "--out", d / "dir", "--resume"}, d / "log2"),
            2);
  const std::string log = ReadFile(d / "log2");
  // The keys as simulate prints them for a finished job ("job <key>").
  ASSERT_EQ(RunToExit({bin, "simulate", d / "a.json", "--out", d / "a_done"}, d / "a.log"), 0);
  const std::string a_log = ReadFile(d / "a.log");
  const std::string key_a = a_log.substr(a_log.find("job ") + 4, 64);
  EXPECT_NE(log.find("of job " + key_a), std::string::npos) << log;
  EXPECT_NE(log.find("but this is job "), std::string::npos) << log;
  EXPECT_NE(log.find("refusing"), std::string::npos) << log;
  EXPECT_EQ(ReadFile(d / "dir/checkpoint"), checkpoint) << "A's checkpoint is left as it was";
  EXPECT_FALSE(fs::exists(d / "dir/result.json"));
}

}  // namespace
