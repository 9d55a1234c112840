// The job store: migrations, the job graph of a spec, state transitions, leases, dedup,
// cancel/resume, a full disk and kill -9 consistency.
#include "store/store.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <sqlite3.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <thread>

#include "common/temp_dir.h"
#include "graph/graph.h"
#include "spec/spec.h"
#include "store/migrations.h"

namespace gs::store {
namespace {

namespace fs = std::filesystem;

// A temp dir named gs-store-XXXXXX.
struct TempDir : gs::testing::TempDir {
  TempDir() : gs::testing::TempDir("gs-store") {}
};

std::string SpecText(const std::string& name, const std::string& pressures,
                     const std::string& gammas, const std::string& seeds = "[1]",
                     const std::string& mus = "[1.0]") {
  return R"({"name": ")" + name + R"(", "grid": {"pressure_hat": )" + pressures +
         R"(, "gamma0_eff": )" + gammas + R"(, "omega_hat_over_2pi": [1e-3], "mu": )" + mus +
         R"(}, "system": {"N": 64, "seeds": )" + seeds +
         R"(}, "protocol": {"cycles_discard": 1, "cycles_average": 1}})";
}

SweepSpec Spec(const std::string& text) {
  auto spec = ParseSweepSpec(text);
  EXPECT_TRUE(spec.ok()) << FormatProblems(spec.problems);
  return spec.value;
}

// A clock the test moves by hand.
struct FakeClock {
  std::shared_ptr<std::atomic<double>> now = std::make_shared<std::atomic<double>>(1.0e9);
  std::function<double()> Fn() const {
    auto n = now;
    return [n] { return n->load(); };
  }
  void Advance(double s) { now->store(now->load() + s); }
};

std::unique_ptr<Store> OpenOrDie(const std::string& path, StoreOptions o = {}) {
  auto s = Store::Open(path, std::move(o));
  EXPECT_TRUE(s.ok()) << s.status().ToString();
  return s.ok() ? std::move(s).value() : nullptr;
}

std::int64_t Count(Store& s, const std::string& table) {
  auto r = s.QueryTextForTest("SELECT COUNT(*) FROM " + table);
  EXPECT_TRUE(r.ok()) << r.status().ToString();
  return r.ok() ? std::stoll(*r) : -1;
}

std::string Integrity(Store& s) {
  auto r = s.QueryTextForTest("PRAGMA integrity_check");
  return r.ok() ? *r : r.status().ToString();
}

std::string SchemaDump(Store& s) {
  auto r = s.QueryTextForTest("SELECT type, name, sql FROM sqlite_master ORDER BY type, name");
  return r.ok() ? *r : r.status().ToString();
}

TEST(Migrations, ApplyOnceAndSetUserVersion) {
  TempDir dir;
  auto s = OpenOrDie(dir.File("db"));
  ASSERT_TRUE(s);
  auto v = s->SchemaVersion();
  ASSERT_TRUE(v.ok());
  EXPECT_EQ(*v, LatestSchemaVersion());
  EXPECT_GE(LatestSchemaVersion(), 1);
  for (const char* table : {"campaigns", "jobs", "campaign_jobs", "results", "fits", "events"}) {
    EXPECT_EQ(Count(*s, table), 0) << table;
  }
  EXPECT_EQ(*s->QueryTextForTest("PRAGMA journal_mode"), "wal");
  EXPECT_EQ(*s->QueryTextForTest("PRAGMA foreign_keys"), "1");
}

TEST(Migrations, ReopeningIsIdempotent) {
  TempDir dir;
  std::string first;
  {
    auto s = OpenOrDie(dir.File("db"));
    ASSERT_TRUE(s);
    first = SchemaDump(*s);
  }
  auto s = OpenOrDie(dir.File("db"));
  ASSERT_TRUE(s);
  EXPECT_EQ(SchemaDump(*s), first);
  EXPECT_EQ(*s->SchemaVersion(), LatestSchemaVersion());
  // Applying again directly changes nothing either.
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(dir.File("db").c_str(), &db), SQLITE_OK);
  EXPECT_TRUE(ApplyMigrations(db).ok());
  sqlite3_close(db);
  EXPECT_EQ(SchemaDump(*s), first);
}

TEST(Migrations, StepByStepEqualsFresh) {
  // Each migration applied alone, in order, gives the schema that a fresh open gives.
  TempDir dir;
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(dir.File("steps").c_str(), &db), SQLITE_OK);
  for (const Migration& m : Migrations()) {
    ASSERT_EQ(sqlite3_exec(db, m.sql.c_str(), nullptr, nullptr, nullptr), SQLITE_OK) << m.name;
  }
  sqlite3_exec(db, ("PRAGMA user_version = " + std::to_string(LatestSchemaVersion())).c_str(),
               nullptr, nullptr, nullptr);
  sqlite3_close(db);
  auto stepped = OpenOrDie(dir.File("steps"));
  auto fresh = OpenOrDie(dir.File("fresh"));
  ASSERT_TRUE(stepped && fresh);
  EXPECT_EQ(SchemaDump(*stepped), SchemaDump(*fresh));
}

TEST(Migrations, AVersionOneDatabaseWithJobsIsMigratedWithItsCounts) {
  TempDir dir;
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(dir.File("v1").c_str(), &db), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(db, Migrations()[0].sql.c_str(), nullptr, nullptr, nullptr), SQLITE_OK);
  const char* rows =
      "PRAGMA user_version = 1;"
      "INSERT INTO campaigns (id, name, spec_canonical, spec_json, created_at, updated_at) "
      "VALUES (1, 'old', '{}', '{}', 1, 1);"
      "INSERT INTO jobs (id, kind, key, params_json, n, seed, mu, pressure_hat, gamma0_eff, "
      "omega_hat_over_2pi, state, created_at, started_at) VALUES "
      "(1, 'prep', 'p', '{}', 64, 1, 1, 1e-3, 1e-5, 1e-3, 'done', 1, 5),"
      "(2, 'shear', 's1', '{}', 64, 1, 1, 1e-3, 1e-5, 1e-3, 'pending', 1, NULL),"
      "(3, 'shear', 's2', '{}', 64, 1, 1, 1e-3, 1e-4, 1e-3, 'failed', 1, 7);"
      "UPDATE jobs SET prep_job_id = 1 WHERE kind = 'shear';"
      "INSERT INTO campaign_jobs VALUES (1, 1), (1, 2), (1, 3);";
  ASSERT_EQ(sqlite3_exec(db, rows, nullptr, nullptr, nullptr), SQLITE_OK) << sqlite3_errmsg(db);
  sqlite3_close(db);
  auto s = OpenOrDie(dir.File("v1"));
  ASSERT_TRUE(s);
  EXPECT_EQ(*s->SchemaVersion(), LatestSchemaVersion());
  auto summary = s->Summarize(1);
  ASSERT_TRUE(summary.ok()) << summary.status().ToString();
  EXPECT_EQ(summary->counts.done, 1);
  EXPECT_EQ(summary->counts.pending, 1);
  EXPECT_EQ(summary->counts.failed, 1);
  EXPECT_EQ(summary->shear_counts.total(), 2);
  EXPECT_EQ(summary->first_started_at, 5.0);
}

