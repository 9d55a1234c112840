// The daemon's side of worker processes (pool/remote.h) on a real store: claims under worker
// ids, reports checked against the files in the data directory, releases and cancellations,
// and refusals that change nothing.
#include "pool/remote.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "common/temp_dir.h"
#include "pool/pool.h"
#include "runner/job_files.h"
#include "spec/spec.h"
#include "store/store.h"
#include "store/submit.h"

namespace gs::pool {
namespace {

namespace fs = std::filesystem;
using store::JobState;

constexpr const char* kWorker = "slurm:41_2:node7:1234:99";
constexpr const char* kOther = "worker:node8:55:66";

class Remote : public ::testing::Test {
 protected:
  void SetUp() override {
    auto opened = store::Store::Open(dir_.File("db"));
    ASSERT_TRUE(opened.ok()) << opened.status().ToString();
    store_ = std::move(*opened);
    auto spec = ParseSweepSpec(R"({"name": "r", "grid": {"pressure_hat": [1e-3],
        "gamma0_eff": [1e-3], "omega_hat_over_2pi": [1e-3], "mu": [1.0]},
        "system": {"N": 64, "seeds": [1]}, "protocol": {"cycles_discard": 1, "cycles_average": 1}})");
    ASSERT_TRUE(spec.ok());
    ASSERT_TRUE(store::SubmitSpec(*store_, spec.value, 3).ok());
    remote_ = std::make_unique<RemoteWorkers>(
        *store_, Fitter{}, RemoteOptions{dir_.File("data"), 60}, [this] { ++changes_; },
        [](const std::string&) {});
  }

  // A file under the data directory, with the artifact a worker would report for it.
  store::Artifact Put(const std::string& name, const std::string& rel, const std::string& text) {
    const fs::path path = fs::path(dir_.File("data")) / rel;
    fs::create_directories(path.parent_path());
    std::ofstream(path, std::ios::binary) << text;
    auto d = DigestFile(name, path.string());
    EXPECT_TRUE(d.ok());
    return {name, rel, d->sha256, static_cast<std::int64_t>(d->bytes)};
  }

  store::Job ClaimPrep() {
    auto job = remote_->Claim(kWorker, std::nullopt);
    EXPECT_TRUE(job.ok() && job->has_value());
    EXPECT_EQ((*job)->kind, store::JobKind::kPrep);
    return **job;
  }

  // The shear job, claimed once its preparation is done.
  store::Job ClaimShear() {
    store::Job prep = ClaimPrep();
    RemoteReport done;
    done.files = {Put("prepared.state", "prepared/" + prep.key + ".state", "state bytes")};
    EXPECT_TRUE(remote_->Finish(kWorker, prep.id, done).ok());
    auto job = remote_->Claim(kWorker, std::nullopt);
    EXPECT_TRUE(job.ok() && job->has_value());
    return **job;
  }

  RemoteReport ShearDone(const store::Job& job, const std::string& result_text) {
    RemoteReport r;
    r.result = nlohmann::json::parse(result_text);
    const std::string dir = "jobs/" + job.key + "/";
    r.files.push_back(Put("result.json", dir + "result.json", result_text));
    Manifest m{job.key, "test", {}};
    const fs::path manifest = fs::path(dir_.File("data")) / dir / "manifest";
    EXPECT_TRUE(WriteManifest(manifest.string(), m).ok());
    auto d = DigestFile("manifest", manifest.string());
    r.files.push_back(
        {"manifest", dir + "manifest", d->sha256, static_cast<std::int64_t>(d->bytes)});
    return r;
  }

  gs::testing::TempDir dir_{"gs-remote"};
  std::unique_ptr<store::Store> store_;
  std::unique_ptr<RemoteWorkers> remote_;
  int changes_ = 0;
};

TEST_F(Remote, WorkerIdsOfAnotherShapeAreRefused) {
  for (const char* bad : {"", "host:1:2", "slurm:", "worker:has space", "nothing-here"}) {
    EXPECT_EQ(remote_->Claim(bad, std::nullopt).status().code(), base::StatusCode::kInvalidArgument)
        << bad;
  }
  EXPECT_EQ(store_->CountAllJobs()->running, 0);
}

TEST_F(Remote, APlaceIsReadOffAWorkerId) {
  auto place = PlaceOfWorker(kWorker);
  ASSERT_TRUE(place.has_value());
  EXPECT_EQ(place->slurm_job, "41_2");
  EXPECT_EQ(place->node, "node7");
  auto local = PlaceOfWorker(kOther);
  ASSERT_TRUE(local.has_value());
  EXPECT_EQ(local->slurm_job, "");
  EXPECT_EQ(local->node, "node8");
  EXPECT_FALSE(PlaceOfWorker("node7:1234:99").has_value()) << "a thread owner is no worker";
}

