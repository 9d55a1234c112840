// The fault suite (label faults): what survives what, measured against the shipped grainsweep
// and the real engine on small jobs.
//   (a) random kill -9 of `serve` and of `run` during a campaign: the database stays intact, no
//       job is lost or done twice, results and fits are byte-identical to an uninterrupted run;
//   (b) truncated and bit-flipped checkpoints, prepared states, result.json and job.h5 files
//       and a damaged database page: each is detected, reported and recomputed or refused;
//   (c) a full disk under --data: a clear error, nothing lost, the campaign finishes once
//       there is room.
// Each test prints what it measured (kills, resumes, wall time).
#include <sys/mount.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <functional>
#include <random>
#include <set>
#include <sstream>

#include "common/wait.h"
#include "e2e/e2e_common.h"

namespace gs::e2e {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using Clock = std::chrono::steady_clock;
using gs::testing::ReadFile;
using gs::testing::WriteFile;

double Seconds(Clock::time_point since) {
  return std::chrono::duration<double>(Clock::now() - since).count();
}

// 5 pressures x 25 amplitudes of 128 grains, seven short cycles each: 130 jobs of about half a
// second, long enough to be killed mid-shear with a checkpoint every 0.03 s.
const char* kKillSpec = R"({"name": "faults-kill",
  "grid": {"pressure_hat": [1e-3, 2e-3, 3e-3, 5e-3, 8e-3],
           "gamma0_over_pressure": {"logspace": {"from": 0.01, "to": 100, "num": 25}},
           "omega_hat_over_2pi": [1e-3], "mu": [1.0]},
  "system": {"N": 128, "seeds": [1]}, "protocol": {"cycles_discard": 1, "cycles_average": 6}})";
constexpr int kKillJobs = 130;

// A small campaign for the damage tests: one packing, three amplitudes.
const char* kSmallSpec = R"({"name": "faults-small",
  "grid": {"pressure_hat": [2e-3], "gamma0_eff": [2e-4, 1e-3, 5e-3],
           "omega_hat_over_2pi": [1e-3], "mu": [1.0]},
  "system": {"N": 64, "seeds": [1]}, "protocol": {"cycles_discard": 1, "cycles_average": 2}})";

// The checks of (a) after a killed campaign finished.
void ExpectSameAsReference(const std::string& db, const std::string& data, const Outcome& ref) {
  EXPECT_EQ(Sql(db, "PRAGMA integrity_check"), "ok");
  EXPECT_EQ(Sql(db, "SELECT COUNT(*) FROM jobs WHERE state = 'done'"), std::to_string(kKillJobs))
      << "no job lost";
  EXPECT_EQ(Sql(db,
                "SELECT job_id FROM events WHERE to_state = 'done' GROUP BY job_id "
                "HAVING COUNT(*) > 1"),
            "")
      << "no job done twice";
  const Outcome got = OutcomeOf(db, data);
  EXPECT_EQ(got.results.size(), ref.results.size());
  int differing = 0;
  for (const auto& [key, text] : ref.results) {
    if (got.results.count(key) == 0 || got.results.at(key) != text) ++differing;
    if (got.files.count(key) == 0 || got.files.at(key) != ref.files.at(key)) ++differing;
  }
  EXPECT_EQ(differing, 0) << "results and result.json byte-identical";
  EXPECT_EQ(got.fits, ref.fits) << "fits byte-identical";
  EXPECT_FALSE(ref.fits.empty());
}

int Count(const std::string& db, const std::string& where) {
  return std::atoi(Sql(db, "SELECT COUNT(*) FROM events WHERE " + where).c_str());
}

