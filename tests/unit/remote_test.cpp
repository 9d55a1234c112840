// The daemon's side of worker processes (pool/remote.h) on a real store and a real data
// directory: claims with lease secrets, reports checked against the files the daemon expects,
// releases and cancellations, and refusals that change nothing. The HostileWorker tests play a
// pilot that holds the token and reports what it likes: links out of the data directory, FIFOs,
// devices, files edited after their manifest, another job's files, numbers no physics allows,
// keys nobody defined, leases it does not hold.
#include "pool/remote.h"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <future>
#include <string>
#include <thread>
#include <vector>

#include "base/sha256.h"
#include "common/temp_dir.h"
#include "dem/version.h"
#include "graph/graph.h"
#include "pool/disk_check.h"
#include "pool/pool.h"
#include "runner/job_files.h"
#include "spec/spec.h"
#include "store/store.h"

namespace gs::pool {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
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
        "gamma0_eff": [1e-3, 2e-3], "omega_hat_over_2pi": [1e-3], "mu": [1.0]},
        "system": {"N": 64, "seeds": [1]}, "protocol": {"cycles_discard": 1, "cycles_average": 1}})");
    ASSERT_TRUE(spec.ok());
    ASSERT_TRUE(graph::SubmitSpec(*store_, spec.value, 3).ok());
    fs::create_directories(Data());
    RemoteOptions o;
    o.data_dir = Data();
    o.lease_seconds = 60;
    o.max_notices = 5;
    o.max_notice_bytes = 100;
    o.read_deadline_seconds = 5;
    remote_ = std::make_unique<RemoteWorkers>(
        *store_, Fitter{}, o, [this] { ++changes_; }, [](const std::string&) {});
  }

  std::string Data() const { return dir_.File("data"); }

  // A file under the data directory, with the artifact a worker would report for it.
  store::Artifact Put(const std::string& name, const std::string& rel, const std::string& text) {
    const fs::path path = fs::path(Data()) / rel;
    fs::create_directories(path.parent_path());
    std::ofstream(path, std::ios::binary | std::ios::trunc) << text;
    return {name, rel, base::Sha256Hex(text), static_cast<std::int64_t>(text.size())};
  }

  Lease Claim(const char* worker = kWorker) {
    auto lease = remote_->Claim(worker, std::nullopt);
    EXPECT_TRUE(lease.ok() && lease->has_value());
    EXPECT_TRUE(IsLeaseSecret((*lease)->secret));
    return **lease;
  }

  RemoteReport PrepDone(const store::Job& prep) {
    RemoteReport done;
    done.files = {Put("prepared.state", "prepared/" + prep.key + ".state", "state bytes"),
                  Put("prepared.h5", "prepared/" + prep.key + ".h5", "h5 bytes")};
    return done;
  }

  // The shear job, claimed once its preparation is done.
  Lease ClaimShear(const char* worker = kWorker) {
    if (!prep_done_) {
      Lease prep = Claim(worker);
      EXPECT_EQ(prep.job.kind, store::JobKind::kPrep);
      auto done = remote_->Finish(worker, prep.secret, prep.job.id, PrepDone(prep.job));
      EXPECT_TRUE(done.ok()) << done.status().ToString();
      prep_done_ = true;
    }
    Lease shear = Claim(worker);
    EXPECT_EQ(shear.job.kind, store::JobKind::kShear);
    return shear;
  }

  // The result a real engine would write for `job` (the keys that matter to the checks).
  static json ResultOf(const store::Job& job) {
    auto params = ParseJobSpecText(job.params_json);
    EXPECT_TRUE(params.ok());
    json r = GridPointJson(params.value);
    r["job_key"] = job.key;
    r["engine_version"] = dem::EngineVersion();
    r["job"] = JobToJson(params.value);
    r["storage_modulus"] = 0.31;
    r["storage_modulus_err"] = 0.01;
    r["loss_modulus"] = 0.05;
    r["loss_modulus_err"] = 0.002;
    r["phi_mean"] = 0.845;
    r["z_mean"] = 4.1;
    r["cycles_averaged"] = 1;
    return r;
  }

  // Writes result.json, job.h5 and the manifest of `job` holding `result`; the report of them.
  RemoteReport ShearDone(const store::Job& job, const json& result,
                         const std::string& engine = dem::EngineVersion()) {
    RemoteReport r;
    r.result = result;
    const std::string dir = "jobs/" + job.key + "/";
    r.files.push_back(Put("result.json", dir + "result.json", result.dump(2) + "\n"));
    r.files.push_back(Put("job.h5", dir + "job.h5", "h5 of " + job.key));
    Manifest m{job.key, engine, {}};
    for (const store::Artifact& f : r.files) {
      m.files.push_back({f.name, "", f.sha256, static_cast<std::uint64_t>(f.bytes)});
    }
    const fs::path manifest = fs::path(Data()) / dir / "manifest";
    EXPECT_TRUE(WriteManifest(manifest.string(), m).ok());
    auto d = DigestFile("manifest", manifest.string());
    r.files.push_back(
        {"manifest", dir + "manifest", d->sha256, static_cast<std::int64_t>(d->bytes)});
    return r;
  }

  // The refusal's code, after checking that the job is still running under its lease and that
  // no result was recorded: a refused report changes nothing.
  base::StatusCode Refused(const Lease& lease, const RemoteReport& report,
                           std::string* message = nullptr) {
    auto recorded = remote_->Finish(kWorker, lease.secret, lease.job.id, report);
    EXPECT_FALSE(recorded.ok());
    if (message != nullptr) *message = recorded.status().message();
    auto after = store_->GetJob(lease.job.id);
    EXPECT_EQ(after->state, JobState::kRunning);
    EXPECT_EQ(after->lease_owner, LeaseOwner(kWorker, lease.secret));
    EXPECT_TRUE(store_->CampaignResults(1)->empty());
    return recorded.status().code();
  }

  gs::testing::TempDir dir_{"gs-remote"};
  std::unique_ptr<store::Store> store_;
  std::unique_ptr<RemoteWorkers> remote_;
  int changes_ = 0;
  bool prep_done_ = false;
};

