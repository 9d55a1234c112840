// The job runner: resume after cancel is bit-identical, damaged checkpoints are detected, set
// aside and reported, finished jobs are not redone unless their files fail their checks, files
// of another job are never used, the prepared packing is shared, a full disk leaks nothing.
#include "runner/runner.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/resource.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <vector>

#include "base/durable_file.h"
#include "hdf5_file.h"
#include "spec/spec.h"

namespace gs {
namespace {

namespace fs = std::filesystem;

dem::JobParams SmallJob() {
  dem::JobParams j;
  j.N = 64;
  j.seed = 4;
  j.mu = 1.0;
  j.pressure_hat = 2e-3;
  j.gamma0_eff = 0.02;
  j.omega_hat_over_2pi = 1e-2;
  j.shear.cycles_discard = 1;
  j.shear.cycles_average = 2;
  j.shear.samples_per_cycle = 40;
  return j;
}

// Three shear cycles of 20000 steps: a checkpoint at every chunk of the shear.
dem::JobParams LongShearJob() {
  dem::JobParams j = SmallJob();
  j.omega_hat_over_2pi = 1e-3;
  return j;
}

std::string TempDir(const std::string& name) {
  const fs::path d =
      fs::temp_directory_path() / ("gs_runner_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d.string();
}

// Notices a run gave.
struct Notices {
  std::vector<std::string> lines;
  RunControl Control() {
    RunControl c;
    c.notice = [this](const std::string& text) { lines.push_back(text); };
    return c;
  }
  bool Has(const std::string& part) const {
    for (const auto& l : lines) {
      if (l.find(part) != std::string::npos) return true;
    }
    return false;
  }
  std::string All() const {
    std::string out;
    for (const auto& l : lines) out += l + "\n";
    return out;
  }
};

// Files in `dir` whose name contains `part`.
int CountFiles(const std::string& dir, const std::string& part) {
  int n = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.path().filename().string().find(part) != std::string::npos) ++n;
  }
  return n;
}

void FlipByte(const std::string& path, std::uintmax_t offset) {
  std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
  f.seekg(static_cast<std::streamoff>(offset));
  char c = 0;
  f.get(c);
  f.seekp(static_cast<std::streamoff>(offset));
  f.put(static_cast<char>(c ^ 0x10));
}

// Cancels at the first chance, `times` times, so that checkpoint and checkpoint.prev exist.
void Interrupt(const dem::JobParams& j, const std::string& dir, int times) {
  for (int k = 0; k < times; ++k) {
    std::atomic<bool> cancel{true};
    RunControl c;
    c.cancel = &cancel;
    auto r = RunJob(j, {dir, dir + "/prepared"}, CheckpointPolicy{0.0}, c);
    ASSERT_EQ(r.status().code(), base::StatusCode::kAborted) << r.status().ToString();
  }
}

nlohmann::json RunToEnd(const dem::JobParams& j, const std::string& dir, const RunControl& c) {
  auto r = RunJob(j, {dir, dir + "/prepared"}, CheckpointPolicy{0.0}, c);
  EXPECT_TRUE(r.ok()) << r.status().ToString();
  return r.ok() ? r->result : nlohmann::json();
}

TEST(Runner, WritesResultAndH5) {
  const std::string dir = TempDir("basic");
  const nlohmann::json r = RunToEnd(SmallJob(), dir, {});
  for (const char* k : {"storage_modulus", "loss_modulus", "storage_modulus_h1", "loss_modulus_h1",
                        "phi_mean", "z_mean", "mu_macro", "coupled_stress_ratio_max"}) {
    ASSERT_TRUE(r.contains(k)) << k;
    EXPECT_TRUE(r[k].is_number()) << k;
  }
  EXPECT_FALSE(base::FileExists(dir + "/checkpoint"));
  auto f = dem::h5::File::Open(dir + "/job.h5");
  ASSERT_TRUE(f.ok()) << f.status().ToString();
  auto sxy = f->ReadDataset("/series/sigma_xy");
  ASSERT_TRUE(sxy.ok());
  EXPECT_EQ(sxy->size(), 3u * 40u);
  EXPECT_EQ(*f->ReadAttributeString("/", "job_key"), JobKey(SmallJob()));
  EXPECT_EQ(*f->ReadAttributeInt("/", "N"), 64);
  EXPECT_TRUE(f->Exists("/angular/strain_zero/zeta_n"));
  EXPECT_TRUE(f->Exists("/snapshots/3/contact_ij"));
  EXPECT_TRUE(base::FileExists(dir + "/prepared/" + PrepKey(SmallJob()) + ".h5"));
}

TEST(Runner, CancelThenResumeIsBitIdentical) {
  const std::string a = TempDir("straight"), b = TempDir("interrupted");
  const nlohmann::json straight = RunToEnd(SmallJob(), a, {});
  // Cancel at the first progress report, several times, then finish.
  int aborts = 0;
  Notices notices;
  for (int attempt = 0; attempt < 50; ++attempt) {
    std::atomic<bool> cancel{true};
    RunControl c = notices.Control();
    c.cancel = &cancel;
    auto r = RunJob(SmallJob(), {b, b + "/prepared"}, CheckpointPolicy{0.0}, c);
    if (r.ok()) break;
    ASSERT_EQ(r.status().code(), base::StatusCode::kAborted) << r.status().ToString();
    ++aborts;
    ASSERT_TRUE(base::FileExists(b + "/checkpoint"));
  }
  EXPECT_GT(aborts, 1);
  const nlohmann::json resumed = RunToEnd(SmallJob(), b, notices.Control());
  EXPECT_EQ(straight.dump(), resumed.dump());
  // Each run after the first went on from the checkpoint the one before left: a restart from
  // zero would give the same bytes, but not these notices.
  int resumes = 0;
  for (const auto& line : notices.lines) resumes += line.rfind("resumed from checkpoint", 0) == 0;
  EXPECT_EQ(resumes, aborts) << notices.All();
  // Every byte of every output, job.h5 included.
  for (const char* f : {"/result.json", "/job.h5", "/manifest"}) {
    EXPECT_EQ(*base::ReadWholeFile(a + f), *base::ReadWholeFile(b + f)) << f;
  }
}

// cycles_discard "auto", cancelled at every progress report (mid-discard among them) and
// resumed from its checkpoints: the same decision and the same bytes as a straight run.
TEST(Runner, CyclesDiscardAutoResumedFromCheckpointsDecidesTheSame) {
  dem::JobParams job = LongShearJob();  // a checkpoint at every chunk: several per cycle
  job.shear.steady = {true, 4, 6};
  const std::string a = TempDir("auto_straight"), b = TempDir("auto_interrupted");
  const nlohmann::json straight = RunToEnd(job, a, {});
  int aborts = 0;
  for (int attempt = 0; attempt < 200; ++attempt) {
    std::atomic<bool> cancel{true};
    RunControl c;
    c.cancel = &cancel;
    auto r = RunJob(job, {b, b + "/prepared"}, CheckpointPolicy{0.0}, c);
    if (r.ok()) break;
    ASSERT_EQ(r.status().code(), base::StatusCode::kAborted) << r.status().ToString();
    ++aborts;
  }
  EXPECT_GT(aborts, 4);
  const nlohmann::json resumed = RunToEnd(job, b, {});
  EXPECT_EQ(straight.dump(), resumed.dump());
  for (const char* f : {"/result.json", "/job.h5"}) {
    EXPECT_EQ(*base::ReadWholeFile(a + f), *base::ReadWholeFile(b + f)) << f;
  }
  const int n = straight.value("cycles_discarded", -1);
  EXPECT_GE(n, 4);
  EXPECT_LE(n, 6);
  ASSERT_TRUE(straight["steady_state"].is_object()) << straight.dump();
  EXPECT_TRUE(straight["steady_state"]["t_storage"].is_number());
  EXPECT_EQ(straight["steady_state"]["max"], 6);
  auto f = dem::h5::File::Open(a + "/job.h5");
  ASSERT_TRUE(f.ok());
  EXPECT_EQ(*f->ReadAttributeInt("/", "cycles_discard"), n);
  EXPECT_TRUE(f->ReadAttributeDouble("/", "steady_t_storage").ok());
  auto sxy = f->ReadDataset("/series/sigma_xy");
  ASSERT_TRUE(sxy.ok());
  EXPECT_EQ(sxy->size(), static_cast<std::size_t>(n + 2) * 40u);
  EXPECT_NE(JobKey(job), JobKey(LongShearJob()));
}

TEST(Runner, DamagedCheckpointFallsBackToThePreviousOne) {
  const std::string a = TempDir("ref"), b = TempDir("damaged");
  const nlohmann::json straight = RunToEnd(SmallJob(), a, {});
  for (int k = 0; k < 2 || !base::FileExists(b + "/checkpoint.prev"); ++k) {
    ASSERT_LT(k, 50);
    std::atomic<bool> cancel{true};
    RunControl c;
    c.cancel = &cancel;
    auto r = RunJob(SmallJob(), {b, b + "/prepared"}, CheckpointPolicy{0.0}, c);
    ASSERT_FALSE(r.ok());
  }
  ASSERT_TRUE(base::FileExists(b + "/checkpoint.prev"));
  {
    // Truncate the latest checkpoint, as a crash during a copy might.
    auto raw = base::ReadWholeFile(b + "/checkpoint");
    ASSERT_TRUE(raw.ok());
    std::ofstream(b + "/checkpoint", std::ios::binary | std::ios::trunc)
        .write(raw->data(), static_cast<std::streamsize>(raw->size() / 2));
  }
  EXPECT_EQ(base::ReadFramedFile(b + "/checkpoint", "GSCKPT02").status().code(),
            base::StatusCode::kCorruption);
  Notices notices;
  const nlohmann::json resumed = RunToEnd(SmallJob(), b, notices.Control());
  EXPECT_EQ(straight.dump(), resumed.dump());
  // Said, not silent: which file was damaged, where it was set aside, what was used instead.
  EXPECT_TRUE(notices.Has("checkpoint damaged")) << notices.All();
  EXPECT_TRUE(notices.Has("resumed from checkpoint.prev at ")) << notices.All();
  EXPECT_EQ(CountFiles(b, "checkpoint.rejected."), 1);
}

// A folder `b` holding a copy of `a`'s prepared packing.
void SharePacking(const std::string& a, const std::string& b) {
  fs::copy(a + "/prepared", b + "/prepared", fs::copy_options::recursive);
}

TEST(Runner, BothCheckpointsDamagedRestartsFromTheBeginningAndSaysSo) {
  const std::string a = TempDir("ref2"), b = TempDir("both");
  const nlohmann::json straight = RunToEnd(LongShearJob(), a, {});
  SharePacking(a, b);
  Interrupt(LongShearJob(), b, 2);
  ASSERT_TRUE(base::FileExists(b + "/checkpoint.prev"));
  FlipByte(b + "/checkpoint", 40);
  fs::resize_file(b + "/checkpoint.prev", fs::file_size(b + "/checkpoint.prev") - 7);
  Notices notices;
  const nlohmann::json resumed = RunToEnd(LongShearJob(), b, notices.Control());
  EXPECT_EQ(straight.dump(), resumed.dump());
  EXPECT_TRUE(notices.Has("checkpoint damaged (")) << notices.All();
  EXPECT_TRUE(notices.Has("checkpoint.prev damaged (")) << notices.All();
  EXPECT_TRUE(notices.Has("starting from the beginning")) << notices.All();
}

TEST(Runner, AResumeFromTheLatestCheckpointSaysWhereItResumed) {
  const std::string a = TempDir("where_ref"), b = TempDir("where");
  RunToEnd(LongShearJob(), a, {});
  SharePacking(a, b);
  Interrupt(LongShearJob(), b, 1);
  Notices notices;
  RunToEnd(LongShearJob(), b, notices.Control());
  ASSERT_EQ(notices.lines.size(), 1u) << notices.All();
  const std::string& line = notices.lines[0];
  EXPECT_EQ(line.rfind("resumed from checkpoint at shear cycle ", 0), 0u) << line;
  EXPECT_NE(line.find(" of 3 ("), std::string::npos) << line;
  EXPECT_EQ(line.substr(line.size() - 2), "%)") << line;
}

TEST(Runner, AnEditedOrEmptyResultIsSetAsideAndRecomputed) {
  const std::string dir = TempDir("edited");
  const nlohmann::json first = RunToEnd(SmallJob(), dir, {});
  // G' = 999 written over a valid result: the manifest no longer matches.
  {
    nlohmann::json edited = first;
    edited["storage_modulus"] = 999;
    std::ofstream(dir + "/result.json") << edited.dump(2) << "\n";
  }
  Notices notices;
  const nlohmann::json again = RunToEnd(SmallJob(), dir, notices.Control());
  EXPECT_EQ(again.dump(), first.dump());
  EXPECT_TRUE(notices.Has("result.json does not match its manifest")) << notices.All();
  EXPECT_EQ(CountFiles(dir, "result.json.rejected."), 1);
  EXPECT_EQ(CountFiles(dir, "job.h5.rejected."), 1);
  // An empty object and no manifest, as a kill before the manifest or another tool may leave.
  fs::remove(dir + "/manifest");
  std::ofstream(dir + "/result.json") << "{}";
  Notices second;
  EXPECT_EQ(RunToEnd(SmallJob(), dir, second.Control()).dump(), first.dump());
  EXPECT_TRUE(second.Has("no manifest")) << second.All();
  // Intact files are trusted and not recomputed.
  const auto mtime = fs::last_write_time(dir + "/result.json");
  Notices third;
  EXPECT_EQ(RunToEnd(SmallJob(), dir, third.Control()).dump(), first.dump());
  EXPECT_EQ(mtime, fs::last_write_time(dir + "/result.json"));
  EXPECT_TRUE(third.Has("matches its manifest: not computed again")) << third.All();
}

TEST(Runner, TheOutputListsEveryFileWithItsDigest) {
  const std::string dir = TempDir("digests");
  auto r = RunJob(SmallJob(), {dir, dir + "/prepared"}, {}, {});
  ASSERT_TRUE(r.ok());
  std::vector<std::string> names;
  for (const OutputFile& f : r->files) {
    names.push_back(f.name);
    auto d = DigestFile(f.name, f.path);
    ASSERT_TRUE(d.ok()) << f.path;
    EXPECT_EQ(d->sha256, f.sha256) << f.name;
    EXPECT_EQ(d->bytes, f.bytes) << f.name;
  }
  EXPECT_EQ(names, (std::vector<std::string>{"result.json", "job.h5", "manifest"}));
  auto prep = RunPreparation(SmallJob(), {dir + "/prep-job", dir + "/prepared"}, {}, {});
  ASSERT_TRUE(prep.ok());
  ASSERT_EQ(prep->files.size(), 2u);
  EXPECT_EQ(prep->files[0].name, "prepared.state");
  EXPECT_EQ(prep->files[1].name, "prepared.h5");
}

dem::JobParams OtherJob() {
  dem::JobParams j = SmallJob();
  j.gamma0_eff = 0.05;
  return j;
}

TEST(Runner, ACheckpointOfAnotherJobIsSetAsideAndNeverResumed) {
  const std::string a = TempDir("other_ref"), b = TempDir("foreign");
  const nlohmann::json straight = RunToEnd(OtherJob(), a, {});
  Interrupt(SmallJob(), b, 2);
  Notices notices;
  const nlohmann::json r = RunToEnd(OtherJob(), b, notices.Control());
  EXPECT_EQ(r.dump(), straight.dump());
  EXPECT_TRUE(notices.Has("belongs to job " + JobKey(SmallJob()))) << notices.All();
  EXPECT_EQ(CountFiles(b, "checkpoint.rejected."), 1);
}

TEST(Runner, RefusingForeignFilesNamesBothKeys) {
  const std::string b = TempDir("refuse");
  Interrupt(SmallJob(), b, 1);
  RunControl c;
  c.refuse_foreign = true;
  auto r = RunJob(OtherJob(), {b, b + "/prepared"}, {}, c);
  ASSERT_EQ(r.status().code(), base::StatusCode::kInvalidArgument) << r.status().ToString();
  EXPECT_NE(r.status().message().find(JobKey(SmallJob())), std::string::npos);
  EXPECT_NE(r.status().message().find(JobKey(OtherJob())), std::string::npos);
  EXPECT_TRUE(base::FileExists(b + "/checkpoint")) << "a refused checkpoint is left alone";
  // A finished job of another key is refused too.
  RunToEnd(SmallJob(), b, {});
  auto finished = RunJob(OtherJob(), {b, b + "/prepared"}, {}, c);
  EXPECT_EQ(finished.status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(finished.status().message().find("a result of job " + JobKey(SmallJob())),
            std::string::npos)
      << finished.status().message();
}

TEST(Runner, ADamagedPreparedStateIsSetAsideAndPreparedAgainBitIdentically) {
  const std::string dir = TempDir("prep_damage");
  const nlohmann::json first = RunToEnd(SmallJob(), dir + "/a", {});
  const std::string state = dir + "/a/prepared/" + PrepKey(SmallJob()) + ".state";
  const auto bytes = base::ReadWholeFile(state);
  ASSERT_TRUE(bytes.ok());
  FlipByte(state, bytes->size() / 2);
  Notices notices;
  auto r = RunJob(OtherJob(), {dir + "/b", dir + "/a/prepared"}, CheckpointPolicy{0.0},
                  notices.Control());
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_TRUE(notices.Has("prepared state " + PrepKey(SmallJob()) + ".state rejected"))
      << notices.All();
  EXPECT_EQ(CountFiles(dir + "/a/prepared", ".state.rejected."), 1);
  EXPECT_EQ(*base::ReadWholeFile(state), *bytes) << "prepared again, to the same bytes";
  EXPECT_EQ(r->result["compression_steps"], first["compression_steps"]);
}

TEST(Runner, AFullDiskFailsTheJobLeakingNoHdf5HandleNorTempFileAndLosesNothing) {
  const std::string a = TempDir("full_ref"), b = TempDir("full");
  const nlohmann::json straight = RunToEnd(LongShearJob(), a, {});
  SharePacking(a, b);
  Interrupt(LongShearJob(), b, 2);
  const std::uintmax_t checkpoint = fs::file_size(b + "/checkpoint");
  const std::uintmax_t h5 = fs::file_size(a + "/job.h5");
  ASSERT_LT(2 * checkpoint, h5) << "the limit must fall between the two";
  // A file size limit stands for a full disk: writes past it fail with EFBIG.
  signal(SIGXFSZ, SIG_IGN);
  rlimit saved{};
  ASSERT_EQ(getrlimit(RLIMIT_FSIZE, &saved), 0);
  rlimit small = saved;
  small.rlim_cur = static_cast<rlim_t>((2 * checkpoint + h5) / 3);
  ASSERT_EQ(setrlimit(RLIMIT_FSIZE, &small), 0);
  auto r = RunJob(LongShearJob(), {b, b + "/prepared"}, CheckpointPolicy{1e9}, {});
  ASSERT_EQ(setrlimit(RLIMIT_FSIZE, &saved), 0);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("job.h5"), std::string::npos) << r.status().ToString();
  EXPECT_NE(r.status().message().find("File too large"), std::string::npos)
      << r.status().ToString();
  EXPECT_EQ(dem::h5::OpenObjectCount(), 0);
  EXPECT_EQ(CountFiles(b, ".tmp"), 0);
  EXPECT_FALSE(base::FileExists(b + "/job.h5"));
  EXPECT_FALSE(base::FileExists(b + "/result.json"));
  EXPECT_TRUE(base::FileExists(b + "/checkpoint")) << "the checkpoint survives";
  // Once there is room, the job finishes from its checkpoint, bit-identically.
  Notices notices;
  EXPECT_EQ(RunToEnd(LongShearJob(), b, notices.Control()).dump(), straight.dump());
  EXPECT_TRUE(notices.Has("resumed from checkpoint at")) << notices.All();
}

TEST(Runner, FinishedJobIsNotRedoneAndPackingIsShared) {
  const std::string dir = TempDir("shared");
  const nlohmann::json first = RunToEnd(SmallJob(), dir, {});
  const auto mtime = fs::last_write_time(dir + "/result.json");
  const nlohmann::json again = RunToEnd(SmallJob(), dir, {});
  EXPECT_EQ(first.dump(), again.dump());
  EXPECT_EQ(mtime, fs::last_write_time(dir + "/result.json"));
  // Another mu and amplitude at the same pressure reuse the packing.
  dem::JobParams other = SmallJob();
  other.mu = 0.1;
  other.gamma0_eff = 0.05;
  EXPECT_EQ(PrepKey(other), PrepKey(SmallJob()));
  const std::string dir2 = dir + "/other";
  auto r = RunJob(other, {dir2, dir + "/prepared"}, {}, {});
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->result["compression_steps"], first["compression_steps"]);
}