// When the kills land: each after some share of the campaign's own progress, not after a time,
// so that all of them land before it ends however fast or loaded the machine is. Kill k waits
// until at least done_before[k] jobs are done (random targets, sorted, spread over the first
// three quarters of the campaign: the last quarter is left for the kills to be outlasted), until
// a job has written a checkpoint since the (re)start (so that there is something to resume
// from, and the kill lands mid-job), and then for a random moment of up to a few checkpoint
// periods more (so that kills fall at any point of a checkpoint's cycle, its rotation included).
class KillPlan {
 public:
  KillPlan(std::uint32_t seed, std::string db, std::string data) : rng_(seed), db_(db) {
    jobs_ = data + "/jobs";
    std::uniform_int_distribution<int> target(0, kKillJobs * 3 / 4);
    for (int& t : done_before_) t = target(rng_);
    std::sort(std::begin(done_before_), std::end(done_before_));
  }
  static constexpr int kKills = 100;

  // Waits until kill `k` is due after a (re)start at `started`, or `over()` (the campaign ended
  // first, a test failure). False, having added the failure, if neither happened in time.
  bool WaitForKill(int k, fs::file_time_type started, const std::function<bool()>& over) {
    std::uniform_real_distribution<double> extra(0.0, 0.1);
    const auto at_least = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                             std::chrono::duration<double>(extra(rng_)));
    const int target = done_before_[k];
    auto due = [&] {
      return over() || (Done() >= target && CheckpointedSince(started) && Clock::now() >= at_least);
    };
    auto seen = [&] {
      return std::to_string(Done()) + " jobs done of the " + std::to_string(target) +
             " this kill waits for; a checkpoint since the start: " +
             (CheckpointedSince(started) ? "yes" : "no");
    };
    const auto result = gs::testing::WaitUntil(
        due, std::chrono::seconds(600), "kill " + std::to_string(k + 1) + " to be due", seen);
    EXPECT_TRUE(result);
    return result;
  }

  int Done() const {
    return std::atoi(Sql(db_, "SELECT COUNT(*) FROM jobs WHERE state = 'done'").c_str());
  }

 private:
  bool CheckpointedSince(fs::file_time_type since) const {
    std::error_code ec;
    for (fs::directory_iterator it(jobs_, ec), end; !ec && it != end; it.increment(ec)) {
      std::error_code stat_ec;
      const auto written = fs::last_write_time(it->path() / "checkpoint", stat_ec);
      if (!stat_ec && written >= since) return true;
    }
    return false;
  }

  std::mt19937 rng_;
  std::string db_, jobs_;
  int done_before_[kKills] = {};
};

class Faults : public ::testing::Test {
 protected:
  // One uninterrupted run of kKillSpec shared by the kill tests of this process.
  static const Outcome& KillReference() {
    static TempDir* dir = new TempDir;  // kept for the whole run
    static const Outcome ref = [] {
      double seconds = 0;
      Outcome o = Reference(*dir, kKillSpec, &seconds);
      std::printf("faults: uninterrupted reference run of %d jobs: %.1f s\n", kKillJobs, seconds);
      return o;
    }();
    return ref;
  }
};