TEST_F(Remote, WorkerIdsOfAnotherShapeAreRefused) {
  for (const char* bad :
       {"", "host:1:2", "slurm:", "worker:has space", "nothing-here", "worker:a#b:1:2"}) {
    EXPECT_EQ(remote_->Claim(bad, std::nullopt).status().code(), base::StatusCode::kInvalidArgument)
        << bad;
  }
  EXPECT_EQ(store_->CountAllJobs()->running, 0);
}

TEST_F(Remote, APlaceIsReadOffAWorkerIdAndOffTheLeaseOwnerOfItsJob) {
  auto place = PlaceOfWorker(kWorker);
  ASSERT_TRUE(place.has_value());
  EXPECT_EQ(place->slurm_job, "41_2");
  EXPECT_EQ(place->node, "node7");
  auto leased = PlaceOfWorker(LeaseOwner(kWorker, std::string(32, 'a')));
  ASSERT_TRUE(leased.has_value());
  EXPECT_EQ(leased->slurm_job, "41_2");
  EXPECT_EQ(leased->node, "node7");
  auto local = PlaceOfWorker(kOther);
  ASSERT_TRUE(local.has_value());
  EXPECT_EQ(local->slurm_job, "");
  EXPECT_EQ(local->node, "node8");
  EXPECT_FALSE(PlaceOfWorker("node7:1234:99").has_value()) << "a thread owner is no worker";
}

TEST_F(Remote, EachClaimHasItsOwnSecretWhichTheStoredOwnerDoesNotReveal) {
  Lease a = Claim();
  ASSERT_TRUE(remote_->Finish(kWorker, a.secret, a.job.id, PrepDone(a.job)).ok());
  Lease b = Claim();
  EXPECT_NE(a.secret, b.secret);
  const std::string owner = store_->GetJob(b.job.id)->lease_owner;
  EXPECT_EQ(owner.rfind(std::string(kWorker) + "#", 0), 0u) << owner;
  EXPECT_EQ(owner.find(b.secret), std::string::npos) << "the secret itself is stored nowhere";
}

