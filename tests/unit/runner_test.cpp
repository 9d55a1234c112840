// The job runner: resume after cancel is bit-identical, damaged checkpoints are detected and
// fall back, finished jobs are not redone, the prepared packing is shared.
#include "runner/runner.h"

#include <gtest/gtest.h>

#include <atomic>
#include <filesystem>
#include <fstream>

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

std::string TempDir(const std::string& name) {
  const fs::path d =
      fs::temp_directory_path() / ("gs_runner_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d.string();
}

nlohmann::json RunToEnd(const dem::JobParams& j, const std::string& dir, const RunControl& c) {
  auto r = RunJob(j, {dir, dir + "/prepared"}, CheckpointPolicy{0.0}, c);
  EXPECT_TRUE(r.ok()) << r.status().ToString();
  return r.ok() ? *r : nlohmann::json();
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
  for (int attempt = 0; attempt < 50; ++attempt) {
    std::atomic<bool> cancel{true};
    RunControl c;
    c.cancel = &cancel;
    auto r = RunJob(SmallJob(), {b, b + "/prepared"}, CheckpointPolicy{0.0}, c);
    if (r.ok()) break;
    ASSERT_EQ(r.status().code(), base::StatusCode::kAborted) << r.status().ToString();
    ++aborts;
    ASSERT_TRUE(base::FileExists(b + "/checkpoint"));
  }
  EXPECT_GT(aborts, 1);
  const nlohmann::json resumed = RunToEnd(SmallJob(), b, {});
  EXPECT_EQ(straight.dump(), resumed.dump());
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
  EXPECT_EQ(base::ReadFramedFile(b + "/checkpoint", "GSCKPT01").status().code(),
            base::StatusCode::kCorruption);
  const nlohmann::json resumed = RunToEnd(SmallJob(), b, {});
  EXPECT_EQ(straight.dump(), resumed.dump());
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
  EXPECT_EQ((*r)["compression_steps"], first["compression_steps"]);
}

}  // namespace
}  // namespace gs
