// The job store: campaigns, jobs, results, fits and the event log in one SQLite database.
//
// Open() applies the embedded migrations (PRAGMA user_version) and sets WAL mode, foreign keys
// and a busy timeout. All writes go through one writer connection serialised by a mutex; every
// state change is one BEGIN IMMEDIATE transaction that also appends to `events`, so a kill -9
// at any moment leaves a consistent database. Reads use a small pool of read connections and
// never wait for the writer (WAL). Nothing here knows about threads of workers, HTTP or the
// engine: callers pass owner ids and the store enforces ownership with guarded SQL
// (`... WHERE state = 'running' AND lease_owner = ?`), reporting a lost race as
// kFailedPrecondition.
//
// Job states: pending -> running -> done | failed | cancelled, running -> pending (retry,
// interruption, lease expiry), failed | cancelled -> pending (resume).
//
// Errors: SQLITE_FULL (disk or database full) is kResourceExhausted and rolls the transaction
// back, so nothing committed is lost (and LastWrite() says so); SQLITE_BUSY past the timeout is
// kResourceExhausted too; unknown ids are kNotFound; a state that forbids the operation is
// kFailedPrecondition.
//
// Threads: a Store is shared by all threads; every method may be called from any of them.
// Writers wait for each other (one mutex), readers for nobody; a read method sees one snapshot
// throughout, and a write method is all or nothing.
//
// Where things are (scheduler/store/): connection.cpp opens connections and runs every method
// through Impl::Read or Impl::Write (store_internal.h: the one transaction each, the statement
// cache, the reader pool); campaigns.cpp reads, summarises, cancels and resumes campaigns;
// campaign_jobs.cpp submits and extends them (links jobs); jobs.cpp reads jobs and holds the
// state machine and leases; results.cpp results and files; fits.cpp fits; events.cpp the event
// log and the metrics; rows.cpp names, keys and the row readers the rooms share. submit.h turns
// a spec into jobs; migrations.h the schema.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "base/status.h"

struct sqlite3;