TEST_F(Remote, AShearResultMatchingItsFilesIsStoredAndCompletesTheJob) {
  store::Job job = ClaimShear();
  const int before = changes_;
  auto recorded = remote_->Finish(
      kWorker, job.id, ShearDone(job, R"({"storage_modulus": 1.5, "loss_modulus": 0.25})"));
  ASSERT_TRUE(recorded.ok()) << recorded.status().ToString();
  EXPECT_EQ(*recorded, Recorded::kDone);
  EXPECT_EQ(store_->GetJob(job.id)->state, JobState::kDone);
  EXPECT_GT(changes_, before);
  auto rows = store_->CampaignResults(1);
  ASSERT_EQ(rows->size(), 1u);
  EXPECT_EQ(rows->front().columns.storage_modulus, 1.5);
}

TEST_F(Remote, AReportThatDoesNotMatchTheFilesIsRefusedAndChangesNothing) {
  store::Job job = ClaimShear();
  RemoteReport lying = ShearDone(job, R"({"storage_modulus": 1.5, "loss_modulus": 0.25})");
  lying.result["storage_modulus"] = 999;  // not what result.json holds
  EXPECT_EQ(remote_->Finish(kWorker, job.id, lying).status().code(),
            base::StatusCode::kInvalidArgument);

  RemoteReport wrong_digest = ShearDone(job, R"({"storage_modulus": 1.5, "loss_modulus": 0.25})");
  wrong_digest.files[0].sha256[0] = wrong_digest.files[0].sha256[0] == 'a' ? 'b' : 'a';
  EXPECT_EQ(remote_->Finish(kWorker, job.id, wrong_digest).status().code(),
            base::StatusCode::kInvalidArgument);

  RemoteReport outside = ShearDone(job, R"({"storage_modulus": 1.5, "loss_modulus": 0.25})");
  outside.files[0].path = "../db";
  EXPECT_EQ(remote_->Finish(kWorker, job.id, outside).status().code(),
            base::StatusCode::kInvalidArgument);

  RemoteReport no_files;
  no_files.result = nlohmann::json::parse(R"({"storage_modulus": 1.5, "loss_modulus": 0.25})");
  EXPECT_EQ(remote_->Finish(kWorker, job.id, no_files).status().code(),
            base::StatusCode::kInvalidArgument);

  EXPECT_EQ(store_->GetJob(job.id)->state, JobState::kRunning);
  EXPECT_EQ(store_->GetJob(job.id)->lease_owner, kWorker);
  EXPECT_TRUE(store_->CampaignResults(1)->empty());
}

TEST_F(Remote, AWorkerCannotReportOnAJobItDoesNotHold) {
  store::Job job = ClaimShear();
  RemoteReport failed;
  failed.kind = RemoteReport::Kind::kFailed;
  failed.reason = "not mine";
  EXPECT_EQ(remote_->Finish(kOther, job.id, failed).status().code(),
            base::StatusCode::kFailedPrecondition);
  EXPECT_EQ(store_->GetJob(job.id)->state, JobState::kRunning);
  EXPECT_EQ(store_->GetJob(job.id)->attempts, 1);
}

TEST_F(Remote, AReleasedJobIsPendingWithoutLosingAnAttemptAndCancelledWhenThatWasAsked) {
  store::Job job = ClaimShear();
  RemoteReport released;
  released.kind = RemoteReport::Kind::kReleased;
  released.reason = "near its time limit (SIGUSR1)";
  EXPECT_EQ(*remote_->Finish(kWorker, job.id, released), Recorded::kReleased);
  EXPECT_EQ(store_->GetJob(job.id)->state, JobState::kPending);
  EXPECT_EQ(store_->GetJob(job.id)->attempts, 0);
  auto events = store_->JobEvents(job.id);
  EXPECT_EQ(events->back().reason, released.reason);

  auto again = remote_->Claim(kWorker, std::nullopt);
  ASSERT_TRUE(again.ok() && again->has_value());
  ASSERT_TRUE(store_->CancelCampaign(1, "test").ok());
  auto beat = remote_->Beat(kWorker, {{job.id, 0.5, "shear", 10, std::nullopt, ""}});
  ASSERT_TRUE(beat.ok());
  EXPECT_EQ(beat->cancel_requested, std::vector<std::int64_t>{job.id});
  // A worker stopped by a signal at that moment gives the job back: it is cancelled instead.
  EXPECT_EQ(*remote_->Finish(kWorker, job.id, released), Recorded::kCancelled);
  EXPECT_EQ(store_->GetJob(job.id)->state, JobState::kCancelled);
}

TEST_F(Remote, AFailureCountsAnAttemptWithTheWorkersReason) {
  store::Job job = ClaimShear();
  RemoteReport failed;
  failed.kind = RemoteReport::Kind::kFailed;
  failed.code = base::StatusCode::kResourceExhausted;
  failed.reason = "relaxation cap hit";
  EXPECT_EQ(*remote_->Finish(kWorker, job.id, failed), Recorded::kRetried);
  store::Job after = *store_->GetJob(job.id);
  EXPECT_EQ(after.state, JobState::kPending);
  EXPECT_NE(after.error.find("relaxation cap hit"), std::string::npos);
  auto beat = remote_->Beat(kWorker, {{job.id, 0.5, "shear", 10, std::nullopt, ""}});
  EXPECT_EQ(beat->lost, std::vector<std::int64_t>{job.id}) << "no longer held";
}

}  // namespace
}  // namespace gs::pool