TEST_F(Faults, ServeKilledAHundredTimesAtRandomLosesNothingAndMatchesAnUninterruptedRun) {
  const Outcome& ref = KillReference();
  ASSERT_EQ(ref.results.size(), 125u);
  TempDir dir;
  const std::string db = dir.File("db");
  KillPlan plan(20240917, db, dir.File("data"));
  auto started = fs::file_time_type::clock::now();
  auto server =
      std::make_unique<Server>(dir, ServeConfig{2, 0, {}, true, {"--checkpoint-seconds", "0.03"}});
  auto client = std::make_unique<api::ApiClient>(server->Url());
  const auto id = SubmitOk(*client, kKillSpec);
  ASSERT_GT(id, 0);
  const auto t0 = Clock::now();
  int kills = 0, integrity_failures = 0;
  bool finished = false;
  auto campaign_over = [&] {
    return Sql(db, "SELECT COUNT(*) FROM jobs WHERE state IN ('pending', 'running')") == "0";
  };
  while (kills < KillPlan::kKills) {
    ASSERT_TRUE(plan.WaitForKill(kills, started, campaign_over));
    if (campaign_over()) {
      finished = true;
      break;
    }
    server->Kill9();
    ++kills;
    if (Sql(db, "PRAGMA integrity_check") != "ok") ++integrity_failures;
    started = fs::file_time_type::clock::now();
    server->Start();
    client = std::make_unique<api::ApiClient>(server->Url());
  }
  json s = WaitCampaign(*client, id, Finished, 900);
  const double wall = Seconds(t0);
  EXPECT_EQ(s["state"], "done");
  server->Terminate();
  EXPECT_EQ(integrity_failures, 0);
  ExpectSameAsReference(db, dir.File("data"), ref);
  const int resumed = Count(db, "to_state = 'notice' AND reason LIKE 'resumed from checkpoint%'");
  const int reclaimed = Count(db, "reason LIKE '%reclaimed%'");
  const int reused = Count(db, "to_state = 'notice' AND reason LIKE '%not computed again%'");
  const int rejected = Count(db, "to_state = 'notice' AND reason LIKE 'finished files rejected%'");
  std::printf(
      "faults: serve killed %d times%s in %.1f s; %d jobs reclaimed, %d resumed from a "
      "checkpoint, %d finished results found on disk before their commit, %d partial "
      "ones set aside; at most %s interruptions of one job; 0 lost, 0 done twice\n",
      kills, finished ? " (the campaign finished first)" : "", wall, reclaimed, resumed, reused,
      rejected, Sql(db, "SELECT MAX(interruptions) FROM jobs").c_str());
  RecordProperty("kills", kills);
  RecordProperty("resumed", resumed);
  EXPECT_EQ(kills, KillPlan::kKills) << "the campaign should outlast the kills";
  EXPECT_GT(resumed, 0);
}

// A hundred kills cost little more than the campaign itself: each kill waits for the campaign's
// progress (KillPlan), and each restart resumes what the checkpoints kept, so the kills land
// while the campaign runs and the last run finishes it.
TEST_F(Faults, RunKilledAHundredTimesAtRandomLosesNothingAndMatchesAnUninterruptedRun) {
  const Outcome& ref = KillReference();
  TempDir dir;
  WriteFile(dir.File("spec.json"), kKillSpec);
  const std::string db = dir.File("db");
  const std::vector<std::string> args = {
      "run", dir.File("spec.json"),  "--db", db, "--data", dir.File("data"), "--workers",
      "2",   "--checkpoint-seconds", "0.03"};
  KillPlan plan(7, db, dir.File("data"));
  const auto t0 = Clock::now();
  int kills = 0, integrity_failures = 0, status = -1;
  bool finished_first = false;
  for (;;) {
    const auto started = fs::file_time_type::clock::now();
    Grainsweep run(args, {}, dir.File("run.out"), dir.File("run.err"));
    if (kills >= KillPlan::kKills) {
      ASSERT_TRUE(run.WaitFor(900, status));
      break;
    }
    auto exited = [&] { return run.WaitFor(0, status); };
    ASSERT_TRUE(plan.WaitForKill(kills, started, exited));
    if (exited()) {
      finished_first = true;
      break;
    }
    run.Signal(SIGKILL);
    run.Wait();
    ++kills;
    if (Sql(db, "PRAGMA integrity_check") != "ok") ++integrity_failures;
  }
  const double wall = Seconds(t0);
  EXPECT_EQ(status, 0) << ReadFile(dir.File("run.err"));
  EXPECT_EQ(integrity_failures, 0);
  ExpectSameAsReference(db, dir.File("data"), ref);
  const int resumed = Count(db, "to_state = 'notice' AND reason LIKE 'resumed from checkpoint%'");
  std::printf(
      "faults: run killed %d times%s in %.1f s; %d resumes from a checkpoint; at most %s "
      "interruptions of one job; 0 lost, 0 done twice\n",
      kills, finished_first ? " (the run ended first)" : "", wall, resumed,
      Sql(db, "SELECT MAX(interruptions) FROM jobs").c_str());
  RecordProperty("kills", kills);
  RecordProperty("resumed", resumed);
  EXPECT_EQ(kills, KillPlan::kKills) << "the campaign should outlast the kills";
  EXPECT_GT(resumed, 0);
}