TEST_F(Remote, AShearResultMatchingItsFilesIsStoredAndCompletesTheJob) {
  Lease lease = ClaimShear();
  const int before = changes_;
  auto recorded = remote_->Finish(kWorker, lease.secret, lease.job.id,
                                  ShearDone(lease.job, ResultOf(lease.job)));
  ASSERT_TRUE(recorded.ok()) << recorded.status().ToString();
  EXPECT_EQ(*recorded, Recorded::kDone);
  EXPECT_EQ(store_->GetJob(lease.job.id)->state, JobState::kDone);
  EXPECT_GT(changes_, before);
  auto rows = store_->CampaignResults(1);
  ASSERT_EQ(rows->size(), 1u);
  EXPECT_EQ(rows->front().columns.storage_modulus, 0.31);
  auto files = store_->JobArtifacts(lease.job.id);
  ASSERT_EQ(files->size(), 3u);
  EXPECT_EQ(files->front().path.rfind("jobs/" + lease.job.key + "/", 0), 0u);
}

TEST_F(Remote, APreparationsFilesAreWhereItsKeySaysAndBothAreRequired) {
  Lease prep = Claim();
  auto expected = ExpectedFiles(prep.job);
  ASSERT_TRUE(expected.ok());
  ASSERT_EQ(expected->size(), 2u);
  EXPECT_EQ((*expected)[0].relative, "prepared/" + prep.job.key + ".state");
  EXPECT_EQ((*expected)[1].relative, "prepared/" + prep.job.key + ".h5");
  RemoteReport half = PrepDone(prep.job);
  half.files.pop_back();
  EXPECT_EQ(remote_->Finish(kWorker, prep.secret, prep.job.id, half).status().code(),
            base::StatusCode::kInvalidArgument);
  EXPECT_EQ(store_->GetJob(prep.job.id)->state, JobState::kRunning);
}

TEST_F(Remote, AReportThatDoesNotMatchTheFilesIsRefusedAndChangesNothing) {
  Lease lease = ClaimShear();
  RemoteReport lying = ShearDone(lease.job, ResultOf(lease.job));
  lying.result["storage_modulus"] = 0.99;  // not what result.json holds
  EXPECT_EQ(Refused(lease, lying), base::StatusCode::kInvalidArgument);

  RemoteReport wrong_digest = ShearDone(lease.job, ResultOf(lease.job));
  wrong_digest.files[0].sha256[0] = wrong_digest.files[0].sha256[0] == 'a' ? 'b' : 'a';
  EXPECT_EQ(Refused(lease, wrong_digest), base::StatusCode::kInvalidArgument);

  RemoteReport no_files;
  no_files.result = ResultOf(lease.job);
  EXPECT_EQ(Refused(lease, no_files), base::StatusCode::kInvalidArgument);

  RemoteReport twice = ShearDone(lease.job, ResultOf(lease.job));
  twice.files[1] = twice.files[0];
  EXPECT_EQ(Refused(lease, twice), base::StatusCode::kInvalidArgument);
}

TEST_F(Remote, AWorkerCannotReportOnAJobItDoesNotHold) {
  Lease lease = ClaimShear();
  RemoteReport failed;
  failed.kind = RemoteReport::Kind::kFailed;
  failed.reason = "not mine";
  EXPECT_EQ(remote_->Finish(kOther, lease.secret, lease.job.id, failed).status().code(),
            base::StatusCode::kFailedPrecondition);
  EXPECT_EQ(store_->GetJob(lease.job.id)->state, JobState::kRunning);
  EXPECT_EQ(store_->GetJob(lease.job.id)->attempts, 1);
}