TEST(Migrations, RefusesNewerDatabase) {
  TempDir dir;
  {
    auto s = OpenOrDie(dir.File("db"));
    ASSERT_TRUE(s);
    ASSERT_TRUE(s->ExecForTest("PRAGMA user_version = 999").ok());
  }
  auto s = Store::Open(dir.File("db"));
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.status().code(), base::StatusCode::kFailedPrecondition);
  EXPECT_NE(s.status().message().find("newer"), std::string::npos);
}

TEST(Submit, ExpansionMakesOnePreparationPerPackingAndItsShearJobs) {
  TempDir dir;
  auto s = OpenOrDie(dir.File("db"));
  ASSERT_TRUE(s);
  // 2 pressures x 3 amplitudes x 2 seeds: 4 packings, 12 shear jobs.
  SweepSpec spec = Spec(SpecText("expand", "[1e-3, 2e-3]", "[1e-5, 1e-4, 1e-3]", "[1, 2]"));
  auto r = graph::SubmitSpec(*s, spec);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_TRUE(r->created);
  EXPECT_EQ(r->jobs_total, 16);
  EXPECT_EQ(r->jobs_new, 16);
  EXPECT_EQ(*s->QueryTextForTest("SELECT COUNT(*) FROM jobs WHERE kind = 'prep'"), "4");
  EXPECT_EQ(*s->QueryTextForTest("SELECT COUNT(*) FROM jobs WHERE kind = 'shear'"), "12");
  // Every shear job depends on the preparation of its (N, seed, P).
  EXPECT_EQ(*s->QueryTextForTest("SELECT COUNT(*) FROM jobs s JOIN jobs p ON p.id = s.prep_job_id "
                                 "WHERE s.kind = 'shear' AND p.kind = 'prep' AND p.seed = s.seed "
                                 "AND p.pressure_hat = s.pressure_hat AND p.n = s.n"),
            "12");
  // The stored flat spec of every job gives back its content key (and its preparation's).
  EXPECT_EQ(Count(*s, "protocols"), 1);
  auto page = s->ListCampaignJobs(r->campaign_id, std::nullopt, 0, 100);
  ASSERT_TRUE(page.ok());
  ASSERT_EQ(page->jobs.size(), 16u);
  for (const Job& j : page->jobs) {
    auto params = ParseJobSpec(j.params_json);
    ASSERT_TRUE(params.ok()) << FormatProblems(params.problems) << " in " << j.params_json;
    if (j.kind == JobKind::kShear) {
      EXPECT_EQ(JobKey(params.value), j.key);
      EXPECT_EQ(PrepKey(params.value), s->GetJob(*j.prep_job_id)->key);
    } else {
      EXPECT_EQ(PrepKey(params.value), j.key);
    }
  }
  auto summary = s->Summarize(r->campaign_id);
  ASSERT_TRUE(summary.ok());
  EXPECT_EQ(summary->counts.pending, 16);
  EXPECT_EQ(summary->shear_counts.pending, 12);
  EXPECT_EQ(summary->state, "pending");
  EXPECT_EQ(summary->progress, 0.0);
  EXPECT_FALSE(summary->eta_s.has_value());
}

TEST(Submit, SameNameAndSpecIsTheSameCampaign) {
  TempDir dir;
  auto s = OpenOrDie(dir.File("db"));
  ASSERT_TRUE(s);
  SweepSpec spec = Spec(SpecText("same", "[1e-3]", "[1e-5, 1e-4]"));
  auto a = graph::SubmitSpec(*s, spec);
  auto b = graph::SubmitSpec(*s, spec);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->campaign_id, b->campaign_id);
  EXPECT_FALSE(b->created);
  EXPECT_EQ(b->jobs_total, 3);
  EXPECT_EQ(Count(*s, "campaigns"), 1);
  EXPECT_EQ(Count(*s, "jobs"), 3);
  // Another name is another campaign, over the same jobs.
  auto c = graph::SubmitSpec(*s, Spec(SpecText("other", "[1e-3]", "[1e-5, 1e-4]")));
  ASSERT_TRUE(c.ok());
  EXPECT_NE(c->campaign_id, a->campaign_id);
  EXPECT_EQ(c->jobs_new, 0);
  EXPECT_EQ(Count(*s, "jobs"), 3);
}

TEST(Submit, IdenticalJobsAreSharedAcrossCampaigns) {
  TempDir dir;
  auto s = OpenOrDie(dir.File("db"));
  ASSERT_TRUE(s);
  auto a = graph::SubmitSpec(*s, Spec(SpecText("a", "[1e-3]", "[1e-5, 1e-4]")));
  // Overlaps in (1e-3, 1e-4); 1.0e-3 written differently is the same job.
  auto b = graph::SubmitSpec(*s, Spec(SpecText("b", "[0.001, 2e-3]", "[1e-4, 1e-3]")));
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->jobs_new, 3);
  EXPECT_EQ(b->jobs_total, 6);
  EXPECT_EQ(b->jobs_new, 4);  // prep(2e-3) + 3 shear; prep(1e-3) and (1e-3, 1e-4) are shared
  auto shared = s->QueryTextForTest(
      "SELECT COUNT(*) FROM (SELECT job_id FROM campaign_jobs GROUP BY job_id "
      "HAVING COUNT(*) = 2)");
  EXPECT_EQ(*shared, "2");
  // A job done in campaign a is done for campaign b without running again.
  auto claimed = s->ClaimNext("w", 30, a->campaign_id);
  ASSERT_TRUE(claimed.ok() && claimed->has_value());
  ASSERT_EQ((*claimed)->kind, JobKind::kPrep);
  ASSERT_TRUE(s->CompleteJob((*claimed)->id, "w", "", {}).ok());
  auto sb = s->Summarize(b->campaign_id);
  ASSERT_TRUE(sb.ok());
  EXPECT_EQ(sb->counts.done, 1);
  auto campaigns = s->CampaignsOfJob((*claimed)->id);
  ASSERT_TRUE(campaigns.ok());
  EXPECT_EQ(campaigns->size(), 2u);
}