// ---- (b) damaged files ----------------------------------------------------------------------

void FlipByte(const std::string& path, std::uintmax_t offset) {
  std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
  f.seekg(static_cast<std::streamoff>(offset));
  char c = 0;
  f.get(c);
  f.seekp(static_cast<std::streamoff>(offset));
  f.put(static_cast<char>(c ^ 0x04));
}

void Truncate(const std::string& path) {
  fs::resize_file(path, fs::file_size(path) / 2);
}

int RunToEnd(const TempDir& dir, const std::string& db, const std::string& name,
             const std::vector<std::string>& extra = {}, int workers = 2) {
  std::vector<std::string> args = {
      "run",    dir.File("spec.json"), "--db",      db,
      "--data", dir.File("data"),      "--workers", std::to_string(workers)};
  args.insert(args.end(), extra.begin(), extra.end());
  Grainsweep run(args, {}, dir.File(name + ".out"), dir.File(name + ".err"));
  int status = -1;
  EXPECT_TRUE(run.WaitFor(900, status));
  return status;
}

// `grainsweep verify` with `extra`; its exit status, stdout in *out.
int Verify(const TempDir& dir, const std::string& db, std::vector<std::string> extra,
           std::string* out) {
  std::vector<std::string> args = {"verify", "--db", db, "--data", dir.File("data")};
  args.insert(args.end(), extra.begin(), extra.end());
  Grainsweep v(args, {}, dir.File("verify.out"), dir.File("verify.err"));
  const int rc = v.Wait();
  *out = v.Stdout();
  fs::remove(dir.File("verify.out"));
  return rc;
}

std::string Notices(const std::string& db, const std::string& key) {
  return Sql(db, "SELECT e.reason FROM events e JOIN jobs j ON j.id = e.job_id WHERE j.key = '" +
                     key + "' AND e.to_state = 'notice' ORDER BY e.id");
}