namespace gs::store {

enum class JobKind { kPrep, kShear };
enum class JobState { kPending, kRunning, kDone, kFailed, kCancelled };

const char* KindName(JobKind kind);     // "prep", "shear"
const char* StateName(JobState state);  // "pending", "running", "done", "failed", "cancelled"
std::optional<JobState> ParseState(std::string_view name);
std::optional<JobKind> ParseKind(std::string_view name);

// The physical point of a job, copied into indexed columns (a prep job has the point of the
// shear job that first asked for it; only N, seed, P matter for it).
struct JobPoint {
  int N = 0;
  std::int64_t seed = 0;
  double mu = 0;
  double pressure_hat = 0;
  double gamma0_eff = 0;
  double omega_hat_over_2pi = 0;
};

// A job to be created by SubmitCampaign.
struct NewJob {
  JobKind kind = JobKind::kShear;
  std::string key;       // content key; a job whose key is stored already is linked, not added
  std::string prep_key;  // shear jobs: the key of their preparation (in the batch or stored)
  // The flat job spec without the point: {"protocol": {...}} (gs::JobToJson less N, seed, mu,
  // pressure_hat, gamma0_eff, omega_hat_over_2pi). Stored once and shared by the jobs using it.
  std::string protocol_json;
  JobPoint point;
};

// The flat job spec of `point` and `protocol_json` (NewJob::protocol_json).
std::string AssembleJobSpec(const JobPoint& point, const std::string& protocol_json);

struct Job {
  std::int64_t id = 0;
  JobKind kind = JobKind::kShear;
  std::string key;
  std::string params_json;
  std::optional<std::int64_t> prep_job_id;
  JobPoint point;
  JobState state = JobState::kPending;
  int attempts = 0;
  int max_attempts = 3;
  int interruptions = 0;
  std::string lease_owner;
  double lease_expires_at = 0;
  bool cancel_requested = false;
  double progress = 0;
  std::string stage;
  double steps_per_s = 0;
  std::optional<double> eta_s;
  std::string checkpoint;
  std::string error;
  double created_at = 0;
  std::optional<double> started_at;
  std::optional<double> finished_at;
  double run_seconds = 0;
  std::string result_sha256;  // of result.json, once a shear job is done (schema 0005)
};

struct Campaign {
  std::int64_t id = 0;
  std::string name;
  std::string spec_json;
  bool cancelled = false;
  double created_at = 0;
  double updated_at = 0;
  bool archived = false;  // hidden from the listings (schema 0008); its jobs are kept
};

struct JobCounts {
  std::int64_t pending = 0, running = 0, done = 0, failed = 0, cancelled = 0;
  std::int64_t total() const { return pending + running + done + failed + cancelled; }
  std::int64_t Of(JobState state) const;
};

// A campaign with its job counts and progress.
struct CampaignSummary {
  Campaign campaign;
  JobCounts counts;             // prep and shear jobs together
  JobCounts shear_counts;       // shear jobs only
  double progress = 0;          // 0..1: done jobs count 1, running ones their own progress
  std::optional<double> eta_s;  // from the rate since the first job started; none before
  std::optional<double> first_started_at;
  // "pending", "running", "done", "failed" (finished with failures), "cancelled".
  std::string state;
};

struct SubmitResult {
  std::int64_t campaign_id = 0;
  bool created = false;            // false: the same name and spec was there already
  std::int64_t jobs_total = 0;     // jobs linked to the campaign (prep + shear)
  std::int64_t jobs_new = 0;       // rows added to `jobs`
  std::int64_t jobs_requeued = 0;  // failed/cancelled shared jobs put back to pending
  std::string warning;             // service::Submit's: another campaign has this name
};

struct ExtendResult {
  std::int64_t campaign_id = 0;
  std::int64_t jobs_total = 0;               // linked to the campaign afterwards
  std::int64_t jobs_added = 0;               // newly linked (prep + shear)
  std::int64_t jobs_new = 0;                 // rows added to `jobs`
  std::int64_t jobs_requeued = 0;            // failed/cancelled shared jobs put back to pending
  std::int64_t shear_jobs_added = 0;         // of jobs_added
  std::int64_t shear_jobs_done_already = 0;  // of shear_jobs_added: reused, nothing to run
  std::int64_t groups_changed = 0;           // fit groups that gained jobs (fits dropped)
};

// What a worker reports about one running job at a heartbeat.
struct Heartbeat {
  std::int64_t job_id = 0;
  double progress = 0;
  std::string stage;
  double steps_per_s = 0;
  std::optional<double> eta_s;
  std::string checkpoint;  // "" when there is none yet
};

struct LeaseRenewal {
  std::vector<std::int64_t> cancel_requested;
  std::vector<std::int64_t> lost;  // not running under this owner any more
};

// The indexed columns of `results`; absent values stay NULL.
struct ResultColumns {
  std::optional<double> storage_modulus, loss_modulus, storage_modulus_err, loss_modulus_err,
      storage_modulus_h1, loss_modulus_h1, phi_mean, z_mean, mu_macro, coupled_stress_ratio_max;
};

// A file a finished job left, as recorded with its result (schema 0005).
struct Artifact {
  std::string name;  // "result.json", "job.h5", "manifest", "prepared.state", "prepared.h5"
  std::string path;  // relative to the data directory
  std::string sha256;
  std::int64_t bytes = 0;
};

// A done job with what was recorded about it, for checking the files (grainsweep verify).
struct DoneJob {
  Job job;
  std::vector<Artifact> files;             // empty when it finished before schema 0005
  std::optional<std::string> result_json;  // shear jobs
  ResultColumns columns;
  std::string result_sha256;  // of result_json as stored ("": stored before schema 0007)
};

struct CampaignQueue {
  std::int64_t campaign_id = 0;
  std::int64_t runnable = 0;  // pending and claimable now (as QueueDepth counts them)
  std::int64_t running = 0;
  bool cancelled = false;
};

struct ResultRow {
  std::int64_t job_id = 0;
  std::string key;
  std::string params_json;
  JobPoint point;
  std::string result_json;
  ResultColumns columns;
  // SHA-256 of result_json, written with it (schema 0007); "" for results stored before.
  std::string result_sha256;
};

// A shear job of a campaign and its stored result (done jobs only): a row of an export.
struct ExportRow {
  Job job;
  std::optional<ResultRow> result;
};

struct FitRow {
  std::int64_t campaign_id = 0;
  std::string group_key;  // GroupKey(mu, omega, N)
  double mu = 0, omega_hat_over_2pi = 0;
  int N = 0;
  std::string status;  // "final", "provisional", "cannot_fit"
  std::string fit_json;
  std::vector<std::int64_t> job_ids;
  double created_at = 0;
};

// The shear jobs of one pressure within a fit group.
struct PressureCounts {
  double pressure_hat = 0;
  JobCounts counts;
};

// A fit group of a campaign: its shear jobs with the same (mu, omega, N).
struct FitGroup {
  double mu = 0, omega_hat_over_2pi = 0;
  int N = 0;
  JobCounts counts;
  std::vector<PressureCounts> pressures;  // ascending pressure_hat
};
std::string GroupKey(double mu, double omega_hat_over_2pi, int n);

// A complete fit group (no pending or running shear job) whose stored fit is missing or older
// than one of its results.
struct StaleGroup {
  std::int64_t campaign_id = 0;
  double mu = 0, omega_hat_over_2pi = 0;
  int N = 0;
};

// A round of adaptive amplitudes of one fit group (the sweep spec's "refine", pool/refine.h):
// what one fit of the complete group decided.
struct RefineRound {
  std::int64_t campaign_id = 0;
  std::string group_key;
  int round = 0;                // 1, 2, ... per group
  std::int64_t fit_jobs = 0;    // shear jobs of the fit the round read
  std::int64_t jobs_added = 0;  // shear jobs it linked to the campaign
  std::string why_done;         // "" while refining; "target reached", "budget spent", ...
  double created_at = 0;
  std::string exponents;  // written to the round's event only: "beta' 0.98 ± 0.02, ..."
};

// A job that a refine round linked to a campaign, and why.
struct RefineLink {
  std::int64_t campaign_id = 0, job_id = 0;
  int round = 0;
  std::string reason;
};

struct Event {
  std::int64_t id = 0;
  double at = 0;
  std::optional<std::int64_t> job_id, campaign_id;
  std::string from_state, to_state, reason, owner;
};

struct JobPage {
  std::int64_t total = 0;  // matching jobs, all pages
  std::vector<Job> jobs;
};

// What happened to a job whose attempt failed.
struct FailOutcome {
  JobState state = JobState::kPending;  // pending (will retry) or failed (for good)
  std::int64_t dependants_failed = 0;   // shear jobs failed with their preparation
};

// How the store's writes stand, for GET /api/health. `full` is set by a write that found the
// database full (SQLITE_FULL: its disk, its quota, or PRAGMA max_page_count) and cleared by a
// later commit that grew the database (PRAGMA page_count): there was room for more pages. A
// commit that only rewrote pages it had (a heartbeat) proves no room, and a write refused for
// another reason (a lost race, a busy database) says nothing about it: neither changes `full`.
struct WriteHealth {
  bool full = false;
  double full_since = 0;           // Now() at the first full write since `full` was last cleared
  double last_full_at = 0;         // Now() at the last full write
  std::string last_error;          // its message
  std::int64_t full_failures = 0;  // writes that found the database full since Open
};

struct StoreOptions {
  int busy_timeout_ms = 10'000;
  int read_connections = 32;  // kept open for readers; more are opened on demand
  // The clock of every timestamp and lease, Unix seconds; tests replace it.
  std::function<double()> clock;
};

class Store {
 public:
  // Opens (creating if needed) and migrates the database at `path`.
  static base::Result<std::unique_ptr<Store>> Open(const std::string& path,
                                                   StoreOptions options = {});
  ~Store();
  Store(const Store&) = delete;
  Store& operator=(const Store&) = delete;