TEST(Submit, AFailedBatchWritesNothing) {
  TempDir dir;
  auto s = OpenOrDie(dir.File("db"));
  ASSERT_TRUE(s);
  ASSERT_TRUE(graph::SubmitSpec(*s, Spec(SpecText("a", "[1e-3]", "[1e-5]"))).ok());
  const auto campaigns = Count(*s, "campaigns"), jobs = Count(*s, "jobs"),
             links = Count(*s, "campaign_jobs"), events = Count(*s, "events");
  std::vector<NewJob> bad = graph::JobsOfSpec(Spec(SpecText("b", "[5e-3]", "[1e-5, 1e-4]")));
  bad.back().prep_key = "no-such-preparation";
  auto r = s->SubmitCampaign("b", "{}", "{}", bad, 3);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(Count(*s, "campaigns"), campaigns);
  EXPECT_EQ(Count(*s, "jobs"), jobs);
  EXPECT_EQ(Count(*s, "campaign_jobs"), links);
  EXPECT_EQ(Count(*s, "events"), events);
}

TEST(Submit, RejectedSpecLeavesTheDatabaseByteIdentical) {
  TempDir dir;
  const std::string path = dir.File("db");
  {
    auto s = OpenOrDie(path);
    ASSERT_TRUE(s);
    ASSERT_TRUE(graph::SubmitSpec(*s, Spec(SpecText("a", "[1e-3]", "[1e-5]"))).ok());
    ASSERT_TRUE(s->ExecForTest("PRAGMA wal_checkpoint(TRUNCATE)").ok());
  }
  auto bytes = [&] {
    std::ifstream in(path, std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  };
  const std::string before = bytes();
  // The caller validates first and writes only a valid spec: a rejected one never reaches
  // the store.
  auto spec = ParseSweepSpec(SpecText("bad", "[-1]", "[1e-5]", "[1]", "[\"x\"]"));
  ASSERT_FALSE(spec.ok());
  EXPECT_GE(spec.problems.size(), 2u);
  EXPECT_EQ(bytes(), before);
}

TEST(Submit, ANewCampaignCountsItsSharedJobsInTheirCurrentStates) {
  TempDir dir;
  auto s = OpenOrDie(dir.File("db"));
  ASSERT_TRUE(s);
  // Campaign a: its preparation done (so started), its one shear job failed for good.
  auto a = graph::SubmitSpec(*s, Spec(SpecText("a", "[1e-3]", "[1e-5]")), 1);
  ASSERT_TRUE(a.ok());
  auto prep = s->ClaimNext("w", 30);
  ASSERT_TRUE(prep.ok() && prep->has_value());
  ASSERT_TRUE(s->CompleteJob((*prep)->id, "w", "", {}).ok());
  auto shear = s->ClaimNext("w", 30);
  ASSERT_TRUE(shear.ok() && shear->has_value());
  ASSERT_TRUE(s->FailAttempt((*shear)->id, "w", "blew up").ok());
  const auto started = s->GetJob((*prep)->id)->started_at;
  ASSERT_TRUE(started.has_value());
  // Campaign b shares both: the failed one is requeued, the done one stays done, and b's clock
  // starts at the shared preparation's start.
  auto b = graph::SubmitSpec(*s, Spec(SpecText("b", "[1e-3, 2e-3]", "[1e-5, 1e-4]")));
  ASSERT_TRUE(b.ok());
  EXPECT_EQ(b->jobs_requeued, 1);
  auto sb = s->Summarize(b->campaign_id);
  ASSERT_TRUE(sb.ok());
  EXPECT_EQ(sb->counts.done, 1);
  EXPECT_EQ(sb->counts.pending, 5);
  EXPECT_EQ(sb->counts.failed, 0);
  EXPECT_EQ(sb->shear_counts.total(), 4);
  EXPECT_EQ(sb->first_started_at, started);
  auto sa = s->Summarize(a->campaign_id);
  ASSERT_TRUE(sa.ok());
  EXPECT_EQ(sa->counts.done, 1);
  EXPECT_EQ(sa->counts.pending, 1);
  EXPECT_EQ(*s->QueryTextForTest("SELECT campaign_id || '|' || kind || '|' || state || '|' || n "
                                 "FROM campaign_job_counts WHERE n > 0 ORDER BY 1"),
            *s->QueryTextForTest("SELECT cj.campaign_id || '|' || j.kind || '|' || j.state || "
                                 "'|' || COUNT(*) FROM campaign_jobs cj JOIN jobs j ON j.id = "
                                 "cj.job_id GROUP BY cj.campaign_id, j.kind, j.state ORDER BY 1"));
}

TEST(Jobs, PreparationsFirstThenShearOnlyAfterItsPreparation) {
  TempDir dir;
  auto s = OpenOrDie(dir.File("db"));
  ASSERT_TRUE(s);
  auto c = graph::SubmitSpec(*s, Spec(SpecText("order", "[1e-3, 2e-3]", "[1e-5, 1e-4]")));
  ASSERT_TRUE(c.ok());
  auto p1 = s->ClaimNext("w", 30);
  auto p2 = s->ClaimNext("w", 30);
  ASSERT_TRUE(p1.ok() && p1->has_value() && p2.ok() && p2->has_value());
  EXPECT_EQ((*p1)->kind, JobKind::kPrep);
  EXPECT_EQ((*p2)->kind, JobKind::kPrep);
  EXPECT_LT((*p1)->id, (*p2)->id);
  EXPECT_EQ((*p1)->attempts, 1);
  // No shear job is runnable while its preparation runs.
  auto none = s->ClaimNext("w", 30);
  ASSERT_TRUE(none.ok());
  EXPECT_FALSE(none->has_value());
  EXPECT_EQ(*s->QueueDepth(), 0);
  ASSERT_TRUE(s->CompleteJob((*p2)->id, "w", "", {}).ok());
  EXPECT_EQ(*s->QueueDepth(), 2);
  auto shear = s->ClaimNext("w", 30);
  ASSERT_TRUE(shear.ok() && shear->has_value());
  EXPECT_EQ((*shear)->kind, JobKind::kShear);
  EXPECT_EQ((*shear)->prep_job_id, (*p2)->id);
  EXPECT_EQ((*shear)->state, JobState::kRunning);
  EXPECT_EQ((*shear)->lease_owner, "w");
}

TEST(Jobs, CompletionIsGuardedByOwnerAndState) {
  TempDir dir;
  auto s = OpenOrDie(dir.File("db"));
  ASSERT_TRUE(s);
  ASSERT_TRUE(graph::SubmitSpec(*s, Spec(SpecText("guard", "[1e-3]", "[1e-5]"))).ok());
  auto prep = s->ClaimNext("w1", 30);
  ASSERT_TRUE(prep.ok() && prep->has_value());
  auto wrong = s->CompleteJob((*prep)->id, "w2", "", {});
  EXPECT_EQ(wrong.code(), base::StatusCode::kFailedPrecondition);
  ASSERT_TRUE(s->CompleteJob((*prep)->id, "w1", "", {}).ok());
  auto twice = s->CompleteJob((*prep)->id, "w1", "", {});
  EXPECT_EQ(twice.code(), base::StatusCode::kFailedPrecondition);
  auto shear = s->ClaimNext("w1", 30);
  ASSERT_TRUE(shear.ok() && shear->has_value());
  ResultColumns cols;
  cols.storage_modulus = 0.3;
  cols.loss_modulus = 0.01;
  ASSERT_TRUE(s->CompleteJob((*shear)->id, "w1", R"({"storage_modulus":0.3})", cols).ok());
  auto job = s->GetJob((*shear)->id);
  ASSERT_TRUE(job.ok());
  EXPECT_EQ(job->state, JobState::kDone);
  EXPECT_EQ(job->progress, 1.0);
  EXPECT_TRUE(job->lease_owner.empty());
  EXPECT_TRUE(job->finished_at.has_value());
  EXPECT_EQ(Count(*s, "results"), 1);
  auto events = s->JobEvents((*shear)->id);
  ASSERT_TRUE(events.ok());
  ASSERT_EQ(events->size(), 2u);
  EXPECT_EQ((*events)[0].to_state, "running");
  EXPECT_EQ((*events)[1].to_state, "done");
  EXPECT_EQ(s->GetJob(999).status().code(), base::StatusCode::kNotFound);
}

TEST(Jobs, FailedAttemptsRetryUpToMaxThenFailWithReason) {
  TempDir dir;
  auto s = OpenOrDie(dir.File("db"));
  ASSERT_TRUE(s);
  ASSERT_TRUE(graph::SubmitSpec(*s, Spec(SpecText("retry", "[1e-3]", "[1e-5]")), 2).ok());
  auto a1 = s->ClaimNext("w", 30);
  ASSERT_TRUE(a1.ok() && a1->has_value());
  auto f1 = s->FailAttempt((*a1)->id, "w", "relaxation cap hit");
  ASSERT_TRUE(f1.ok());
  EXPECT_EQ(f1->state, JobState::kPending);
  auto a2 = s->ClaimNext("w", 30);
  ASSERT_TRUE(a2.ok() && a2->has_value());
  EXPECT_EQ((*a2)->id, (*a1)->id);
  EXPECT_EQ((*a2)->attempts, 2);
  auto f2 = s->FailAttempt((*a2)->id, "w", "relaxation cap hit again");
  ASSERT_TRUE(f2.ok());
  EXPECT_EQ(f2->state, JobState::kFailed);
  // The preparation failed for good: its shear job fails with a reason naming it.
  EXPECT_EQ(f2->dependants_failed, 1);
  auto prep = s->GetJob((*a1)->id);
  EXPECT_EQ(prep->state, JobState::kFailed);
  EXPECT_NE(prep->error.find("relaxation cap hit again"), std::string::npos);
  EXPECT_NE(prep->error.find("2/2"), std::string::npos);
  auto shear = s->QueryTextForTest("SELECT state, error FROM jobs WHERE kind = 'shear'");
  EXPECT_NE(shear->find("failed|preparation job"), std::string::npos) << *shear;
  auto summary = s->Summarize(1);
  EXPECT_EQ(summary->state, "failed");
}

TEST(Jobs, ExpiredLeasesAreReclaimedWithoutCountingAnAttempt) {
  TempDir dir;
  FakeClock clock;
  StoreOptions o;
  o.clock = clock.Fn();
  auto s = OpenOrDie(dir.File("db"), o);
  ASSERT_TRUE(s);
  ASSERT_TRUE(graph::SubmitSpec(*s, Spec(SpecText("lease", "[1e-3]", "[1e-5]"))).ok());
  auto job = s->ClaimNext("w", 30);
  ASSERT_TRUE(job.ok() && job->has_value());
  clock.Advance(20);
  auto renewed = s->RenewLeases("w", 30, {{(*job)->id, 0.5, "compression", 100, 10.0, ""}});
  ASSERT_TRUE(renewed.ok());
  EXPECT_TRUE(renewed->lost.empty());
  clock.Advance(20);  // 40 s after the claim, 20 s after the renewal: still held
  EXPECT_EQ(*s->ReclaimExpired(), 0);
  EXPECT_EQ(s->GetJob((*job)->id)->progress, 0.5);
  EXPECT_EQ(s->GetJob((*job)->id)->stage, "compression");
  clock.Advance(11);
  EXPECT_EQ(*s->ReclaimExpired(), 1);
  auto after = s->GetJob((*job)->id);
  EXPECT_EQ(after->state, JobState::kPending);
  EXPECT_EQ(after->attempts, 0);
  EXPECT_EQ(after->interruptions, 1);
  // The old owner's heartbeat and completion are refused now.
  auto late = s->RenewLeases("w", 30, {{(*job)->id, 0.6, "", 0, std::nullopt, ""}});
  ASSERT_TRUE(late.ok());
  EXPECT_EQ(late->lost, std::vector<std::int64_t>{(*job)->id});
  EXPECT_EQ(s->CompleteJob((*job)->id, "w", "", {}).code(), base::StatusCode::kFailedPrecondition);
  auto again = s->ClaimNext("w2", 30);
  ASSERT_TRUE(again.ok() && again->has_value());
  EXPECT_EQ((*again)->id, (*job)->id);
  EXPECT_EQ((*again)->attempts, 1);
}

TEST(Jobs, RunningJobsOfDeadOwnersAreReclaimed) {
  TempDir dir;
  auto s = OpenOrDie(dir.File("db"));
  ASSERT_TRUE(s);
  ASSERT_TRUE(graph::SubmitSpec(*s, Spec(SpecText("dead", "[1e-3, 2e-3]", "[1e-5]"))).ok());
  auto a = s->ClaimNext("alive", 30);
  auto b = s->ClaimNext("dead", 30);
  ASSERT_TRUE(a.ok() && b.ok() && a->has_value() && b->has_value());
  auto n = s->ReclaimOwners([](const std::string& owner) { return owner == "dead"; }, "gone");
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(*n, 1);
  EXPECT_EQ(s->GetJob((*a)->id)->state, JobState::kRunning);
  EXPECT_EQ(s->GetJob((*b)->id)->state, JobState::kPending);
}

TEST(Campaigns, EachCancelOrResumeIsOneEventWhateverTheNumberOfJobs) {
  TempDir dir;
  auto s = OpenOrDie(dir.File("db"));
  ASSERT_TRUE(s);
  auto c = graph::SubmitSpec(*s, Spec(SpecText("events", "[1e-3, 2e-3]", "[1e-5, 1e-4, 1e-3]")));
  ASSERT_TRUE(c.ok());
  auto count = [&] {
    auto e = s->CampaignEvents(c->campaign_id, 1000000);
    return e.ok() ? e->size() : 0u;
  };
  const std::size_t before = count();
  for (int k = 0; k < 5; ++k) {
    ASSERT_TRUE(s->CancelCampaign(c->campaign_id, "cancel " + std::to_string(k)).ok());
    ASSERT_TRUE(s->ResumeCampaign(c->campaign_id, "resume " + std::to_string(k)).ok());
  }
  EXPECT_EQ(count() - before, 10u);  // was one row per job per action: 80 for these 8 jobs
  auto job = s->ListCampaignJobs(c->campaign_id, std::nullopt, 0, 1);
  ASSERT_TRUE(job.ok() && !job->jobs.empty());
  EXPECT_EQ(s->GetJob(job->jobs[0].id)->state, JobState::kPending);
}

TEST(Campaigns, CancelStopsPendingAndFlagsRunningThenResumeRequeues) {
  TempDir dir;
  auto s = OpenOrDie(dir.File("db"));
  ASSERT_TRUE(s);
  auto c = graph::SubmitSpec(*s, Spec(SpecText("cancel", "[1e-3]", "[1e-5, 1e-4]")));
  ASSERT_TRUE(c.ok());
  auto prep = s->ClaimNext("w", 30);
  ASSERT_TRUE(prep.ok() && prep->has_value());
  ASSERT_TRUE(s->CancelCampaign(c->campaign_id, "test").ok());
  auto summary = s->Summarize(c->campaign_id);
  EXPECT_EQ(summary->counts.cancelled, 2);
  EXPECT_EQ(summary->counts.running, 1);
  EXPECT_EQ(summary->state, "cancelling");
  auto beat = s->RenewLeases("w", 30, {{(*prep)->id, 0.2, "growth", 0, std::nullopt, ""}});
  ASSERT_TRUE(beat.ok());
  EXPECT_EQ(beat->cancel_requested, std::vector<std::int64_t>{(*prep)->id});
  ASSERT_TRUE(s->FinishCancelled((*prep)->id, "w", "cancelled at a checkpoint").ok());
  summary = s->Summarize(c->campaign_id);
  EXPECT_EQ(summary->state, "cancelled");
  EXPECT_EQ(s->CancelCampaign(c->campaign_id, "again").code(),
            base::StatusCode::kFailedPrecondition);
  ASSERT_TRUE(s->ResumeCampaign(c->campaign_id, "test").ok());
  summary = s->Summarize(c->campaign_id);
  EXPECT_EQ(summary->counts.pending, 3);
  EXPECT_EQ(summary->state, "pending");
  EXPECT_EQ(s->GetJob((*prep)->id)->attempts, 0);
  EXPECT_EQ(s->ResumeCampaign(c->campaign_id, "nothing").code(),
            base::StatusCode::kFailedPrecondition);
  EXPECT_EQ(s->CancelCampaign(42, "x").code(), base::StatusCode::kNotFound);
}

TEST(Campaigns, CancelSparesJobsAnotherActiveCampaignHolds) {
  TempDir dir;
  auto s = OpenOrDie(dir.File("db"));
  ASSERT_TRUE(s);
  auto a = graph::SubmitSpec(*s, Spec(SpecText("a", "[1e-3]", "[1e-5, 1e-4]")));
  auto b = graph::SubmitSpec(*s, Spec(SpecText("b", "[1e-3]", "[1e-4, 1e-3]")));
  ASSERT_TRUE(a.ok() && b.ok());
  ASSERT_TRUE(s->CancelCampaign(a->campaign_id, "test").ok());
  // prep and (1e-3, 1e-4) belong to b too and stay pending; (1e-3, 1e-5) is cancelled.
  EXPECT_EQ(s->Summarize(a->campaign_id)->counts.cancelled, 1);
  EXPECT_EQ(s->Summarize(a->campaign_id)->counts.pending, 2);
  EXPECT_EQ(s->Summarize(b->campaign_id)->counts.pending, 3);
}

// Archiving changes the campaign's flag and nothing else: no job, link or result goes, not even
// those it alone holds; unarchiving sets it back. Each is one event.
TEST(Campaigns, ArchiveOnlyFlagsTheCampaignAndKeepsEveryJob) {
  TempDir dir;
  auto s = OpenOrDie(dir.File("db"));
  ASSERT_TRUE(s);
  auto a = graph::SubmitSpec(*s, Spec(SpecText("a", "[1e-3]", "[1e-5, 1e-4]")));
  auto b = graph::SubmitSpec(*s, Spec(SpecText("b", "[1e-3]", "[1e-4, 1e-3]")));
  ASSERT_TRUE(a.ok() && b.ok());
  const auto jobs = Count(*s, "jobs"), links = Count(*s, "campaign_jobs");
  ASSERT_TRUE(s->SetCampaignArchived(a->campaign_id, true, "test").ok());
  EXPECT_TRUE(s->GetCampaign(a->campaign_id)->archived);
  EXPECT_FALSE(s->GetCampaign(b->campaign_id)->archived);
  EXPECT_EQ(Count(*s, "jobs"), jobs);
  EXPECT_EQ(Count(*s, "campaign_jobs"), links);
  EXPECT_EQ(s->Summarize(a->campaign_id)->counts.pending, 3);
  EXPECT_EQ(s->SetCampaignArchived(a->campaign_id, true, "again").code(),
            base::StatusCode::kFailedPrecondition);
  EXPECT_EQ(s->SetCampaignArchived(42, true, "x").code(), base::StatusCode::kNotFound);
  ASSERT_TRUE(s->SetCampaignArchived(a->campaign_id, false, "test").ok());
  EXPECT_FALSE(s->GetCampaign(a->campaign_id)->archived);
  EXPECT_EQ(s->SetCampaignArchived(a->campaign_id, false, "again").code(),
            base::StatusCode::kFailedPrecondition);
  auto events = s->QueryTextForTest(
      "SELECT group_concat(to_state) FROM events WHERE campaign_id = " +
      std::to_string(a->campaign_id) + " AND to_state IN ('archived', 'listed')");
  EXPECT_EQ(*events, "archived,listed");
}

TEST(Store, FullDiskIsAStatusAndLosesNothingCommitted) {
  TempDir dir;
  auto s = OpenOrDie(dir.File("db"));
  ASSERT_TRUE(s);
  auto first = graph::SubmitSpec(*s, Spec(SpecText("small", "[1e-3]", "[1e-5, 1e-4]")));
  ASSERT_TRUE(first.ok());
  const auto jobs = Count(*s, "jobs");
  // Cap the database at its current size: the next large write cannot fit.
  auto pages = s->QueryTextForTest("PRAGMA page_count");
  ASSERT_TRUE(pages.ok());
  ASSERT_TRUE(s->ExecForTest("PRAGMA max_page_count = " + *pages).ok());
  auto big = graph::SubmitSpec(
      *s, Spec(SpecText("big", "[1e-4, 2e-4, 3e-4, 4e-4, 5e-4, 6e-4]",
                        R"({"logspace": {"from": 1e-6, "to": 1, "num": 60}})", "[1, 2, 3, 4]")));
  ASSERT_FALSE(big.ok());
  EXPECT_EQ(big.status().code(), base::StatusCode::kResourceExhausted);
  EXPECT_NE(big.status().message().find("full"), std::string::npos);
  EXPECT_EQ(Count(*s, "jobs"), jobs);
  EXPECT_EQ(Count(*s, "campaigns"), 1);
  EXPECT_EQ(Integrity(*s), "ok");
  // The store still works for what fits, and after the cap is lifted.
  auto claimed = s->ClaimNext("w", 30);
  EXPECT_TRUE(claimed.ok()) << claimed.status().ToString();
  ASSERT_TRUE(s->ExecForTest("PRAGMA max_page_count = 1073741823").ok());
  EXPECT_TRUE(graph::SubmitSpec(*s, Spec(SpecText("big2", "[1e-4, 2e-4]", "[1e-5, 1e-4]"))).ok());
}

TEST(Store, LastWriteSaysFullFromAFullWriteUntilACommitGrowsTheDatabase) {
  TempDir dir;
  FakeClock clock;
  StoreOptions o;
  o.clock = clock.Fn();
  auto s = OpenOrDie(dir.File("db"), o);
  ASSERT_TRUE(s);
  ASSERT_TRUE(graph::SubmitSpec(*s, Spec(SpecText("small", "[1e-3]", "[1e-5, 1e-4]"))).ok());
  EXPECT_FALSE(s->LastWrite().full);
  EXPECT_EQ(s->LastWrite().full_failures, 0);
  auto pages = s->QueryTextForTest("PRAGMA page_count");
  ASSERT_TRUE(pages.ok());
  ASSERT_TRUE(s->ExecForTest("PRAGMA max_page_count = " + *pages).ok());
  const SweepSpec big =
      Spec(SpecText("big", "[1e-4, 2e-4, 3e-4, 4e-4, 5e-4, 6e-4]",
                    R"({"logspace": {"from": 1e-6, "to": 1, "num": 60}})", "[1, 2, 3, 4]"));
  const double first_failure = clock.now->load();
  ASSERT_EQ(graph::SubmitSpec(*s, big).status().code(), base::StatusCode::kResourceExhausted);
  WriteHealth h = s->LastWrite();
  EXPECT_TRUE(h.full);
  EXPECT_EQ(h.full_since, first_failure);
  EXPECT_EQ(h.last_full_at, first_failure);
  EXPECT_EQ(h.full_failures, 1);
  EXPECT_NE(h.last_error.find("database or disk is full"), std::string::npos) << h.last_error;
  // A commit that rewrites the pages it has (a claim, a heartbeat) is no sign of room; nor is a
  // write refused for another reason.
  clock.Advance(10);
  auto claimed = s->ClaimNext("w", 30);
  ASSERT_TRUE(claimed.ok() && claimed->has_value()) << claimed.status().ToString();
  EXPECT_EQ(s->CompleteJob((*claimed)->id, "not-w", "", {}).code(),
            base::StatusCode::kFailedPrecondition);
  EXPECT_TRUE(s->LastWrite().full);
  ASSERT_FALSE(graph::SubmitSpec(*s, big).ok());
  h = s->LastWrite();
  EXPECT_EQ(h.full_since, first_failure);
  EXPECT_EQ(h.last_full_at, first_failure + 10);
  EXPECT_EQ(h.full_failures, 2);
  // Room again: the next write that adds pages clears it, and the count stays.
  ASSERT_TRUE(s->ExecForTest("PRAGMA max_page_count = 1073741823").ok());
  ASSERT_TRUE(graph::SubmitSpec(*s, big).ok());
  h = s->LastWrite();
  EXPECT_FALSE(h.full);
  EXPECT_EQ(h.full_failures, 2);
}

TEST(Store, KillNineAtAnyMomentLeavesAConsistentDatabase) {
  TempDir dir;
  const std::string path = dir.File("db");
  {
    auto s = OpenOrDie(path);
    ASSERT_TRUE(s);
  }
  std::mt19937 rng(7);
  for (int round = 0; round < 6; ++round) {
    pid_t pid = fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      // Child: submit, claim, heartbeat, complete, fail, cancel, resume as fast as it can.
      auto opened = Store::Open(path);
      if (!opened.ok()) _exit(3);
      Store& st = **opened;
      for (int i = 0;; ++i) {
        std::string name = "k";
        name += std::to_string(round);
        name += '-';
        name += std::to_string(i);
        auto spec = ParseSweepSpec(SpecText(name, "[1e-3, 2e-3]", "[1e-5, 1e-4, 1e-3]"));
        auto c = graph::SubmitSpec(st, spec.value);
        if (!c.ok()) _exit(4);
        for (int k = 0; k < 4; ++k) {
          auto job = st.ClaimNext("child", 30);
          if (!job.ok()) _exit(5);
          if (!job->has_value()) break;
          (void)st.RenewLeases("child", 30, {{(*job)->id, 0.5, "shear", 1, 1.0, ""}});
          if (k % 3 == 2) {
            (void)st.FailAttempt((*job)->id, "child", "boom");
          } else {
            ResultColumns cols;
            cols.storage_modulus = 0.1;
            cols.loss_modulus = 0.01;
            (void)st.CompleteJob((*job)->id, "child", "{}", cols);
          }
        }
        if (i % 4 == 3) {
          (void)st.CancelCampaign(c->campaign_id, "x");
          (void)st.ResumeCampaign(c->campaign_id, "y");
        }
      }
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100 + rng() % 300));
    kill(pid, SIGKILL);
    int status = 0;
    waitpid(pid, &status, 0);
    ASSERT_TRUE(WIFSIGNALED(status)) << "child exited early with " << WEXITSTATUS(status);
    auto s = OpenOrDie(path);
    ASSERT_TRUE(s);
    EXPECT_EQ(Integrity(*s), "ok");
    EXPECT_EQ(*s->QueryTextForTest("PRAGMA foreign_key_check"), "");
    // Invariants: running jobs have an owner; done shear jobs have a result and vice versa;
    // every job belongs to a campaign.
    EXPECT_EQ(*s->QueryTextForTest(
                  "SELECT COUNT(*) FROM jobs WHERE state = 'running' AND lease_owner IS NULL"),
              "0");
    EXPECT_EQ(*s->QueryTextForTest("SELECT COUNT(*) FROM jobs j WHERE j.kind = 'shear' AND "
                                   "(j.state = 'done') <> EXISTS (SELECT 1 FROM results r "
                                   "WHERE r.job_id = j.id)"),
              "0");
    EXPECT_EQ(*s->QueryTextForTest("SELECT COUNT(*) FROM jobs j WHERE NOT EXISTS (SELECT 1 FROM "
                                   "campaign_jobs cj WHERE cj.job_id = j.id)"),
              "0");
    // The per-campaign counts kept by triggers agree with the jobs.
    EXPECT_EQ(
        *s->QueryTextForTest("SELECT campaign_id || '|' || kind || '|' || state || '|' || n "
                             "FROM campaign_job_counts WHERE n > 0 ORDER BY 1"),
        *s->QueryTextForTest("SELECT cj.campaign_id || '|' || j.kind || '|' || j.state || "
                             "'|' || COUNT(*) FROM campaign_jobs cj JOIN jobs j ON j.id = "
                             "cj.job_id GROUP BY cj.campaign_id, j.kind, j.state ORDER BY 1"));
    // The dead child's jobs can be reclaimed.
    auto n = s->ReclaimOwners([](const std::string& o) { return o == "child"; }, "killed");
    EXPECT_TRUE(n.ok());
  }
}

}  // namespace
}  // namespace gs::store