TEST_F(Remote, AReleasedJobIsPendingWithoutLosingAnAttemptAndCancelledWhenThatWasAsked) {
  Lease lease = ClaimShear();
  RemoteReport released;
  released.kind = RemoteReport::Kind::kReleased;
  released.reason = "near its time limit (SIGUSR1)";
  EXPECT_EQ(*remote_->Finish(kWorker, lease.secret, lease.job.id, released), Recorded::kReleased);
  EXPECT_EQ(store_->GetJob(lease.job.id)->state, JobState::kPending);
  EXPECT_EQ(store_->GetJob(lease.job.id)->attempts, 0);
  auto events = store_->JobEvents(lease.job.id);
  EXPECT_EQ(events->back().reason, released.reason);

  Lease again = Claim();
  ASSERT_EQ(again.job.id, lease.job.id);
  EXPECT_EQ(remote_->Finish(kWorker, lease.secret, lease.job.id, released).status().code(),
            base::StatusCode::kFailedPrecondition)
      << "the first lease's secret does not speak for the second";
  ASSERT_TRUE(store_->CancelCampaign(1, "test").ok());
  auto beat =
      remote_->Beat(kWorker, {{{again.job.id, 0.5, "shear", 10, std::nullopt, ""}, again.secret}});
  ASSERT_TRUE(beat.ok());
  EXPECT_EQ(beat->cancel_requested, std::vector<std::int64_t>{again.job.id});
  // A worker stopped by a signal at that moment gives the job back: it is cancelled instead.
  EXPECT_EQ(*remote_->Finish(kWorker, again.secret, again.job.id, released), Recorded::kCancelled);
  EXPECT_EQ(store_->GetJob(again.job.id)->state, JobState::kCancelled);
}

TEST_F(Remote, AFailureCountsAnAttemptWithTheWorkersReason) {
  Lease lease = ClaimShear();
  RemoteReport failed;
  failed.kind = RemoteReport::Kind::kFailed;
  failed.code = base::StatusCode::kResourceExhausted;
  failed.reason = "relaxation cap hit";
  EXPECT_EQ(*remote_->Finish(kWorker, lease.secret, lease.job.id, failed), Recorded::kRetried);
  store::Job after = *store_->GetJob(lease.job.id);
  EXPECT_EQ(after.state, JobState::kPending);
  EXPECT_NE(after.error.find("relaxation cap hit"), std::string::npos);
  auto beat =
      remote_->Beat(kWorker, {{{lease.job.id, 0.5, "shear", 10, std::nullopt, ""}, lease.secret}});
  EXPECT_EQ(beat->lost, std::vector<std::int64_t>{lease.job.id}) << "no longer held";
}

// ---- a rogue pilot with the token ------------------------------------------------------------

TEST_F(Remote, HostileWorkerWithoutTheLeaseCanNeitherBeatNorFinishNorPostNotices) {
  Lease lease = ClaimShear();
  const RemoteReport done = ShearDone(lease.job, ResultOf(lease.job));
  // The worker id alone (public in the job view) is no credential.
  EXPECT_EQ(remote_->Finish(kWorker, "", lease.job.id, done).status().code(),
            base::StatusCode::kInvalidArgument);
  const std::string guess(32, '0');
  EXPECT_EQ(remote_->Finish(kWorker, guess, lease.job.id, done).status().code(),
            base::StatusCode::kFailedPrecondition);
  auto beat =
      remote_->Beat(kWorker, {{{lease.job.id, 0.9, "forged", 1e9, std::nullopt, ""}, guess}});
  ASSERT_TRUE(beat.ok());
  EXPECT_EQ(beat->lost, std::vector<std::int64_t>{lease.job.id});
  EXPECT_EQ(
      remote_->Beat(kWorker, {{{lease.job.id, 0.9, "x", 1, std::nullopt, ""}, ""}}).status().code(),
      base::StatusCode::kInvalidArgument);
  EXPECT_EQ(remote_->Notice(kWorker, guess, lease.job.id, "forged").code(),
            base::StatusCode::kFailedPrecondition);
  const store::Job after = *store_->GetJob(lease.job.id);
  EXPECT_EQ(after.state, JobState::kRunning);
  EXPECT_NE(after.stage, "forged");
  EXPECT_NE(after.progress, 0.9);
  const auto events = store_->JobEvents(lease.job.id);
  for (const store::Event& e : *events) EXPECT_NE(e.reason, "forged");
  // The holder of the lease still finishes.
  EXPECT_EQ(*remote_->Finish(kWorker, lease.secret, lease.job.id, done), Recorded::kDone);
}