  const std::string& path() const { return path_; }
  double Now() const;
  base::Result<int> SchemaVersion();

  // ---- campaigns ----

  // Creates the campaign (or finds the one with the same name and spec_canonical) and links
  // `jobs`, adding those whose key is not stored yet. Shared jobs that had failed or were
  // cancelled are put back to pending. One transaction: all or nothing.
  base::Result<SubmitResult> SubmitCampaign(const std::string& name,
                                            const std::string& spec_canonical,
                                            const std::string& spec_json,
                                            const std::vector<NewJob>& jobs, int max_attempts);
  // The same in batches (so that the caller can compute later batches while earlier ones are
  // written): `next_batch` fills its argument with the next jobs, leaving it empty at the end.
  // A shear job's preparation must come in the same batch or an earlier one (or be stored).
  // next_batch is not called again once the campaign is found to exist already.
  using JobBatchSource = std::function<base::Status(std::vector<NewJob>& batch)>;
  base::Result<SubmitResult> SubmitCampaignBatches(const std::string& name,
                                                   const std::string& spec_canonical,
                                                   const std::string& spec_json,
                                                   const JobBatchSource& next_batch,
                                                   int max_attempts);
  // Grows campaign `id` in place: links the jobs of `next_batch` (adding those not stored yet,
  // reusing stored ones by key, putting failed or cancelled ones back to pending, as a
  // submission does), makes spec_canonical/spec_json the campaign's identity and spec, clears
  // its cancelled flag, and drops the stored fits of the groups that gained jobs, so that each
  // is fitted again once complete (GroupsNeedingFit). One transaction and one event
  // ("extended"). kFailedPrecondition when another campaign is that spec already. Whether the
  // spec may extend the campaign is the caller's to check (graph::ExtendSpec).
  base::Result<ExtendResult> ExtendCampaign(std::int64_t id, const std::string& spec_canonical,
                                            const std::string& spec_json,
                                            const JobBatchSource& next_batch, int max_attempts);
  base::Result<std::optional<std::int64_t>> FindCampaign(const std::string& name,
                                                         const std::string& spec_canonical);
  base::Result<Campaign> GetCampaign(std::int64_t id);
  base::Result<std::vector<Campaign>> ListCampaigns();
  base::Result<CampaignSummary> Summarize(std::int64_t id);
  base::Result<std::vector<CampaignSummary>> SummarizeAll();