// The spin bound (World::CheckHealth: rim speed |omega| r above the speed bound) at job level: a
// frictionless job (mu 0: no tangential force, so no torque, and a spin stays what it is) whose
// prepared packing has one grain spinning at rim speed 20 > 10, the centres as the preparation
// left them, fails at its first health check with the spin reason; without the spin it finishes.
TEST(Runner, AGrainSpinningPastTheBoundFailsTheJobWithTheSpinReason) {
  dem::JobParams job = SmallJob();
  job.mu = 0;
  const std::string dir = TempDir("spin");
  const JobPaths paths{dir + "/job", dir + "/prepared"};
  ASSERT_TRUE(RunPreparation(job, paths, {}, {}).ok());
  auto world = ReadStoredWorld(dir + "/prepared/" + PrepKey(job) + ".state");
  ASSERT_TRUE(world.ok()) << world.status().ToString();
  dem::Particle grain = world->ParticleById(7);
  grain.omega = 20 / grain.radius;
  ASSERT_TRUE(world->PlaceGrain(7, grain).ok());
  ASSERT_TRUE(ReplacePreparedWorld(job, paths, *world).ok());
  const auto failed = RunJob(job, paths, {}, {});
  ASSERT_FALSE(failed.ok());
  EXPECT_NE(failed.status().message().find("particle 7 spins at |omega| r = 20"), std::string::npos)
      << failed.status().ToString();
  EXPECT_NE(failed.status().message().find("spin instability"), std::string::npos);

  const std::string plain = TempDir("no_spin");
  const JobPaths plain_paths{plain + "/job", plain + "/prepared"};
  const auto finished = RunJob(job, plain_paths, {}, {});
  EXPECT_TRUE(finished.ok()) << finished.status().ToString();
}

}  // namespace
}  // namespace gs