TEST_F(Remote, HostileWorkerNoticesAreBoundedInCountAndSize) {
  Lease lease = ClaimShear();
  int dropped = 0;
  for (int i = 0; i < 9; ++i) {
    bool was_dropped = false;
    ASSERT_TRUE(
        remote_->Notice(kWorker, lease.secret, lease.job.id, std::string(5000, 'n'), &was_dropped)
            .ok());
    dropped += was_dropped ? 1 : 0;
  }
  EXPECT_EQ(dropped, 4);
  int notices = 0;
  const auto events = store_->JobEvents(lease.job.id);
  for (const store::Event& e : *events) {
    if (e.to_state != "notice") continue;
    ++notices;
    EXPECT_EQ(e.reason.size(), 100u);
  }
  EXPECT_EQ(notices, 5);
}

TEST_F(Remote, HostileWorkerALinkToAFileOutsideIsRefusedWithoutDescribingThatFile) {
  Lease lease = ClaimShear();
  RemoteReport report = ShearDone(lease.job, ResultOf(lease.job));
  const std::string outside = dir_.File("secret.txt");
  const std::string secret_text = "root:x:0:0:root:/root:/bin/bash\n";
  std::ofstream(outside) << secret_text;
  const fs::path result = fs::path(Data()) / report.files[0].path;
  fs::remove(result);
  fs::create_symlink(outside, result);
  report.files[0].sha256 = std::string(64, '0');
  report.files[0].bytes = 1;
  std::string message;
  EXPECT_EQ(Refused(lease, report, &message), base::StatusCode::kInvalidArgument);
  EXPECT_NE(message.find("symbolic link"), std::string::npos) << message;
  EXPECT_EQ(message.find(base::Sha256Hex(secret_text)), std::string::npos) << message;
  EXPECT_EQ(message.find(std::to_string(secret_text.size()) + " bytes"), std::string::npos)
      << message;
  EXPECT_EQ(message.find("secret.txt"), std::string::npos) << message;
}

TEST_F(Remote, HostileWorkerALinkedDirectoryIsNotFollowed) {
  Lease lease = ClaimShear();
  RemoteReport report = ShearDone(lease.job, ResultOf(lease.job));
  // The job's whole folder moved outside, a link left in its place: the same bytes, the same
  // digests, and still refused, since nothing outside the data directory is opened.
  const fs::path folder = fs::path(Data()) / "jobs" / lease.job.key;
  const fs::path moved = dir_.File("elsewhere");
  fs::rename(folder, moved);
  fs::create_directory_symlink(moved, folder);
  std::string message;
  EXPECT_EQ(Refused(lease, report, &message), base::StatusCode::kInvalidArgument);
  EXPECT_NE(message.find("symbolic link"), std::string::npos) << message;
}

TEST_F(Remote, HostileWorkerPathsOtherThanTheJobsOwnAreRefusedEvenWithMatchingDigests) {
  Lease lease = ClaimShear();
  const RemoteReport good = ShearDone(lease.job, ResultOf(lease.job));
  const std::string bytes = ResultOf(lease.job).dump(2) + "\n";
  // The same bytes (so the same digest) outside the data directory and elsewhere inside it.
  std::ofstream(dir_.File("copy.json")) << bytes;
  Put("result.json", "jobs/elsewhere/result.json", bytes);
  for (const std::string& path : {std::string("../copy.json"), dir_.File("copy.json"),
                                  std::string("jobs/elsewhere/result.json"),
                                  "jobs/" + lease.job.key + "/../elsewhere/result.json"}) {
    RemoteReport moved = good;
    moved.files[0].path = path;
    std::string message;
    EXPECT_EQ(Refused(lease, moved, &message), base::StatusCode::kInvalidArgument) << path;
    EXPECT_NE(message.find("jobs/" + lease.job.key + "/result.json"), std::string::npos) << message;
  }
}