TEST_F(Faults, DamagedCheckpointsAreReportedAndJobsResumeFromTheLastGoodOneOrTheStart) {
  const std::string spec = R"({"name": "faults-ckpt",
    "grid": {"pressure_hat": [2e-3], "gamma0_eff": [1e-3, 1e-2], "omega_hat_over_2pi": [1e-4],
             "mu": [1.0]},
    "system": {"N": 128, "seeds": [1]}, "protocol": {"cycles_discard": 1, "cycles_average": 1}})";
  TempDir ref_dir, dir;
  const Outcome ref = Reference(ref_dir, spec);
  WriteFile(dir.File("spec.json"), spec);
  const std::string db = dir.File("db");
  const auto t0 = Clock::now();
  // Both files of a checkpoint's rotation, the latest one written since `since`.
  auto both_checkpoints = [&](const std::string& key, fs::file_time_type since) {
    const std::string d = dir.File("data") + "/jobs/" + key;
    std::error_code ec;
    const auto written = fs::last_write_time(d + "/checkpoint", ec);
    return !ec && written >= since && fs::exists(d + "/checkpoint.prev");
  };
  // Both shear jobs with two checkpoints each, then a crash; again if the kill fell between
  // the two files of a checkpoint's rotation (the old one is renamed before the new one is
  // written). The kill waits for both files, not for the first sight of checkpoint.prev: that
  // comes at the start of a rotation and would put the kill inside it.
  for (int attempt = 0;; ++attempt) {
    ASSERT_LT(attempt, 5);
    const auto started = fs::file_time_type::clock::now();
    Grainsweep run({"run", dir.File("spec.json"), "--db", db, "--data", dir.File("data"),
                    "--workers", "2", "--checkpoint-seconds", "0.2"},
                   {}, dir.File("run1.out"), dir.File("run1.err"));
    auto two_each = [&] {
      int ready = 0;
      for (const auto& [key, text] : ref.results) ready += both_checkpoints(key, started) ? 1 : 0;
      return ready == 2;
    };
    ASSERT_TRUE(gs::testing::WaitUntil(two_each, std::chrono::seconds(300),
                                       "two checkpoints of both shear jobs"));
    run.Signal(SIGKILL);
    run.Wait();
    bool ready = true;
    for (const auto& [key, text] : ref.results) {
      ready = ready && both_checkpoints(key, fs::file_time_type::min());
    }
    if (ready) break;
  }
  const std::string a = ref.results.begin()->first, b = std::next(ref.results.begin())->first;
  const std::string ja = dir.File("data") + "/jobs/" + a, jb = dir.File("data") + "/jobs/" + b;
  ASSERT_FALSE(fs::exists(ja + "/result.json")) << "killed mid-shear";
  Truncate(ja + "/checkpoint");       // the latest one cut short, as a crash might
  FlipByte(jb + "/checkpoint", 100);  // one flipped bit
  Truncate(jb + "/checkpoint.prev");  // and the fallback cut short too
  EXPECT_EQ(RunToEnd(dir, db, "run2"), 0) << ReadFile(dir.File("run2.err"));
  const Outcome got = OutcomeOf(db, dir.File("data"));
  EXPECT_EQ(got.results, ref.results);
  EXPECT_EQ(got.files, ref.files);
  const std::string na = Notices(db, a), nb = Notices(db, b);
  EXPECT_NE(na.find("checkpoint damaged ("), std::string::npos) << na;
  EXPECT_NE(na.find("resumed from checkpoint.prev at shear cycle"), std::string::npos) << na;
  EXPECT_NE(nb.find("checkpoint damaged ("), std::string::npos) << nb;
  EXPECT_NE(nb.find("checkpoint.prev damaged ("), std::string::npos) << nb;
  EXPECT_NE(nb.find("starting from the beginning"), std::string::npos) << nb;
  EXPECT_NE(ReadFile(dir.File("run2.err")).find("resumed from checkpoint.prev"), std::string::npos)
      << "the log line says it too";
  int rejected = 0;
  for (const std::string& d : {ja, jb}) {
    for (const auto& e : fs::directory_iterator(d)) {
      rejected += e.path().filename().string().find(".rejected.") != std::string::npos;
    }
  }
  EXPECT_EQ(rejected, 3) << "each damaged checkpoint is kept aside";
  std::printf(
      "faults: 3 damaged checkpoints detected and reported; results byte-identical "
      "(%.1f s)\n",
      Seconds(t0));
}