namespace gs::store {
namespace {

const std::string kSha(64, 'a');

TEST(Files, ResultsKeepTheirFilesDigestsAndAWithdrawalRequeuesTheJob) {
  TempDir dir;
  FakeClock clock;
  StoreOptions o;
  o.clock = clock.Fn();
  auto s = OpenOrDie(dir.File("db"), o);
  ASSERT_TRUE(s);
  auto sub = graph::SubmitSpec(*s, Spec(SpecText("files", "[1e-3]", "[1e-5]")));
  ASSERT_TRUE(sub.ok());
  auto prep = s->ClaimNext("w", 30);
  ASSERT_TRUE(
      s->CompleteJob((*prep)->id, "w", "", {}, {{"prepared.state", "p/x.state", kSha, 7}}).ok());
  auto shear = s->ClaimNext("w", 30);
  ResultColumns cols;
  cols.storage_modulus = 0.3;
  cols.loss_modulus = 0.01;
  const std::vector<Artifact> files = {{"result.json", "jobs/k/result.json", kSha, 10},
                                       {"job.h5", "jobs/k/job.h5", std::string(64, 'b'), 20}};
  ASSERT_TRUE(s->CompleteJob((*shear)->id, "w", R"({"storage_modulus":0.3})", cols, files).ok());
  EXPECT_EQ(s->GetJob((*shear)->id)->result_sha256, kSha);
  auto done = s->DoneJobs(sub->campaign_id);
  ASSERT_TRUE(done.ok());
  ASSERT_EQ(done->size(), 2u);
  EXPECT_EQ((*done)[1].files.size(), 2u);
  EXPECT_EQ((*done)[1].files[1].name, "result.json");  // by name
  EXPECT_EQ(*(*done)[1].result_json, R"({"storage_modulus":0.3})");
  EXPECT_EQ((*done)[1].columns.storage_modulus, 0.3);
  EXPECT_FALSE((*done)[0].result_json.has_value());
  // Withdrawn: the result and files go, the job is pending with fresh attempts, an event says why.
  clock.Advance(5);
  ASSERT_TRUE(s->WithdrawResult((*shear)->id, "verify: result.json damaged").ok());
  auto job = s->GetJob((*shear)->id);
  EXPECT_EQ(job->state, JobState::kPending);
  EXPECT_EQ(job->attempts, 0);
  EXPECT_TRUE(job->result_sha256.empty());
  EXPECT_EQ(Count(*s, "results"), 0);
  EXPECT_EQ(Count(*s, "artifacts"), 1);
  EXPECT_EQ(s->Summarize(sub->campaign_id)->state, "pending");
  auto events = s->JobEvents((*shear)->id);
  EXPECT_EQ(events->back().from_state, "done");
  EXPECT_EQ(events->back().to_state, "pending");
  EXPECT_EQ(events->back().reason, "verify: result.json damaged");
  EXPECT_EQ(s->WithdrawResult((*shear)->id, "again").code(), base::StatusCode::kFailedPrecondition);
  EXPECT_EQ(s->WithdrawResult(999, "none").code(), base::StatusCode::kNotFound);
  // And it runs again.
  auto again = s->ClaimNext("w", 30);
  ASSERT_TRUE(again.ok() && again->has_value());
  EXPECT_EQ((*again)->id, (*shear)->id);
  EXPECT_EQ(Integrity(*s), "ok");
}

TEST(Files, NoticesNeedTheOwnerAndLeaveTheStateAlone) {
  TempDir dir;
  auto s = OpenOrDie(dir.File("db"));
  ASSERT_TRUE(s);
  auto sub = graph::SubmitSpec(*s, Spec(SpecText("notice", "[1e-3]", "[1e-5]")));
  auto prep = s->ClaimNext("w", 30);
  EXPECT_EQ(s->AddNotice((*prep)->id, "other", "x").code(), base::StatusCode::kFailedPrecondition);
  ASSERT_TRUE(s->AddNotice((*prep)->id, "w", "resumed from checkpoint.prev at growth (3%)").ok());
  EXPECT_EQ(s->GetJob((*prep)->id)->state, JobState::kRunning);
  auto notices = s->CampaignNotices(sub->campaign_id, 10);
  ASSERT_EQ(notices->size(), 1u);
  EXPECT_EQ((*notices)[0].to_state, "notice");
  EXPECT_EQ((*notices)[0].job_id, (*prep)->id);
  EXPECT_EQ((*notices)[0].reason, "resumed from checkpoint.prev at growth (3%)");
  EXPECT_EQ((*notices)[0].owner, "w");
}

TEST(Files, CompleteGroupsWithoutACurrentFitNeedOne) {
  TempDir dir;
  FakeClock clock;
  StoreOptions o;
  o.clock = clock.Fn();
  auto s = OpenOrDie(dir.File("db"), o);
  ASSERT_TRUE(s);
  auto sub = graph::SubmitSpec(*s, Spec(SpecText("stale", "[1e-3]", "[1e-5, 1e-4]")));
  const std::int64_t c = sub->campaign_id;
  EXPECT_TRUE(s->GroupsNeedingFit(c)->empty()) << "nothing done yet";
  std::vector<std::int64_t> ids;
  for (int k = 0; k < 3; ++k) {
    auto j = s->ClaimNext("w", 30);
    ids.push_back((*j)->id);
    ResultColumns cols;
    cols.storage_modulus = 0.3;
    cols.loss_modulus = 0.01;
    ASSERT_TRUE(s->CompleteJob((*j)->id, "w", "{}", cols).ok());
    EXPECT_EQ(s->GroupsNeedingFit(c)->size(), k == 2 ? 1u : 0u) << "complete only at the end";
    clock.Advance(1);
  }
  FitRow fit;
  fit.campaign_id = c;
  fit.mu = 1.0;
  fit.omega_hat_over_2pi = 1e-3;
  fit.N = 64;
  fit.group_key = GroupKey(1.0, 1e-3, 64);
  fit.status = "final";
  fit.fit_json = "{}";
  ASSERT_TRUE(s->StoreFit(fit).ok());
  EXPECT_TRUE(s->GroupsNeedingFit(std::nullopt)->empty());
  // A result redone after the fit makes it stale again.
  clock.Advance(1);
  ASSERT_TRUE(s->WithdrawResult(ids[2], "redo").ok());
  EXPECT_TRUE(s->GroupsNeedingFit(c)->empty()) << "incomplete while it waits";
  auto j = s->ClaimNext("w", 30);
  ASSERT_TRUE(s->CompleteJob((*j)->id, "w", "{}", {}).ok());
  auto stale = s->GroupsNeedingFit(c);
  ASSERT_EQ(stale->size(), 1u);
  EXPECT_EQ((*stale)[0].campaign_id, c);
  EXPECT_EQ((*stale)[0].N, 64);
}

TEST(Files, QuickCheckFindsADamagedDatabase) {
  TempDir dir;
  const std::string db = dir.File("db");
  {
    auto s = OpenOrDie(db);
    ASSERT_TRUE(s);
    ASSERT_TRUE(graph::SubmitSpec(
                    *s, Spec(SpecText("big", "[1e-3, 2e-3, 3e-3]",
                                      R"({"logspace": {"from": 1e-5, "to": 1e-1, "num": 60}})")))
                    .ok());
    EXPECT_TRUE(s->QuickCheck().ok());
    ASSERT_TRUE(s->ExecForTest("PRAGMA wal_checkpoint(TRUNCATE)").ok());
  }
  // Garbage over the middle of the file: b-tree pages of jobs and their indexes.
  const auto size = fs::file_size(db);
  ASSERT_GT(size, 16u * 4096u);
  {
    std::fstream f(db, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(static_cast<std::streamoff>(size / 2 / 4096 * 4096));
    const std::string junk(4096, '\x5a');
    f.write(junk.data(), static_cast<std::streamsize>(junk.size()));
  }
  auto s = Store::Open(db);
  if (!s.ok()) {
    EXPECT_EQ(s.status().code(), base::StatusCode::kCorruption) << s.status().ToString();
    return;
  }
  const base::Status checked = (*s)->QuickCheck();
  EXPECT_EQ(checked.code(), base::StatusCode::kCorruption) << checked.ToString();
  EXPECT_NE(checked.message().find("failed its check"), std::string::npos);
}

TEST(Extend, LinksTheNewJobsKeepsTheCountsAndDropsTheFitsOfGroupsThatGrew) {
  TempDir dir;
  auto s = OpenOrDie(dir.File("db"));
  ASSERT_TRUE(s);
  auto a =
      graph::SubmitSpec(*s, Spec(SpecText("grow", "[1e-3]", "[1e-5, 1e-4]", "[1]", "[1.0, 2.0]")));
  ASSERT_TRUE(a.ok());
  for (double mu : {1.0, 2.0}) {
    FitRow f;
    f.campaign_id = a->campaign_id;
    f.mu = mu;
    f.omega_hat_over_2pi = 1e-3;
    f.N = 64;
    f.group_key = GroupKey(mu, 1e-3, 64);
    f.status = "final";
    f.fit_json = "{}";
    ASSERT_TRUE(s->StoreFit(f).ok());
  }
  auto wrong = graph::ExtendSpec(*s, a->campaign_id, Spec(SpecText("grow", "[2e-3]", "[1e-5]")));
  EXPECT_EQ(wrong.status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(wrong.status().message().find("grid.pressure_hat: 0.001 of campaign 1"),
            std::string::npos)
      << wrong.status().message();
  // A new mu is a new group: the fits of mu = 1 and 2 stay.
  auto e =
      graph::ExtendSpec(*s, a->campaign_id,
                        Spec(SpecText("grow", "[1e-3]", "[1e-5, 1e-4]", "[1]", "[1.0, 2.0, 3.0]")));
  ASSERT_TRUE(e.ok()) << e.status().ToString();
  EXPECT_EQ(e->jobs_added, 2);  // mu = 3 at both amplitudes (the preparation is shared)
  EXPECT_EQ(e->jobs_new, 2);
  EXPECT_EQ(e->jobs_total, 7);
  EXPECT_EQ(e->groups_changed, 1);
  auto fits = s->CampaignFits(a->campaign_id);
  ASSERT_TRUE(fits.ok());
  EXPECT_EQ(fits->size(), 2u);
  // A new amplitude grows every group: no stored fit is current any more.
  const SweepSpec grown =
      Spec(SpecText("grow", "[1e-3]", "[1e-5, 1e-4, 1e-3]", "[1]", "[1.0, 2.0, 3.0]"));
  e = graph::ExtendSpec(*s, a->campaign_id, grown);
  ASSERT_TRUE(e.ok()) << e.status().ToString();
  EXPECT_EQ(e->jobs_added, 3);
  EXPECT_EQ(e->groups_changed, 3);
  auto summary = s->Summarize(a->campaign_id);
  ASSERT_TRUE(summary.ok());
  EXPECT_EQ(summary->counts.total(), 10);
  EXPECT_EQ(summary->shear_counts.pending, 9);
  fits = s->CampaignFits(a->campaign_id);
  ASSERT_TRUE(fits.ok());
  EXPECT_EQ(fits->size(), 0u);
  EXPECT_EQ(Count(*s, "events WHERE to_state = 'extended'"), 2);
  EXPECT_EQ(Count(*s, "campaigns"), 1);
  // The grown campaign is the spec's: submitting it finds campaign 1.
  auto again = graph::SubmitSpec(*s, grown);
  ASSERT_TRUE(again.ok());
  EXPECT_FALSE(again->created);
  EXPECT_EQ(again->campaign_id, a->campaign_id);
  // Another campaign that is a spec already cannot be grown into.
  auto b =
      graph::SubmitSpec(*s, Spec(SpecText("grow", "[1e-3]", "[1e-5]", "[1]", "[1.0, 2.0, 3.0]")));
  ASSERT_TRUE(b.ok() && b->created);
  auto clash = graph::ExtendSpec(*s, b->campaign_id, grown);
  EXPECT_EQ(clash.status().code(), base::StatusCode::kFailedPrecondition);
  EXPECT_EQ(Integrity(*s), "ok");
}

}  // namespace
}  // namespace gs::store