TEST_F(Remote, HostileWorkerAFifoOrADeviceHoldsNoThread) {
  Lease lease = ClaimShear();
  RemoteReport report = ShearDone(lease.job, ResultOf(lease.job));
  const fs::path h5 = fs::path(Data()) / report.files[1].path;
  fs::remove(h5);
  ASSERT_EQ(mkfifo(h5.c_str(), 0600), 0);
  // Opened without O_NONBLOCK, a FIFO with no writer would block this call forever.
  auto answer = std::async(std::launch::async, [&] {
    return remote_->Finish(kWorker, lease.secret, lease.job.id, report).status();
  });
  ASSERT_EQ(answer.wait_for(std::chrono::seconds(20)), std::future_status::ready)
      << "a FIFO held the finish";
  base::Status fifo = answer.get();
  EXPECT_EQ(fifo.code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(fifo.message().find("not a regular file"), std::string::npos) << fifo.message();
  fs::remove(h5);
  fs::create_symlink("/dev/zero", h5);
  EXPECT_EQ(Refused(lease, report), base::StatusCode::kInvalidArgument);
  fs::remove(h5);
  // A device node itself, where this process may make one (root).
  if (mknod(h5.c_str(), S_IFCHR | 0600, makedev(1, 5)) == 0) {
    std::string message;
    EXPECT_EQ(Refused(lease, report, &message), base::StatusCode::kInvalidArgument);
    EXPECT_NE(message.find("not a regular file"), std::string::npos) << message;
  }
}

TEST_F(Remote, HostileWorkerAResultEditedAfterItsManifestIsRefused) {
  Lease lease = ClaimShear();
  RemoteReport report = ShearDone(lease.job, ResultOf(lease.job));
  json edited = ResultOf(lease.job);
  edited["storage_modulus"] = 99.0;
  // result.json rewritten, and the report made to agree with it; the manifest left alone.
  report.files[0] = Put("result.json", report.files[0].path, edited.dump(2) + "\n");
  report.result = edited;
  std::string message;
  EXPECT_EQ(Refused(lease, report, &message), base::StatusCode::kInvalidArgument);
  EXPECT_NE(message.find("manifest"), std::string::npos) << message;
}

TEST_F(Remote, HostileWorkerAnotherJobsFilesUnderThisJobsNameAreRefused) {
  Lease lease = ClaimShear();
  Lease other = Claim();
  ASSERT_NE(other.job.id, lease.job.id);
  // The other job's complete, consistent files copied into this job's folder.
  const RemoteReport theirs = ShearDone(other.job, ResultOf(other.job));
  const fs::path from = fs::path(Data()) / "jobs" / other.job.key;
  const fs::path to = fs::path(Data()) / "jobs" / lease.job.key;
  fs::remove_all(to);
  fs::copy(from, to, fs::copy_options::recursive);
  RemoteReport report = theirs;
  for (store::Artifact& f : report.files) {
    f.path = "jobs/" + lease.job.key + "/" + f.name;
  }
  std::string message;
  EXPECT_EQ(Refused(lease, report, &message), base::StatusCode::kInvalidArgument);
  EXPECT_NE(message.find(other.job.key), std::string::npos) << message;
}

TEST_F(Remote, HostileWorkerAShearJobWithoutJobH5IsRefused) {
  Lease lease = ClaimShear();
  RemoteReport report = ShearDone(lease.job, ResultOf(lease.job));
  report.files.erase(report.files.begin() + 1);
  EXPECT_EQ(Refused(lease, report), base::StatusCode::kInvalidArgument);
}

TEST_F(Remote, HostileWorkerNumbersNoPhysicsAllowsAreRefused) {
  Lease lease = ClaimShear();
  const std::vector<std::pair<const char*, json>> bad = {
      {"storage_modulus", 1e308}, {"loss_modulus", -1e308}, {"storage_modulus", nullptr},
      {"phi_mean", 1.5},          {"z_mean", -1},           {"storage_modulus_err", -0.1},
      {"storage_modulus", "0.3"}, {"cycles_averaged", 0}};
  for (const auto& [key, value] : bad) {
    json result = ResultOf(lease.job);
    result[key] = value;
    std::string message;
    EXPECT_EQ(Refused(lease, ShearDone(lease.job, result), &message),
              base::StatusCode::kInvalidArgument)
        << key << " = " << value;
    EXPECT_NE(message.find(key), std::string::npos) << message;
  }
}

TEST_F(Remote, HostileWorkerKeysNobodyDefinedNeverReachTheStore) {
  Lease lease = ClaimShear();
  for (const char* key : {"=HYPERLINK(\"http://x\")", "a,b\nc", "group/inner", "fake"}) {
    json result = ResultOf(lease.job);
    result[key] = 1.0;
    std::string message;
    EXPECT_EQ(Refused(lease, ShearDone(lease.job, result), &message),
              base::StatusCode::kInvalidArgument)
        << key;
    EXPECT_NE(message.find("unknown key"), std::string::npos) << message;
  }
}

TEST_F(Remote, HostileWorkerAResultOfAnotherPointKeyOrEngineIsRefused) {
  Lease lease = ClaimShear();
  json point = ResultOf(lease.job);
  point["gamma0_eff"] = point["gamma0_eff"].get<double>() * 2;
  EXPECT_EQ(Refused(lease, ShearDone(lease.job, point)), base::StatusCode::kInvalidArgument);
  json key = ResultOf(lease.job);
  key["job_key"] = std::string(64, 'f');
  EXPECT_EQ(Refused(lease, ShearDone(lease.job, key)), base::StatusCode::kInvalidArgument);
  json spec = ResultOf(lease.job);
  spec["job"]["protocol"]["cycles_average"] = 7;
  EXPECT_EQ(Refused(lease, ShearDone(lease.job, spec)), base::StatusCode::kInvalidArgument);
  std::string message;
  EXPECT_EQ(Refused(lease, ShearDone(lease.job, ResultOf(lease.job), "old-build"), &message),
            base::StatusCode::kInvalidArgument);
  EXPECT_NE(message.find("old-build"), std::string::npos) << message;
}

// ---- what the disk says about jobs the database records otherwise (pool/disk_check.h) --------

TEST_F(Remote, AtStartupACompletionTheDatabaseLostIsFoundOnDiskAndSaidInAnEvent) {
  Lease lease = ClaimShear();
  // The job's files finished and intact, but the completion never reached the database.
  ShearDone(lease.job, ResultOf(lease.job));
  RemoteReport released;
  released.kind = RemoteReport::Kind::kReleased;
  released.reason = "lost";
  ASSERT_TRUE(remote_->Finish(kWorker, lease.secret, lease.job.id, released).ok());
  auto noted = NoteResultsOnDisk(*store_, Data(), "daemon:start");
  ASSERT_TRUE(noted.ok()) << noted.status().ToString();
  EXPECT_EQ(*noted, 1);
  const auto events = store_->JobEvents(lease.job.id);
  ASSERT_FALSE(events->empty());
  EXPECT_EQ(events->back().to_state, "notice");
  EXPECT_NE(events->back().reason.find("finished files are on disk"), std::string::npos);
  EXPECT_EQ(events->back().owner, "daemon:start");
  // A manifest that does not vouch for the files is no completion.
  const fs::path h5 = fs::path(Data()) / "jobs" / lease.job.key / "job.h5";
  std::ofstream(h5, std::ios::app) << "changed";
  EXPECT_EQ(*NoteResultsOnDisk(*store_, Data(), "daemon:start"), 0);
}

TEST_F(Remote, AClaimOfAJobWhoseRecordedCheckpointIsGoneSaysItStartsAgain) {
  Lease lease = ClaimShear();
  const fs::path dir = fs::path(Data()) / "jobs" / lease.job.key;
  fs::create_directories(dir);
  std::ofstream(dir / "checkpoint") << "state";
  ASSERT_TRUE(remote_
                  ->Beat(kWorker, {{{lease.job.id, 0.5, "shear", 1, std::nullopt,
                                     (dir / "checkpoint").string()},
                                    lease.secret}})
                  .ok());
  RemoteReport released;
  released.kind = RemoteReport::Kind::kReleased;
  released.reason = "stopped";
  ASSERT_TRUE(remote_->Finish(kWorker, lease.secret, lease.job.id, released).ok());
  const auto notices = [&] {
    int n = 0;
    const auto events = store_->JobEvents(lease.job.id);
    for (const store::Event& e : *events) {
      n += e.reason.find("checkpoint is gone") != std::string::npos ? 1 : 0;
    }
    return n;
  };
  Lease kept = Claim();  // its checkpoint is there: nothing to say
  ASSERT_EQ(kept.job.id, lease.job.id);
  EXPECT_EQ(notices(), 0);
  ASSERT_TRUE(remote_->Finish(kWorker, kept.secret, kept.job.id, released).ok());
  fs::remove(dir / "checkpoint");
  Lease again = Claim();
  ASSERT_EQ(again.job.id, lease.job.id);
  EXPECT_EQ(notices(), 1);
}

// Heartbeats of many workers at once are written in shared transactions: each caller still gets
// its own answer, and every job keeps the last progress its worker sent.
TEST_F(Remote, ConcurrentHeartbeatsOfManyWorkersAreEachRecorded) {
  auto spec = ParseSweepSpec(R"({"name": "many", "grid": {"pressure_hat": [1e-3],
      "gamma0_eff": {"logspace": {"from": 1e-5, "to": 1e-1, "num": 16}},
      "omega_hat_over_2pi": [1e-3], "mu": [1.0]},
      "system": {"N": 64, "seeds": [2]}, "protocol": {"cycles_discard": 1, "cycles_average": 1}})");
  ASSERT_TRUE(spec.ok());
  auto submitted = graph::SubmitSpec(*store_, spec.value, 3);
  ASSERT_TRUE(submitted.ok());
  const std::int64_t campaign = submitted->campaign_id;
  auto prep = remote_->Claim(kWorker, campaign);
  ASSERT_TRUE(prep.ok() && prep->has_value());
  ASSERT_TRUE(
      remote_->Finish(kWorker, (*prep)->secret, (*prep)->job.id, PrepDone((*prep)->job)).ok());
  constexpr int kWorkers = 8, kBeats = 40;
  std::vector<std::string> ids;
  std::vector<Lease> leases;
  for (int w = 0; w < kWorkers; ++w) {
    ids.push_back("slurm:" + std::to_string(100 + w) + ":n:1:1");
    auto job = remote_->Claim(ids.back(), campaign);
    ASSERT_TRUE(job.ok() && job->has_value());
    leases.push_back(**job);
  }
  std::atomic<int> wrong{0};
  std::vector<std::thread> threads;
  for (int w = 0; w < kWorkers; ++w) {
    threads.emplace_back([&, w] {
      const Lease& mine = leases[static_cast<std::size_t>(w)];
      for (int k = 1; k <= kBeats; ++k) {
        const double progress = static_cast<double>(k) / kBeats;
        auto r = remote_->Beat(
            ids[static_cast<std::size_t>(w)],
            {{{mine.job.id, progress, "shear", 1.0 * w, std::nullopt, ""}, mine.secret}});
        if (!r.ok() || !r->lost.empty() || !r->cancel_requested.empty()) ++wrong;
      }
      // Another worker's job is not this worker's to renew, with its own secret or the other's.
      const Lease& theirs = leases[static_cast<std::size_t>((w + 1) % kWorkers)];
      for (const std::string& secret : {mine.secret, theirs.secret}) {
        auto other = remote_->Beat(ids[static_cast<std::size_t>(w)],
                                   {{{theirs.job.id, 0.5, "x", 0, std::nullopt, ""}, secret}});
        if (!other.ok() || other->lost.size() != 1) ++wrong;
      }
    });
  }
  for (auto& t : threads) t.join();
  EXPECT_EQ(wrong.load(), 0);
  for (int w = 0; w < kWorkers; ++w) {
    const Lease& mine = leases[static_cast<std::size_t>(w)];
    auto job = store_->GetJob(mine.job.id);
    EXPECT_EQ(job->progress, 1.0);
    EXPECT_EQ(job->steps_per_s, 1.0 * w);
    EXPECT_EQ(job->lease_owner, LeaseOwner(ids[static_cast<std::size_t>(w)], mine.secret));
  }
}

}  // namespace
}  // namespace gs::pool