TEST_F(Faults, DamagedResultsPackingsAndHdf5FilesAreFoundReportedAndRecomputed) {
  TempDir ref_dir, dir;
  const Outcome ref = Reference(ref_dir, kSmallSpec);
  fs::copy(ref_dir.File("data"), dir.File("data"), fs::copy_options::recursive);
  fs::copy_file(ref_dir.File("db"), dir.File("db"));
  WriteFile(dir.File("spec.json"), kSmallSpec);
  const std::string db = dir.File("db");
  const std::string shear = ref.results.begin()->first;
  const std::string prep = Sql(db, "SELECT key FROM jobs WHERE kind = 'prep'");
  const std::string job_dir = dir.File("data") + "/jobs/" + shear + "/";
  const std::string state = dir.File("data") + "/prepared/" + prep + ".state";
  struct Damage {
    std::string file, path;
    bool truncate;
  } damages[] = {
      {"result.json", job_dir + "result.json", true},
      {"result.json", job_dir + "result.json", false},
      {"job.h5", job_dir + "job.h5", true},
      {"job.h5", job_dir + "job.h5", false},
      {"manifest", job_dir + "manifest", false},
      {"prepared.state", state, true},
      {"prepared.state", state, false},
  };
  const auto t0 = Clock::now();
  int detected = 0, repaired = 0;
  for (const Damage& d : damages) {
    SCOPED_TRACE(d.file + (d.truncate ? " truncated" : " with a flipped bit"));
    if (d.truncate) {
      Truncate(d.path);
    } else {
      FlipByte(d.path, fs::file_size(d.path) * 2 / 3);
    }
    std::string out;
    EXPECT_EQ(Verify(dir, db, {}, &out), 1) << out;
    if (out.find(": " + d.file + " damaged: sha256") != std::string::npos) ++detected;
    EXPECT_EQ(Verify(dir, db, {"--repair"}, &out), 1) << out;
    EXPECT_NE(out.find("requeued 1 jobs"), std::string::npos) << out;
    EXPECT_EQ(RunToEnd(dir, db, "run"), 0) << ReadFile(dir.File("run.err"));
    EXPECT_EQ(Verify(dir, db, {}, &out), 0) << out;
    const Outcome got = OutcomeOf(db, dir.File("data"));
    EXPECT_EQ(got.results, ref.results);
    EXPECT_EQ(got.files, ref.files);
    repaired += got.results == ref.results ? 1 : 0;
  }
  EXPECT_EQ(detected, 7);
  EXPECT_EQ(Count(db, "reason LIKE 'grainsweep verify --repair:%'"), 7);
  // Without verify: the data directory reused by a new database. The runner checks what it
  // finds before trusting it.
  const std::string other = std::next(ref.results.begin())->first;
  FlipByte(job_dir + "result.json", 200);
  Truncate(dir.File("data") + "/jobs/" + other + "/job.h5");
  FlipByte(state, 500);
  const std::string db2 = dir.File("db2");
  EXPECT_EQ(RunToEnd(dir, db2, "run2"), 0) << ReadFile(dir.File("run2.err"));
  EXPECT_EQ(OutcomeOf(db2, dir.File("data")).results, ref.results);
  EXPECT_EQ(OutcomeOf(db2, dir.File("data")).files, ref.files);
  EXPECT_NE(Notices(db2, shear).find("result.json does not match its manifest"), std::string::npos)
      << Notices(db2, shear);
  EXPECT_NE(Notices(db2, other).find("job.h5 does not match its manifest"), std::string::npos)
      << Notices(db2, other);
  EXPECT_NE(Notices(db2, prep).find("rejected"), std::string::npos) << Notices(db2, prep);
  std::printf(
      "faults: %d of 7 damaged files found by verify and recomputed byte-identically; "
      "3 more found by the runner with a new database (%.1f s)\n",
      detected, Seconds(t0));
  EXPECT_EQ(repaired, 7);
}

// The file offset of the 8 bytes SQLite stores for `value` (a REAL: big-endian IEEE 754).
std::size_t FindReal(const std::string& bytes, double value) {
  std::uint64_t bits = 0;
  std::memcpy(&bits, &value, 8);
  std::string pattern(8, '\0');
  for (int k = 0; k < 8; ++k) pattern[k] = static_cast<char>(bits >> (56 - 8 * k));
  return bytes.find(pattern);
}

