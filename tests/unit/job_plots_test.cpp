// What the status page draws of a job, read back from a job.h5 written by WriteJobH5 from a
// synthetic result whose numbers are known (common/synthetic_job.h): the loops of the averaged
// cycles (σ̃ = σ_xy − its cycle mean), the per-cycle moduli, and a snapshot's contacts as
// segments (the periodic image of a neighbour across x = 0, the centre of a wall disk), with
// clear errors for what is absent.
#include "runner/job_plots.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <numbers>
#include <string>

#include "common/synthetic_job.h"

namespace gs {
namespace {

namespace fs = std::filesystem;
using gs::testing::kGamma0;
using gs::testing::kSamples;
using nlohmann::json;

class JobPlots : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("gs_job_plots_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
    path_ = (dir_ / "job.h5").string();
    ASSERT_TRUE(gs::testing::WriteSyntheticJobH5(path_).ok());
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
  std::string path_;
};

TEST_F(JobPlots, TheLoopsAreTheAveragedCyclesWithTheirMeanRemoved) {
  auto loop = ReadJobLoop(path_);
  ASSERT_TRUE(loop.ok()) << loop.status().ToString();
  const json& l = *loop;
  EXPECT_EQ(l["samples_per_cycle"], kSamples);
  ASSERT_EQ(l["cycles"].size(), 2u);
  const double g1[2] = {0.5, 0.6}, g2[2] = {0.1, 0.15};
  for (int c = 0; c < 2; ++c) {
    const json& cyc = l["cycles"][c];
    ASSERT_EQ(cyc["gamma"].size(), static_cast<std::size_t>(kSamples));
    // σ̃ at Ωt = π/2 over γ₀ is G′, at Ωt = 0 it is G″: the cycle mean is gone.
    EXPECT_NEAR(cyc["sigma_tilde"][kSamples / 4].get<double>() / kGamma0, g1[c], 1e-12);
    EXPECT_NEAR(cyc["sigma_tilde"][0].get<double>() / kGamma0, g2[c], 1e-12);
    EXPECT_NEAR(cyc["gamma"][kSamples / 4].get<double>(), kGamma0, 1e-15);
  }
  EXPECT_NEAR(l["mean_cycle"]["sigma_tilde"][kSamples / 4].get<double>() / kGamma0, 0.55, 1e-12);
  EXPECT_EQ(l["per_cycle"]["storage_modulus"], json({0.5, 0.6}));
  EXPECT_EQ(l["per_cycle"]["loss_modulus"], json({0.1, 0.15}));
  EXPECT_NEAR(l["storage_modulus"].get<double>(), 0.55, 1e-12);
  EXPECT_NEAR(l["storage_modulus_err"].get<double>(), 0.05, 1e-12);
  EXPECT_EQ(l["snapshots"], 2);
}

TEST_F(JobPlots, ContactsBecomeSegmentsToTheNearestImageOrTheWallDisk) {
  auto snap = ReadJobSnapshot(path_, 0);
  ASSERT_TRUE(snap.ok()) << snap.status().ToString();
  const json& s = *snap;
  EXPECT_EQ(s["count"], 2);
  EXPECT_EQ(s["N"], 3);
  EXPECT_DOUBLE_EQ(s["phase"].get<double>(), std::numbers::pi / 2);
  EXPECT_EQ(s["grains"]["x"], json({0.3, 9.4, 8.6}));
  const json& c = s["contacts"];
  ASSERT_EQ(c["fn"].size(), 3u);
  // Across x = 0: grain 1 at 9.4 is drawn at 9.4 − L = −0.6, beside grain 0.
  EXPECT_DOUBLE_EQ(c["x1"][0].get<double>(), 0.3);
  EXPECT_NEAR(c["x2"][0].get<double>(), -0.6, 1e-12);
  EXPECT_DOUBLE_EQ(c["y2"][0].get<double>(), -1.8);
  // The wall disk lies against −n = (0, −1) at r_0 + d₀/2 = 1.
  EXPECT_EQ(c["wall"], json({0, 1, 0}));
  EXPECT_NEAR(c["x2"][1].get<double>(), 0.3, 1e-12);
  EXPECT_NEAR(c["y2"][1].get<double>(), -3.0, 1e-12);
  // Within the box: grain 1 as it is.
  EXPECT_DOUBLE_EQ(c["x2"][2].get<double>(), 9.4);
  EXPECT_EQ(c["fn"], json({0.004, -0.002, 0.001}));
  EXPECT_DOUBLE_EQ(s["fn_max"].get<double>(), 0.004);

  auto empty = ReadJobSnapshot(path_, 1);
  ASSERT_TRUE(empty.ok()) << empty.status().ToString();
  EXPECT_EQ((*empty)["contacts"]["fn"].size(), 0u);
  EXPECT_EQ((*empty)["fn_max"], 0.0);
}

TEST_F(JobPlots, AbsentSnapshotsAndFilesAreClearErrors) {
  auto missing = ReadJobSnapshot(path_, 2);
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), base::StatusCode::kNotFound);
  EXPECT_NE(missing.status().message().find("has 2 snapshots; there is no snapshot 2"),
            std::string::npos)
      << missing.status().message();
  auto none = ReadJobLoop((dir_ / "absent.h5").string());
  ASSERT_FALSE(none.ok());
  EXPECT_EQ(none.status().code(), base::StatusCode::kNotFound);
  const std::string junk = (dir_ / "junk.h5").string();
  {
    std::FILE* f = std::fopen(junk.c_str(), "wb");
    ASSERT_NE(f, nullptr);
    std::fputs("not an HDF5 file", f);
    std::fclose(f);
  }
  auto bad = ReadJobLoop(junk);
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().code(), base::StatusCode::kCorruption);
}

}  // namespace
}  // namespace gs