  // Cancels the campaign: its pending jobs become cancelled and its running ones are asked to
  // stop (cancel_requested), except jobs that another, not cancelled, campaign also holds.
  // kFailedPrecondition when the campaign has nothing pending or running.
  base::Status CancelCampaign(std::int64_t id, const std::string& reason);
  // Puts the campaign's failed and cancelled jobs back to pending with attempts reset, and
  // clears its cancelled flag. kFailedPrecondition when there is nothing to resume.
  base::Status ResumeCampaign(std::int64_t id, const std::string& reason);
  // Archives the campaign (archived true) or brings it back: only its flag changes, never a
  // job or result (which other campaigns may share). kFailedPrecondition when it already is.
  base::Status SetCampaignArchived(std::int64_t id, bool archived, const std::string& reason);

  // ---- jobs ----

  base::Result<Job> GetJob(std::int64_t id);
  base::Result<std::optional<Job>> FindJobByKey(const std::string& key);
  // Every job not done, by id (the start-up comparison of the database with the files on disk).
  base::Result<std::vector<Job>> JobsNotDone();
  // A notice on job `id` in any state, by `by` (the daemon itself: no lease is needed), leaving
  // its state alone.
  base::Status NoteJob(std::int64_t id, const std::string& text, const std::string& by);
  base::Result<JobPage> ListCampaignJobs(std::int64_t campaign_id, std::optional<JobState> state,
                                         std::int64_t offset, std::int64_t limit);
  base::Result<std::vector<std::int64_t>> CampaignsOfJob(std::int64_t job_id);