TEST_F(Faults, ADamagedDatabaseIsRefusedAndNoWrongModulusIsServed) {
  TempDir ref_dir, dir;
  const Outcome ref = Reference(ref_dir, kSmallSpec);
  fs::copy(ref_dir.File("data"), dir.File("data"), fs::copy_options::recursive);
  WriteFile(dir.File("spec.json"), kSmallSpec);
  // A page of junk in the middle of a copy: serve and run refuse it, verify says why.
  const std::string broken = dir.File("broken.db");
  fs::copy_file(ref_dir.File("db"), broken);
  {
    const auto size = fs::file_size(broken);
    std::fstream f(broken, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(static_cast<std::streamoff>(size / 2 / 4096 * 4096));
    const std::string junk(4096, '\x5a');
    f.write(junk.data(), static_cast<std::streamsize>(junk.size()));
  }
  {
    Grainsweep serve({"serve", "--db", broken, "--data", dir.File("data"), "--port",
                      std::to_string(gs::testing::FreePort())},
                     {}, dir.File("s.out"), dir.File("s.err"));
    int status = -1;
    ASSERT_TRUE(serve.WaitFor(60, status)) << "serve must not start on a damaged database";
    EXPECT_EQ(status, 1);
    EXPECT_NE(serve.Stderr().find("failed its check"), std::string::npos) << serve.Stderr();
  }
  EXPECT_EQ(RunToEnd(dir, broken, "broken-run"), 1);
  std::string out;
  EXPECT_EQ(Verify(dir, broken, {}, &out), 1);
  // One flipped bit in a stored modulus: the file stays a valid database, so nothing at the
  // SQLite level can see it; the API must not serve the number and verify must find it.
  const std::string flipped = dir.File("flipped.db");
  fs::copy_file(ref_dir.File("db"), flipped);
  const std::string shear = ref.results.begin()->first;
  const double g =
      std::atof(Sql(flipped,
                    "SELECT printf('%.17g', storage_modulus) FROM results r JOIN jobs j ON "
                    "j.id = r.job_id WHERE j.key = '" +
                        shear + "'")
                    .c_str());
  {
    std::string bytes = ReadFile(flipped);
    const std::size_t at = FindReal(bytes, g);
    ASSERT_NE(at, std::string::npos);
    FlipByte(flipped, at + 1);  // an exponent bit: G' off by a factor of 2^64
  }
  EXPECT_EQ(Sql(flipped, "PRAGMA integrity_check"), "ok");
  fs::copy_file(flipped, dir.File("db"), fs::copy_options::overwrite_existing);
  {
    Server server(dir, ServeConfig{1, 0, {}, true, {}});
    api::ApiClient client(server.Url());
    json results = GetJson(client, "/api/campaigns/1/results");
    int withheld = 0, wrong = 0;
    for (const json& r : results["results"]) {
      if (r["key"] != shear) continue;
      withheld += r["storage_modulus"].is_null() && r.contains("integrity_error");
      wrong += r["storage_modulus"].is_number() && r["storage_modulus"].get<double>() != g;
    }
    EXPECT_EQ(withheld, 1) << results.dump();
    EXPECT_EQ(wrong, 0);
    server.Terminate();
  }
  const std::string db = dir.File("db");
  EXPECT_EQ(Verify(dir, db, {}, &out), 1);
  EXPECT_NE(out.find("database inconsistent: the stored moduli differ from the stored result"),
            std::string::npos)
      << out;
  EXPECT_EQ(Verify(dir, db, {"--repair"}, &out), 1);
  EXPECT_EQ(RunToEnd(dir, db, "repair-run"), 0) << ReadFile(dir.File("repair-run.err"));
  EXPECT_EQ(Verify(dir, db, {}, &out), 0) << out;
  EXPECT_EQ(OutcomeOf(db, dir.File("data")).results, ref.results);
  EXPECT_NE(Notices(db, shear).find("not computed again"), std::string::npos)
      << "its intact files were recorded again";
  std::printf(
      "faults: a junk page refused by serve, run and verify; a flipped modulus withheld "
      "by the API, found by verify, re-recorded from the verified files\n");
}

// ---- (c) a full disk --------------------------------------------------------------------------

// A tmpfs of `bytes` mounted at `path` for the test's lifetime (needs root); else not mounted.
class SmallDisk {
 public:
  SmallDisk(const std::string& path, std::uintmax_t bytes) : path_(path) {
    fs::create_directories(path);
    mounted_ =
        ::mount("tmpfs", path.c_str(), "tmpfs", 0, ("size=" + std::to_string(bytes)).c_str()) == 0;
  }
  ~SmallDisk() {
    if (mounted_) ::umount2(path_.c_str(), MNT_DETACH);
  }
  bool mounted() const { return mounted_; }
  bool Grow(std::uintmax_t bytes) {
    return ::mount("tmpfs", path_.c_str(), "tmpfs", MS_REMOUNT,
                   ("size=" + std::to_string(bytes)).c_str()) == 0;
  }

 private:
  std::string path_;
  bool mounted_ = false;
};

TEST_F(Faults, AFullDiskFailsJobsWithAClearErrorLosesNothingAndTheCampaignFinishesLater) {
  TempDir ref_dir, dir;
  const Outcome ref = Reference(ref_dir, kSmallSpec);
  WriteFile(dir.File("spec.json"), kSmallSpec);
  const std::string data = dir.File("data"), db = dir.File("db");
  // Room for the packing and one finished job, not two.
  std::uintmax_t prepared = 0, job = 0;
  for (const auto& e : fs::recursive_directory_iterator(ref_dir.File("data/prepared"))) {
    if (e.is_regular_file()) prepared += e.file_size();
  }
  for (const auto& e :
       fs::directory_iterator(ref_dir.File("data/jobs/" + ref.results.begin()->first))) {
    job += e.file_size();
  }
  const std::uintmax_t room = (prepared + job * 3 / 2 + 8191) / 4096 * 4096;
  SmallDisk disk(data, room);
  // A file size limit on the process is no stand-in: it binds the database's WAL too, which
  // then fails first. (Runner.AFullDiskFails... covers a file size limit on the job's files.)
  if (!disk.mounted()) GTEST_SKIP() << "cannot mount a tmpfs here (needs root)";
  EXPECT_EQ(RunToEnd(dir, db, "full", {"--max-attempts", "2"}, 1), 1);
  const std::string err = ReadFile(dir.File("full.err"));
  EXPECT_NE(err.find("No space left on device"), std::string::npos) << err;
  const std::string errors = Sql(db, "SELECT error FROM jobs WHERE state = 'failed'");
  EXPECT_NE(errors.find("No space left on device"), std::string::npos) << errors;
  EXPECT_GT(Count(db, "to_state = 'failed' AND reason LIKE '%No space left on device%'"), 0);
  const std::string done_before = Sql(db, "SELECT key FROM jobs WHERE state = 'done' ORDER BY id");
  EXPECT_NE(done_before, "") << "what fit is kept";
  std::string out;
  EXPECT_EQ(Verify(dir, db, {}, &out), 0) << out;
  int leftovers = 0;
  for (const auto& e : fs::recursive_directory_iterator(data)) {
    leftovers += e.path().filename().string().find(".tmp") != std::string::npos;
  }
  EXPECT_EQ(leftovers, 0) << "no temporary file left behind";
  // Room again: resume and run; nothing done before is done again.
  ASSERT_TRUE(disk.Grow(64 << 20));
  {
    Grainsweep resume({"resume", "1", "--db", db}, {}, dir.File("r.out"), dir.File("r.err"));
    EXPECT_EQ(resume.Wait(), 0) << resume.Stderr();
  }
  EXPECT_EQ(RunToEnd(dir, db, "room"), 0) << ReadFile(dir.File("room.err"));
  const Outcome got = OutcomeOf(db, data);
  EXPECT_EQ(got.results, ref.results);
  EXPECT_EQ(got.files, ref.files);
  EXPECT_EQ(Sql(db,
                "SELECT job_id FROM events WHERE to_state = 'done' GROUP BY job_id "
                "HAVING COUNT(*) > 1"),
            "");
  std::printf(
      "faults: a full disk failed %s job(s) with ENOSPC, kept %zu done, and the campaign "
      "finished once there was room\n",
      Sql(db, "SELECT COUNT(DISTINCT job_id) FROM events WHERE to_state = 'failed'").c_str(),
      static_cast<std::size_t>(std::count(done_before.begin(), done_before.end(), '\n') + 1));
}

}  // namespace
}  // namespace gs::e2e