  // Claims the next runnable job for `owner` with a lease of lease_seconds: preparations first,
  // then shear jobs whose preparation is done, by ascending id; only jobs of `campaign` when
  // given. Counts an attempt. nullopt when nothing is runnable.
  base::Result<std::optional<Job>> ClaimNext(const std::string& owner, double lease_seconds,
                                             std::optional<std::int64_t> campaign = {});
  // Renews the leases of `beats` (owned by `owner`) and records their progress. Reports the
  // jobs whose cancellation was requested and those this owner no longer holds.
  base::Result<LeaseRenewal> RenewLeases(const std::string& owner, double lease_seconds,
                                         const std::vector<Heartbeat>& beats);
  // RenewLeases for several owners in one transaction (one commit for many workers' beats):
  // one renewal per entry, in order.
  struct OwnerBeats {
    std::string owner;
    std::vector<Heartbeat> beats;
  };
  base::Result<std::vector<LeaseRenewal>> RenewLeasesOfMany(const std::vector<OwnerBeats>& owners,
                                                            double lease_seconds);
  // running -> done, storing the result and the files it left (replacing those recorded
  // before). kFailedPrecondition when `owner` does not hold it.
  base::Status CompleteJob(std::int64_t id, const std::string& owner,
                           const std::string& result_json, const ResultColumns& columns,
                           const std::vector<Artifact>& files = {});
  // An event on a running job held by `owner` that leaves its state alone (to_state "notice"):
  // what the runner wants known, e.g. it fell back to an older checkpoint. With max_notices > 0,
  // kResourceExhausted (nothing written) once the job has that many notices.
  base::Status AddNotice(std::int64_t id, const std::string& owner, const std::string& text,
                         int max_notices = 0);
  // done -> pending: the stored result and files are withdrawn and the attempts reset, so that
  // the job is computed again (its files were found damaged). kFailedPrecondition unless done.
  base::Status WithdrawResult(std::int64_t id, const std::string& reason);
  // running -> pending (attempts left) or failed; a preparation failed for good fails its
  // pending dependants with a reason naming it.
  base::Result<FailOutcome> FailAttempt(std::int64_t id, const std::string& owner,
                                        const std::string& reason);
  // running -> pending without counting the attempt (the owner stops: shutdown, lost lease).
  base::Status ReleaseJob(std::int64_t id, const std::string& owner, const std::string& reason);
  // running -> cancelled (its cancellation was requested and it stopped at a checkpoint).
  base::Status FinishCancelled(std::int64_t id, const std::string& owner,
                               const std::string& reason);
  // Running jobs whose lease expired go back to pending (an interruption, not an attempt).
  // Returns how many.
  base::Result<std::int64_t> ReclaimExpired();
  // Running jobs whose owner `is_dead` says is gone go back to pending. Returns how many.
  base::Result<std::int64_t> ReclaimOwners(const std::function<bool(const std::string&)>& is_dead,
                                           const std::string& reason);
  // A job interrupted this many times fails for good (a job that kills its process every time).
  static constexpr int kMaxInterruptions = 20;

  // ---- results and fits ----

  base::Result<std::vector<ResultRow>> CampaignResults(std::int64_t campaign_id);
  // The campaign's shear jobs with ids above `after_job_id`, by id, at most `limit`, each with
  // its result when done: one page of an export walked by id (keyset), in one short read
  // transaction. kNotFound when there is no campaign `campaign_id`.
  base::Result<std::vector<ExportRow>> CampaignExportPage(std::int64_t campaign_id,
                                                          std::int64_t after_job_id,
                                                          std::int64_t limit);
  base::Result<std::vector<FitGroup>> CampaignGroups(std::int64_t campaign_id);
  // Shear jobs of one group of the campaign, by state.
  base::Result<JobCounts> GroupCounts(std::int64_t campaign_id, double mu,
                                      double omega_hat_over_2pi, int n);
  base::Result<std::vector<ResultRow>> GroupResults(std::int64_t campaign_id, double mu,
                                                    double omega_hat_over_2pi, int n);
  base::Status StoreFit(const FitRow& fit);
  base::Result<std::vector<FitRow>> CampaignFits(std::int64_t campaign_id);
  // Stores `fit` and the refine round that read it in one transaction (one event, "refine"): the
  // round's row, and its jobs (`jobs`, linked as ExtendCampaign links them: reused by key, a
  // failed or cancelled one put back to pending, with the largest max_attempts of the
  // campaign's jobs), each shear job's link recording its round and `reasons[key]`;
  // round.jobs_added is counted here. The round is written only when it is the group's next
  // (round.round is one more than the last stored) and the last stored round read a fit of
  // other jobs (round.fit_jobs): otherwise another writer recorded it already, and only the
  // fit is stored. Returns whether the round was written.
  base::Result<bool> StoreFitAndRound(const FitRow& fit, RefineRound round,
                                      const std::vector<NewJob>& jobs,
                                      const std::map<std::string, std::string>& reasons);
  // The refine rounds of the campaign, by group key and round.
  base::Result<std::vector<RefineRound>> RefineRounds(std::int64_t campaign_id);
  // The jobs refine rounds linked: to campaign `campaign_id` (by id), or job `job_id`'s links.
  base::Result<std::vector<RefineLink>> CampaignRefineLinks(std::int64_t campaign_id);
  base::Result<std::vector<RefineLink>> JobRefineLinks(std::int64_t job_id);
  // Complete groups (of `campaign`, or of every campaign) that need their final fit: none is
  // stored, or a result of the group is newer than it. A campaign whose jobs were all done by
  // earlier campaigns has such groups from the start.
  base::Result<std::vector<StaleGroup>> GroupsNeedingFit(std::optional<std::int64_t> campaign);

  // ---- files ----

  // Done jobs (of `campaign`, or all) with their recorded files and stored result, by id.
  base::Result<std::vector<DoneJob>> DoneJobs(std::optional<std::int64_t> campaign);
  // The files recorded with job `id`'s result, by name; empty when none are (not done, or done
  // before schema 0005). kNotFound when there is no such job.
  base::Result<std::vector<Artifact>> JobArtifacts(std::int64_t id);

  // ---- events and metrics ----

  base::Result<std::vector<Event>> JobEvents(std::int64_t job_id);
  base::Result<std::vector<Event>> CampaignEvents(std::int64_t campaign_id, std::int64_t limit);
  // The latest notices (AddNotice) of the campaign's jobs, newest first.
  base::Result<std::vector<Event>> CampaignNotices(std::int64_t campaign_id, std::int64_t limit);
  base::Result<JobCounts> CountAllJobs();
  // Pending jobs that could start now (preparations, shear jobs whose preparation is done).
  base::Result<std::int64_t> QueueDepth();
  base::Result<double> TotalStepsPerSecond();  // over running jobs, as last reported
  // Per campaign that has pending or running jobs: how many could start now and how many run,
  // for an executor deciding how many workers each campaign needs.
  base::Result<std::vector<CampaignQueue>> QueueByCampaign();
  // Running jobs and their owners, by id.
  base::Result<std::vector<std::pair<std::int64_t, std::string>>> RunningOwners();

  // How the writes stand (WriteHealth). Never waits for a write in progress.
  WriteHealth LastWrite() const;

  // PRAGMA quick_check: ok, or kCorruption with SQLite's first findings. Costs a read of the
  // whole file (about a second per few hundred MB).
  base::Status QuickCheck();

  // Runs SQL on the writer connection outside any transaction (tests: simulate a full disk with
  // PRAGMA max_page_count, inspect with PRAGMA integrity_check).
  base::Status ExecForTest(const std::string& sql);
  base::Result<std::string> QueryTextForTest(const std::string& sql);

  class Connection;

 private:
  Store(std::string path, StoreOptions options);
  struct Impl;
  std::string path_;
  StoreOptions options_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace gs::store
