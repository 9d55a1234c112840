#include "store/store.h"

#include <sqlite3.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <set>
#include <unordered_map>
#include <utility>

#include "store/migrations.h"

namespace gs::store {

// ---------------------------------------------------------------------------------------------
// Names

const char* KindName(JobKind kind) {
  return kind == JobKind::kPrep ? "prep" : "shear";
}

const char* StateName(JobState state) {
  switch (state) {
    case JobState::kPending:
      return "pending";
    case JobState::kRunning:
      return "running";
    case JobState::kDone:
      return "done";
    case JobState::kFailed:
      return "failed";
    case JobState::kCancelled:
      return "cancelled";
  }
  return "unknown";
}

std::optional<JobState> ParseState(std::string_view name) {
  for (JobState s : {JobState::kPending, JobState::kRunning, JobState::kDone, JobState::kFailed,
                     JobState::kCancelled}) {
    if (name == StateName(s)) return s;
  }
  return std::nullopt;
}

std::optional<JobKind> ParseKind(std::string_view name) {
  if (name == "prep") return JobKind::kPrep;
  if (name == "shear") return JobKind::kShear;
  return std::nullopt;
}

std::int64_t JobCounts::Of(JobState state) const {
  switch (state) {
    case JobState::kPending:
      return pending;
    case JobState::kRunning:
      return running;
    case JobState::kDone:
      return done;
    case JobState::kFailed:
      return failed;
    case JobState::kCancelled:
      return cancelled;
  }
  return 0;
}

namespace {

void AddToCounts(JobCounts& counts, std::string_view state, std::int64_t n) {
  if (state == "pending") counts.pending += n;
  if (state == "running") counts.running += n;
  if (state == "done") counts.done += n;
  if (state == "failed") counts.failed += n;
  if (state == "cancelled") counts.cancelled += n;
}

std::string FormatDouble(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

}  // namespace

std::string GroupKey(double mu, double omega_hat_over_2pi, int n) {
  return "mu=" + FormatDouble(mu) + ";omega_hat_over_2pi=" + FormatDouble(omega_hat_over_2pi) +
         ";N=" + std::to_string(n);
}

std::string AssembleJobSpec(const JobPoint& point, const std::string& protocol_json) {
  nlohmann::json spec = nlohmann::json::parse(protocol_json, nullptr, false);
  if (!spec.is_object()) spec = nlohmann::json::object();
  spec["N"] = point.n;
  spec["seed"] = static_cast<std::uint64_t>(point.seed);
  spec["mu"] = point.mu;
  spec["pressure_hat"] = point.pressure_hat;
  spec["gamma0_eff"] = point.gamma0_eff;
  spec["omega_hat_over_2pi"] = point.omega_hat_over_2pi;
  return spec.dump();
}

// ---------------------------------------------------------------------------------------------
// Connections and statements

namespace {

base::Status SqlStatus(int rc, const std::string& what, sqlite3* db) {
  std::string message = what + ": " + (db ? sqlite3_errmsg(db) : sqlite3_errstr(rc));
  switch (rc & 0xff) {
    case SQLITE_FULL:
      return base::Status::ResourceExhausted("database or disk is full (" + message + ")");
    case SQLITE_BUSY:
    case SQLITE_LOCKED:
      return base::Status::ResourceExhausted("database is busy (" + message + ")");
    case SQLITE_CORRUPT:
    case SQLITE_NOTADB:
      return base::Status::Corruption(message);
    case SQLITE_CONSTRAINT:
      return base::Status::FailedPrecondition(message);
    default:
      return base::Status::IOError(message);
  }
}

}  // namespace

class Store::Connection {
 public:
  explicit Connection(sqlite3* db) : db_(db) {}
  ~Connection() {
    for (auto& [sql, stmt] : cache_) sqlite3_finalize(stmt);
    sqlite3_close_v2(db_);
  }
  sqlite3* db() const { return db_; }

  base::Status Exec(const std::string& sql) {
    char* err = nullptr;
    int rc = sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, &err);
    sqlite3_free(err);
    if (rc != SQLITE_OK) return SqlStatus(rc, sql.substr(0, 60), db_);
    return base::Status::Ok();
  }

  // `sql` must outlive the connection (a literal or a static string): statements are cached
  // by its address.
  sqlite3_stmt* Prepare(const char* sql, base::Status& status) {
    auto it = cache_.find(sql);
    if (it != cache_.end()) return it->second;
    sqlite3_stmt* stmt = nullptr;
    int rc = sqlite3_prepare_v3(db_, sql, -1, SQLITE_PREPARE_PERSISTENT, &stmt, nullptr);
    if (rc != SQLITE_OK) {
      status = SqlStatus(rc, std::string("prepare: ") + sql, db_);
      return nullptr;
    }
    cache_.emplace(sql, stmt);
    return stmt;
  }

 private:
  sqlite3* db_;
  std::unordered_map<const char*, sqlite3_stmt*> cache_;
};

namespace {

// One use of a cached prepared statement: bind, step, read; reset on destruction. Errors are
// sticky: after the first, every call does nothing and status() reports it.
class Stmt {
 public:
  Stmt(Store::Connection& c, const char* sql) : db_(c.db()), sql_(sql) {
    stmt_ = c.Prepare(sql, status_);
  }
  ~Stmt() {
    if (stmt_) {
      sqlite3_reset(stmt_);
      sqlite3_clear_bindings(stmt_);
    }
  }
  Stmt(const Stmt&) = delete;
  Stmt& operator=(const Stmt&) = delete;

  Stmt& Bind(std::int64_t v) { return Check(sqlite3_bind_int64(stmt_, Next(), v)); }
  Stmt& Bind(int v) { return Bind(static_cast<std::int64_t>(v)); }
  Stmt& Bind(double v) {
    if (!std::isfinite(v)) return Null();
    return Check(sqlite3_bind_double(stmt_, Next(), v));
  }
  Stmt& Bind(const std::string& v) {
    return Check(
        sqlite3_bind_text(stmt_, Next(), v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT));
  }
  Stmt& Bind(const char* v) { return Bind(std::string(v)); }
  Stmt& Bind(std::optional<double> v) { return v ? Bind(*v) : Null(); }
  Stmt& Bind(std::optional<std::int64_t> v) { return v ? Bind(*v) : Null(); }
  Stmt& Null() { return Check(sqlite3_bind_null(stmt_, Next())); }

  // True when a row is there; false at the end or on error (see status()).
  bool Step() {
    if (!status_.ok()) return false;
    int rc = sqlite3_step(stmt_);
    if (rc == SQLITE_ROW) return true;
    if (rc != SQLITE_DONE) status_ = SqlStatus(rc, std::string("step: ") + Short(), db_);
    return false;
  }
  base::Status Run() {
    while (Step()) {
    }
    return status_;
  }
  const base::Status& status() const { return status_; }

  std::int64_t Int(int col) const { return sqlite3_column_int64(stmt_, col); }
  int Int32(int col) const { return sqlite3_column_int(stmt_, col); }
  double Real(int col) const { return sqlite3_column_double(stmt_, col); }
  bool IsNull(int col) const { return sqlite3_column_type(stmt_, col) == SQLITE_NULL; }
  std::optional<double> OptReal(int col) const {
    return IsNull(col) ? std::nullopt : std::optional<double>(Real(col));
  }
  std::optional<std::int64_t> OptInt(int col) const {
    return IsNull(col) ? std::nullopt : std::optional<std::int64_t>(Int(col));
  }
  std::string Text(int col) const {
    const unsigned char* t = sqlite3_column_text(stmt_, col);
    if (!t) return {};
    return std::string(reinterpret_cast<const char*>(t),
                       static_cast<std::size_t>(sqlite3_column_bytes(stmt_, col)));
  }

 private:
  int Next() { return ++index_; }
  Stmt& Check(int rc) {
    if (status_.ok() && stmt_ && rc != SQLITE_OK) {
      status_ = SqlStatus(rc, std::string("bind: ") + Short(), db_);
    }
    return *this;
  }
  std::string Short() const { return std::string(sql_).substr(0, 60); }

  sqlite3* db_;
  const char* sql_;
  sqlite3_stmt* stmt_ = nullptr;
  base::Status status_;
  int index_ = 0;
};

constexpr const char* kJobColumns =
    "j.id, j.kind, j.key, j.params_json, j.prep_job_id, j.n, j.seed, j.mu, j.pressure_hat, "
    "j.gamma0_eff, j.omega_hat_over_2pi, j.state, j.attempts, j.max_attempts, j.interruptions, "
    "j.lease_owner, j.lease_expires_at, j.cancel_requested, j.progress, j.stage, j.steps_per_s, "
    "j.eta_s, j.checkpoint, j.error, j.created_at, j.started_at, j.finished_at, j.run_seconds, "
    "(SELECT json FROM protocols WHERE id = j.protocol_id), "
    "(SELECT sha256 FROM artifacts WHERE job_id = j.id AND name = 'result.json')";

Job ReadJob(const Stmt& s) {
  Job j;
  j.id = s.Int(0);
  j.kind = ParseKind(s.Text(1)).value_or(JobKind::kShear);
  j.key = s.Text(2);
  j.params_json = s.Text(3);
  j.prep_job_id = s.OptInt(4);
  j.point = {s.Int32(5), s.Int(6), s.Real(7), s.Real(8), s.Real(9), s.Real(10)};
  j.state = ParseState(s.Text(11)).value_or(JobState::kPending);
  j.attempts = s.Int32(12);
  j.max_attempts = s.Int32(13);
  j.interruptions = s.Int32(14);
  j.lease_owner = s.Text(15);
  j.lease_expires_at = s.Real(16);
  j.cancel_requested = s.Int(17) != 0;
  j.progress = s.Real(18);
  j.stage = s.Text(19);
  j.steps_per_s = s.Real(20);
  j.eta_s = s.OptReal(21);
  j.checkpoint = s.Text(22);
  j.error = s.Text(23);
  j.created_at = s.Real(24);
  j.started_at = s.OptReal(25);
  j.finished_at = s.OptReal(26);
  j.run_seconds = s.Real(27);
  if (j.params_json.empty()) j.params_json = AssembleJobSpec(j.point, s.Text(28));
  j.result_sha256 = s.Text(29);
  return j;
}

// SQL with the job columns spliced in, built once per call site.
struct JobSql {
  std::string text;
  JobSql(const char* before, const char* after) : text(std::string(before) + kJobColumns + after) {}
  const char* c_str() const { return text.c_str(); }
};

constexpr const char* kCampaignColumns =
    "c.id, c.name, c.spec_json, c.cancelled, c.created_at, c.updated_at";

Campaign ReadCampaign(const Stmt& s) {
  Campaign c;
  c.id = s.Int(0);
  c.name = s.Text(1);
  c.spec_json = s.Text(2);
  c.cancelled = s.Int(3) != 0;
  c.created_at = s.Real(4);
  c.updated_at = s.Real(5);
  return c;
}

double WallClock() {
  using namespace std::chrono;
  return duration<double>(system_clock::now().time_since_epoch()).count();
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Impl: the writer and the reader pool

struct Store::Impl {
  std::mutex writer_mu;
  std::unique_ptr<Connection> writer;
  std::mutex readers_mu;
  std::vector<std::unique_ptr<Connection>> idle_readers;
  std::string path;
  StoreOptions options;

  static base::Result<std::unique_ptr<Connection>> OpenConnection(const std::string& path,
                                                                  const StoreOptions& options,
                                                                  bool writer) {
    // SQLite's allocation statistics take a global mutex on every malloc; nothing reads them.
    // Has an effect only before SQLite's first use in the process (later it is refused,
    // harmlessly).
    static std::once_flag no_memstatus;
    std::call_once(no_memstatus, [] { sqlite3_config(SQLITE_CONFIG_MEMSTATUS, 0); });
    sqlite3* db = nullptr;
    int flags = SQLITE_OPEN_READWRITE | SQLITE_OPEN_NOMUTEX | (writer ? SQLITE_OPEN_CREATE : 0);
    int rc = sqlite3_open_v2(path.c_str(), &db, flags, nullptr);
    if (rc != SQLITE_OK) {
      base::Status s = SqlStatus(rc, "open " + path, db);
      sqlite3_close_v2(db);
      return s;
    }
    auto c = std::make_unique<Connection>(db);
    sqlite3_busy_timeout(db, options.busy_timeout_ms);
    sqlite3_extended_result_codes(db, 1);
    GS_RETURN_IF_ERROR(c->Exec("PRAGMA foreign_keys = ON"));
    // Page caches large enough for a 100 000-job campaign's indexes (sizes in KiB).
    GS_RETURN_IF_ERROR(
        c->Exec(writer ? "PRAGMA cache_size = -131072" : "PRAGMA cache_size = -8192"));
    if (writer) {
      // WAL: readers run beside the one writer. FULL: a commit is on disk when it returns.
      GS_RETURN_IF_ERROR(c->Exec("PRAGMA journal_mode = WAL"));
      GS_RETURN_IF_ERROR(c->Exec("PRAGMA synchronous = FULL"));
    } else {
      GS_RETURN_IF_ERROR(c->Exec("PRAGMA query_only = ON"));
    }
    return c;
  }

  template <class F>
  base::Status Write(F&& body) {
    std::lock_guard<std::mutex> lock(writer_mu);
    Connection& c = *writer;
    GS_RETURN_IF_ERROR(c.Exec("BEGIN IMMEDIATE"));
    base::Status s = body(c);
    if (s.ok()) s = c.Exec("COMMIT");
    if (!s.ok() && !sqlite3_get_autocommit(c.db())) (void)c.Exec("ROLLBACK");
    return s;
  }

  template <class F>
  base::Status Read(F&& body) {
    std::unique_ptr<Connection> c;
    {
      std::lock_guard<std::mutex> lock(readers_mu);
      if (!idle_readers.empty()) {
        c = std::move(idle_readers.back());
        idle_readers.pop_back();
      }
    }
    if (!c) {
      auto opened = OpenConnection(path, options, false);
      if (!opened.ok()) return opened.status();
      c = std::move(opened).value();
    }
    // One read transaction: every query of `body` sees the same snapshot.
    base::Status s = c->Exec("BEGIN");
    if (s.ok()) {
      s = body(*c);
      if (!sqlite3_get_autocommit(c->db())) {
        base::Status end = c->Exec("COMMIT");
        if (s.ok()) s = end;
      }
    }
    std::lock_guard<std::mutex> lock(readers_mu);
    if (static_cast<int>(idle_readers.size()) < options.read_connections) {
      idle_readers.push_back(std::move(c));
    }
    return s;
  }
};

Store::Store(std::string path, StoreOptions options)
    : path_(std::move(path)), options_(std::move(options)), impl_(std::make_unique<Impl>()) {
  if (!options_.clock) options_.clock = WallClock;
  impl_->path = path_;
  impl_->options = options_;
}

Store::~Store() = default;

double Store::Now() const {
  return options_.clock();
}

base::Result<std::unique_ptr<Store>> Store::Open(const std::string& path, StoreOptions options) {
  std::unique_ptr<Store> store(new Store(path, std::move(options)));
  auto writer = Impl::OpenConnection(path, store->options_, true);
  if (!writer.ok()) {
    const base::Status& s = writer.status();
    std::string message = "cannot open database " + path + ": " + s.message();
    if (s.message().find("unable to open") != std::string::npos ||
        s.message().find("readonly") != std::string::npos ||
        s.message().find("read-only") != std::string::npos) {
      message +=
          " (the database and its directory must be writable: SQLite keeps its -wal and "
          "-shm files beside it)";
    }
    return base::Status(s.code(), message);
  }
  store->impl_->writer = std::move(writer).value();
  GS_RETURN_IF_ERROR(ApplyMigrations(store->impl_->writer->db()));
  return store;
}

base::Result<int> Store::SchemaVersion() {
  std::lock_guard<std::mutex> lock(impl_->writer_mu);
  return gs::store::SchemaVersion(impl_->writer->db());
}

// ---------------------------------------------------------------------------------------------
// Events

namespace {

base::Status AddEvent(Store::Connection& c, double at, std::optional<std::int64_t> job_id,
                      std::optional<std::int64_t> campaign_id, const char* from, const char* to,
                      const std::string& reason, const std::string& owner = {}) {
  Stmt s(c,
         "INSERT INTO events (at, job_id, campaign_id, from_state, to_state, reason, owner) "
         "VALUES (?, ?, ?, ?, ?, ?, ?)");
  s.Bind(at).Bind(job_id).Bind(campaign_id);
  if (from) {
    s.Bind(from);
  } else {
    s.Null();
  }
  s.Bind(to).Bind(reason);
  if (owner.empty()) {
    s.Null();
  } else {
    s.Bind(owner);
  }
  return s.Run();
}

// Fails the not yet finished dependants of a preparation that failed for good.
base::Result<std::int64_t> FailDependants(Store::Connection& c, double now, std::int64_t prep_id,
                                          const std::string& reason) {
  {
    Stmt ev(c,
            "INSERT INTO events (at, job_id, from_state, to_state, reason) "
            "SELECT ?, id, state, 'failed', ? FROM jobs "
            "WHERE prep_job_id = ? AND state IN ('pending', 'cancelled')");
    GS_RETURN_IF_ERROR(ev.Bind(now).Bind(reason).Bind(prep_id).Run());
  }
  Stmt up(c,
          "UPDATE jobs SET state = 'failed', error = ?, finished_at = ? "
          "WHERE prep_job_id = ? AND state IN ('pending', 'cancelled')");
  GS_RETURN_IF_ERROR(up.Bind(reason).Bind(now).Bind(prep_id).Run());
  return static_cast<std::int64_t>(sqlite3_changes(c.db()));
}

// The running job `id` held by `owner`: its attempts, max_attempts, kind, key, attempt start.
struct Owned {
  int attempts = 0, max_attempts = 0, interruptions = 0;
  JobKind kind = JobKind::kShear;
  std::string key;
  double attempt_started_at = 0;
};

base::Result<Owned> LoadOwned(Store::Connection& c, std::int64_t id, const std::string& owner) {
  Stmt s(c,
         "SELECT attempts, max_attempts, interruptions, kind, key, attempt_started_at, state, "
         "lease_owner FROM jobs WHERE id = ?");
  s.Bind(id);
  if (!s.Step()) {
    if (!s.status().ok()) return s.status();
    return base::Status::NotFound("job " + std::to_string(id) + " does not exist");
  }
  if (s.Text(6) != "running" || s.Text(7) != owner) {
    return base::Status::FailedPrecondition("job " + std::to_string(id) + " is " + s.Text(6) +
                                            (s.Text(6) == "running" ? " under " + s.Text(7) : "") +
                                            ", not running under " + owner);
  }
  Owned o;
  o.attempts = s.Int32(0);
  o.max_attempts = s.Int32(1);
  o.interruptions = s.Int32(2);
  o.kind = ParseKind(s.Text(3)).value_or(JobKind::kShear);
  o.key = s.Text(4);
  o.attempt_started_at = s.IsNull(5) ? 0 : s.Real(5);
  return o;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Campaigns

base::Result<SubmitResult> Store::SubmitCampaign(const std::string& name,
                                                 const std::string& spec_canonical,
                                                 const std::string& spec_json,
                                                 const std::vector<NewJob>& jobs,
                                                 int max_attempts) {
  bool given = false;
  return SubmitCampaignBatches(
      name, spec_canonical, spec_json,
      [&](std::vector<NewJob>& batch) -> base::Status {
        batch.clear();
        if (!given) batch = jobs;
        given = true;
        return base::Status::Ok();
      },
      max_attempts);
}

namespace {

// The job counts and first start of a campaign whose links were all just written (schema 0004).
base::Status CountCampaignJobs(Store::Connection& c, std::int64_t campaign_id) {
  {
    Stmt clear(c, "DELETE FROM campaign_job_counts WHERE campaign_id = ?");
    GS_RETURN_IF_ERROR(clear.Bind(campaign_id).Run());
  }
  {
    Stmt count(
        c,
        "INSERT INTO campaign_job_counts (campaign_id, kind, state, n) "
        "SELECT ?1, j.kind, j.state, COUNT(*) FROM campaign_jobs cj "
        "JOIN jobs j ON j.id = cj.job_id WHERE cj.campaign_id = ?1 GROUP BY j.kind, j.state");
    GS_RETURN_IF_ERROR(count.Bind(campaign_id).Run());
  }
  Stmt started(c,
               "UPDATE campaigns SET first_started_at = (SELECT MIN(j.started_at) "
               "FROM campaign_jobs cj JOIN jobs j ON j.id = cj.job_id WHERE cj.campaign_id = ?1) "
               "WHERE id = ?1");
  return started.Bind(campaign_id).Run();
}

// Adds the jobs of `next_batch` that are not stored yet and links every one to the campaign
// (a failed or cancelled stored job is put back to pending); `ids` maps the keys seen to their
// ids. `linked`, when given, is told of each job newly linked to the campaign and the state it
// had before ("new" for a row just added).
using LinkedJob =
    std::function<void(const NewJob& job, std::int64_t id, const std::string& state_before)>;
base::Status LinkJobs(Store::Connection& c, double now, std::int64_t campaign_id,
                      const Store::JobBatchSource& next_batch, int max_attempts,
                      std::unordered_map<std::string, std::int64_t>& ids, SubmitResult& out,
                      const char* requeue_reason, const LinkedJob& linked = {}) {
  std::unordered_map<std::string, std::int64_t> protocol_ids;
  ids.reserve(1024);
  // Preparations first, so that every shear job finds its preparation's id.
  std::vector<NewJob> jobs;
  for (;;) {
    GS_RETURN_IF_ERROR(next_batch(jobs));
    if (jobs.empty()) break;
    for (JobKind pass : {JobKind::kPrep, JobKind::kShear}) {
      for (const NewJob& job : jobs) {
        if (job.kind != pass || ids.count(job.key)) continue;
        std::optional<std::int64_t> prep_id;
        if (job.kind == JobKind::kShear) {
          auto it = ids.find(job.prep_key);
          if (it == ids.end()) {
            Stmt find(c, "SELECT id FROM jobs WHERE key = ? AND kind = 'prep'");
            find.Bind(job.prep_key);
            if (find.Step()) prep_id = find.Int(0);
            GS_RETURN_IF_ERROR(find.status());
            if (!prep_id) {
              return base::Status::InvalidArgument("shear job " + job.key +
                                                   " names an unknown preparation " + job.prep_key);
            }
          } else {
            prep_id = it->second;
          }
        }
        auto [proto, proto_added] = protocol_ids.try_emplace(job.protocol_json, 0);
        if (proto_added) {
          Stmt up(c,
                  "INSERT INTO protocols (json) VALUES (?) ON CONFLICT (json) DO UPDATE SET "
                  "json = excluded.json RETURNING id");
          up.Bind(job.protocol_json);
          if (up.Step()) proto->second = up.Int(0);
          GS_RETURN_IF_ERROR(up.Run());
        }
        Stmt ins(c,
                 "INSERT INTO jobs (kind, key, params_json, protocol_id, prep_job_id, n, seed, "
                 "mu, pressure_hat, gamma0_eff, omega_hat_over_2pi, max_attempts, created_at) "
                 "VALUES (?, ?, '', ?, ?, ?, ?, ?, ?, ?, ?, ?, ?) ON CONFLICT (key) DO NOTHING");
        ins.Bind(KindName(job.kind)).Bind(job.key).Bind(proto->second).Bind(prep_id);
        ins.Bind(job.point.n).Bind(job.point.seed).Bind(job.point.mu).Bind(job.point.pressure_hat);
        ins.Bind(job.point.gamma0_eff).Bind(job.point.omega_hat_over_2pi).Bind(max_attempts);
        GS_RETURN_IF_ERROR(ins.Bind(now).Run());
        std::int64_t id = 0;
        std::string state_before = "new";
        if (sqlite3_changes(c.db()) == 1) {
          id = sqlite3_last_insert_rowid(c.db());
          ++out.jobs_new;
        } else {
          Stmt find(c, "SELECT id, state, kind FROM jobs WHERE key = ?");
          find.Bind(job.key);
          if (!find.Step()) {
            GS_RETURN_IF_ERROR(find.status());
            return base::Status::Internal("job " + job.key + " vanished during submission");
          }
          id = find.Int(0);
          std::string state = find.Text(1);
          state_before = state;
          if (find.Text(2) != KindName(job.kind)) {
            return base::Status::FailedPrecondition("key " + job.key +
                                                    " is stored as a job of another kind");
          }
          if (state == "failed" || state == "cancelled") {
            const std::string reason = std::string(requeue_reason) + std::to_string(campaign_id);
            GS_RETURN_IF_ERROR(AddEvent(c, now, id, campaign_id, state.c_str(), "pending", reason));
            Stmt up(c,
                    "UPDATE jobs SET state = 'pending', attempts = 0, interruptions = 0, "
                    "error = NULL, cancel_requested = 0, finished_at = NULL WHERE id = ?");
            GS_RETURN_IF_ERROR(up.Bind(id).Run());
            ++out.jobs_requeued;
          }
        }
        ids.emplace(job.key, id);
        Stmt link(c, "INSERT OR IGNORE INTO campaign_jobs (campaign_id, job_id) VALUES (?, ?)");
        GS_RETURN_IF_ERROR(link.Bind(campaign_id).Bind(id).Run());
        if (linked && sqlite3_changes(c.db()) == 1) linked(job, id, state_before);
      }
    }
  }
  return base::Status::Ok();
}

}  // namespace

base::Result<SubmitResult> Store::SubmitCampaignBatches(const std::string& name,
                                                        const std::string& spec_canonical,
                                                        const std::string& spec_json,
                                                        const JobBatchSource& next_batch,
                                                        int max_attempts) {
  if (max_attempts < 1) return base::Status::InvalidArgument("max_attempts must be at least 1");
  SubmitResult out;
  const double now = Now();
  base::Status s = impl_->Write([&](Connection& c) -> base::Status {
    {
      Stmt find(c, "SELECT id FROM campaigns WHERE name = ? AND spec_canonical = ?");
      find.Bind(name).Bind(spec_canonical);
      if (find.Step()) {
        out.campaign_id = find.Int(0);
      }
      GS_RETURN_IF_ERROR(find.status());
    }
    if (out.campaign_id != 0) {
      // The same campaign again: nothing changes.
      Stmt count(c, "SELECT COUNT(*) FROM campaign_jobs WHERE campaign_id = ?");
      count.Bind(out.campaign_id);
      if (count.Step()) out.jobs_total = count.Int(0);
      return count.status();
    }
    out.created = true;
    {
      Stmt ins(c,
               "INSERT INTO campaigns (name, spec_canonical, spec_json, created_at, updated_at) "
               "VALUES (?, ?, ?, ?, ?)");
      GS_RETURN_IF_ERROR(
          ins.Bind(name).Bind(spec_canonical).Bind(spec_json).Bind(now).Bind(now).Run());
      out.campaign_id = sqlite3_last_insert_rowid(c.db());
    }
    std::unordered_map<std::string, std::int64_t> ids;
    GS_RETURN_IF_ERROR(LinkJobs(c, now, out.campaign_id, next_batch, max_attempts, ids, out,
                                "requeued by new campaign "));
    out.jobs_total = static_cast<std::int64_t>(ids.size());
    GS_RETURN_IF_ERROR(CountCampaignJobs(c, out.campaign_id));
    return AddEvent(c, now, std::nullopt, out.campaign_id, nullptr, "created",
                    "submitted: " + std::to_string(out.jobs_total) + " jobs, " +
                        std::to_string(out.jobs_new) + " new");
  });
  if (!s.ok()) return s;
  return out;
}

base::Result<std::optional<std::int64_t>> Store::FindCampaign(const std::string& name,
                                                              const std::string& spec_canonical) {
  std::optional<std::int64_t> id;
  base::Status s = impl_->Read([&](Connection& c) {
    Stmt find(c, "SELECT id FROM campaigns WHERE name = ? AND spec_canonical = ?");
    find.Bind(name).Bind(spec_canonical);
    if (find.Step()) id = find.Int(0);
    return find.status();
  });
  if (!s.ok()) return s;
  return id;
}

namespace {

base::Result<Campaign> LoadCampaign(Store::Connection& c, std::int64_t id) {
  static const std::string sql =
      std::string("SELECT ") + kCampaignColumns + " FROM campaigns c WHERE c.id = ?";
  Stmt s(c, sql.c_str());
  s.Bind(id);
  if (s.Step()) return ReadCampaign(s);
  if (!s.status().ok()) return s.status();
  return base::Status::NotFound("campaign " + std::to_string(id) + " does not exist");
}

base::Result<CampaignSummary> LoadSummary(Store::Connection& c, std::int64_t id, double now) {
  auto campaign = LoadCampaign(c, id);
  if (!campaign.ok()) return campaign.status();
  CampaignSummary out;
  out.campaign = std::move(campaign).value();
  double progress_sum = 0;
  {
    // Kept by triggers (schema 0002): a few rows however large the campaign.
    Stmt s(c, "SELECT kind, state, n FROM campaign_job_counts WHERE campaign_id = ?");
    s.Bind(id);
    while (s.Step()) {
      std::string kind = s.Text(0), state = s.Text(1);
      std::int64_t n = s.Int(2);
      AddToCounts(out.counts, state, n);
      if (kind == "shear") AddToCounts(out.shear_counts, state, n);
      if (state == "done") progress_sum += static_cast<double>(n);
    }
    GS_RETURN_IF_ERROR(s.status());
  }
  {
    Stmt s(c, "SELECT first_started_at FROM campaigns WHERE id = ?");
    s.Bind(id);
    if (s.Step()) out.first_started_at = s.OptReal(0);
    GS_RETURN_IF_ERROR(s.status());
  }
  Stmt s(c,
         "SELECT TOTAL(MIN(MAX(j.progress, 0), 1)) FROM jobs j WHERE j.state = 'running' AND "
         "EXISTS (SELECT 1 FROM campaign_jobs cj WHERE cj.campaign_id = ? AND cj.job_id = j.id)");
  s.Bind(id);
  if (s.Step()) progress_sum += s.Real(0);
  GS_RETURN_IF_ERROR(s.status());
  const JobCounts& k = out.counts;
  const std::int64_t total = k.total();
  out.progress = total > 0 ? progress_sum / static_cast<double>(total) : 1.0;
  const bool active = k.pending + k.running > 0;
  if (active && out.first_started_at && out.progress > 0) {
    double elapsed = std::max(0.0, now - *out.first_started_at);
    out.eta_s = elapsed * (1 - out.progress) / out.progress;
  }
  const bool cancelled = out.campaign.cancelled;
  if (k.running > 0) {
    out.state = cancelled ? "cancelling" : "running";
  } else if (k.pending > 0) {
    out.state = cancelled ? "cancelled" : "pending";
  } else if (k.done == total) {
    out.state = "done";
  } else if (cancelled || k.cancelled > 0) {
    out.state = "cancelled";
  } else {
    out.state = "failed";
  }
  return out;
}

}  // namespace

base::Result<ExtendResult> Store::ExtendCampaign(std::int64_t id, const std::string& spec_canonical,
                                                 const std::string& spec_json,
                                                 const JobBatchSource& next_batch,
                                                 int max_attempts) {
  if (max_attempts < 1) return base::Status::InvalidArgument("max_attempts must be at least 1");
  ExtendResult out;
  out.campaign_id = id;
  const double now = Now();
  base::Status s = impl_->Write([&](Connection& c) -> base::Status {
    auto campaign = LoadCampaign(c, id);
    if (!campaign.ok()) return campaign.status();
    {
      Stmt find(c, "SELECT id FROM campaigns WHERE name = ? AND spec_canonical = ? AND id <> ?");
      find.Bind(campaign->name).Bind(spec_canonical).Bind(id);
      if (find.Step()) {
        return base::Status::FailedPrecondition(
            "campaign " + std::to_string(find.Int(0)) +
            " is this spec already (it was submitted as a campaign of its own)");
      }
      GS_RETURN_IF_ERROR(find.status());
    }
    std::unordered_map<std::string, std::int64_t> ids;
    SubmitResult linked;
    linked.campaign_id = id;
    std::set<std::string> groups;  // fit groups that gained jobs: their stored fits are stale
    GS_RETURN_IF_ERROR(LinkJobs(
        c, now, id, next_batch, max_attempts, ids, linked, "requeued by extending campaign ",
        [&](const NewJob& job, std::int64_t, const std::string& state_before) {
          ++out.jobs_added;
          if (job.kind != JobKind::kShear) return;
          ++out.shear_jobs_added;
          if (state_before == "done") ++out.shear_jobs_done_already;
          groups.insert(GroupKey(job.point.mu, job.point.omega_hat_over_2pi, job.point.n));
        }));
    out.jobs_new = linked.jobs_new;
    out.jobs_requeued = linked.jobs_requeued;
    out.groups_changed = static_cast<std::int64_t>(groups.size());
    for (const std::string& g : groups) {
      Stmt drop(c, "DELETE FROM fits WHERE campaign_id = ? AND group_key = ?");
      GS_RETURN_IF_ERROR(drop.Bind(id).Bind(g).Run());
    }
    {
      Stmt up(c,
              "UPDATE campaigns SET spec_canonical = ?, spec_json = ?, cancelled = 0, "
              "updated_at = ? WHERE id = ?");
      GS_RETURN_IF_ERROR(up.Bind(spec_canonical).Bind(spec_json).Bind(now).Bind(id).Run());
    }
    {
      Stmt count(c, "SELECT COUNT(*) FROM campaign_jobs WHERE campaign_id = ?");
      count.Bind(id);
      if (count.Step()) out.jobs_total = count.Int(0);
      GS_RETURN_IF_ERROR(count.status());
    }
    GS_RETURN_IF_ERROR(CountCampaignJobs(c, id));
    return AddEvent(
        c, now, std::nullopt, id, nullptr, "extended",
        "extended: " + std::to_string(out.jobs_added) + " jobs added (" +
            std::to_string(out.jobs_new) + " new, " + std::to_string(out.shear_jobs_done_already) +
            " shear jobs done already), " + std::to_string(out.jobs_total) + " in all; " +
            std::to_string(out.groups_changed) + " fit group(s) to fit again");
  });
  if (!s.ok()) return s;
  return out;
}

base::Result<Campaign> Store::GetCampaign(std::int64_t id) {
  std::optional<Campaign> out;
  base::Status s = impl_->Read([&](Connection& c) -> base::Status {
    auto r = LoadCampaign(c, id);
    if (!r.ok()) return r.status();
    out = std::move(r).value();
    return base::Status::Ok();
  });
  if (!s.ok()) return s;
  return *out;
}

base::Result<std::vector<Campaign>> Store::ListCampaigns() {
  std::vector<Campaign> out;
  base::Status s = impl_->Read([&](Connection& c) {
    static const std::string sql =
        std::string("SELECT ") + kCampaignColumns + " FROM campaigns c ORDER BY c.id";
    Stmt q(c, sql.c_str());
    while (q.Step()) out.push_back(ReadCampaign(q));
    return q.status();
  });
  if (!s.ok()) return s;
  return out;
}

base::Result<CampaignSummary> Store::Summarize(std::int64_t id) {
  std::optional<CampaignSummary> out;
  const double now = Now();
  base::Status s = impl_->Read([&](Connection& c) -> base::Status {
    auto r = LoadSummary(c, id, now);
    if (!r.ok()) return r.status();
    out = std::move(r).value();
    return base::Status::Ok();
  });
  if (!s.ok()) return s;
  return *out;
}

base::Result<std::vector<CampaignSummary>> Store::SummarizeAll() {
  std::vector<CampaignSummary> out;
  const double now = Now();
  base::Status s = impl_->Read([&](Connection& c) -> base::Status {
    std::vector<std::int64_t> ids;
    {
      Stmt q(c, "SELECT id FROM campaigns ORDER BY id");
      while (q.Step()) ids.push_back(q.Int(0));
      GS_RETURN_IF_ERROR(q.status());
    }
    for (std::int64_t id : ids) {
      auto r = LoadSummary(c, id, now);
      if (!r.ok()) return r.status();
      out.push_back(std::move(r).value());
    }
    return base::Status::Ok();
  });
  if (!s.ok()) return s;
  return out;
}

// Jobs of campaign ?1 that no other, not cancelled, campaign also holds.
#define GS_UNSHARED_JOBS_OF_CAMPAIGN                                                  \
  "SELECT cj.job_id FROM campaign_jobs cj WHERE cj.campaign_id = ?1 AND NOT EXISTS (" \
  "SELECT 1 FROM campaign_jobs o JOIN campaigns oc ON oc.id = o.campaign_id "         \
  "WHERE o.job_id = cj.job_id AND o.campaign_id <> ?1 AND oc.cancelled = 0)"

base::Status Store::CancelCampaign(std::int64_t id, const std::string& reason) {
  const double now = Now();
  return impl_->Write([&](Connection& c) -> base::Status {
    auto summary = LoadSummary(c, id, now);
    if (!summary.ok()) return summary.status();
    if (summary->counts.pending + summary->counts.running == 0) {
      return base::Status::FailedPrecondition("campaign " + std::to_string(id) + " is " +
                                              summary->state + ": nothing to cancel");
    }
    // One event for the action, not one per job: a campaign of 10^5 jobs cancelled and
    // resumed a few times would otherwise fill the log. The jobs keep the reason as their error.
    {
      Stmt up(c,
              "UPDATE jobs SET state = 'cancelled', error = ?3, finished_at = ?2 "
              "WHERE state = 'pending' AND id IN (" GS_UNSHARED_JOBS_OF_CAMPAIGN ")");
      GS_RETURN_IF_ERROR(up.Bind(id).Bind(now).Bind(reason).Run());
    }
    {
      Stmt up(c,
              "UPDATE jobs SET cancel_requested = 1 "
              "WHERE state = 'running' AND id IN (" GS_UNSHARED_JOBS_OF_CAMPAIGN ")");
      GS_RETURN_IF_ERROR(up.Bind(id).Run());
    }
    {
      Stmt up(c, "UPDATE campaigns SET cancelled = 1, updated_at = ? WHERE id = ?");
      GS_RETURN_IF_ERROR(up.Bind(now).Bind(id).Run());
    }
    return AddEvent(c, now, std::nullopt, id, summary->state.c_str(), "cancelled", reason);
  });
}

base::Status Store::ResumeCampaign(std::int64_t id, const std::string& reason) {
  const double now = Now();
  return impl_->Write([&](Connection& c) -> base::Status {
    auto summary = LoadSummary(c, id, now);
    if (!summary.ok()) return summary.status();
    const JobCounts& k = summary->counts;
    if (k.failed + k.cancelled == 0 && !summary->campaign.cancelled) {
      return base::Status::FailedPrecondition("campaign " + std::to_string(id) + " is " +
                                              summary->state + ": nothing to resume");
    }
    if (k.failed + k.cancelled == 0 && k.pending + k.running == 0) {
      return base::Status::FailedPrecondition("campaign " + std::to_string(id) +
                                              " is done: nothing to resume");
    }
    {
      Stmt up(c,
              "UPDATE jobs SET state = 'pending', attempts = 0, interruptions = 0, error = NULL, "
              "cancel_requested = 0, finished_at = NULL WHERE state IN ('failed', 'cancelled') "
              "AND id IN (SELECT job_id FROM campaign_jobs WHERE campaign_id = ?)");
      GS_RETURN_IF_ERROR(up.Bind(id).Run());
    }
    {
      Stmt up(c,
              "UPDATE jobs SET cancel_requested = 0 WHERE state = 'running' "
              "AND id IN (SELECT job_id FROM campaign_jobs WHERE campaign_id = ?)");
      GS_RETURN_IF_ERROR(up.Bind(id).Run());
    }
    {
      Stmt up(c, "UPDATE campaigns SET cancelled = 0, updated_at = ? WHERE id = ?");
      GS_RETURN_IF_ERROR(up.Bind(now).Bind(id).Run());
    }
    return AddEvent(c, now, std::nullopt, id, summary->state.c_str(), "resumed", reason);
  });
}

// ---------------------------------------------------------------------------------------------
// Jobs

base::Result<Job> Store::GetJob(std::int64_t id) {
  std::optional<Job> out;
  base::Status s = impl_->Read([&](Connection& c) -> base::Status {
    static const JobSql sql("SELECT ", " FROM jobs j WHERE j.id = ?");
    Stmt q(c, sql.c_str());
    q.Bind(id);
    if (q.Step()) out = ReadJob(q);
    GS_RETURN_IF_ERROR(q.status());
    if (!out) return base::Status::NotFound("job " + std::to_string(id) + " does not exist");
    return base::Status::Ok();
  });
  if (!s.ok()) return s;
  return *out;
}

base::Result<std::optional<Job>> Store::FindJobByKey(const std::string& key) {
  std::optional<Job> out;
  base::Status s = impl_->Read([&](Connection& c) {
    static const JobSql sql("SELECT ", " FROM jobs j WHERE j.key = ?");
    Stmt q(c, sql.c_str());
    q.Bind(key);
    if (q.Step()) out = ReadJob(q);
    return q.status();
  });
  if (!s.ok()) return s;
  return out;
}

base::Result<JobPage> Store::ListCampaignJobs(std::int64_t campaign_id,
                                              std::optional<JobState> state, std::int64_t offset,
                                              std::int64_t limit) {
  JobPage out;
  base::Status s = impl_->Read([&](Connection& c) -> base::Status {
    auto campaign = LoadCampaign(c, campaign_id);
    if (!campaign.ok()) return campaign.status();
    const std::string state_name = state ? StateName(*state) : "";
    {
      Stmt q(c,
             "SELECT TOTAL(n) FROM campaign_job_counts WHERE campaign_id = ?1 "
             "AND (?2 = '' OR state = ?2)");
      q.Bind(campaign_id).Bind(state_name);
      if (q.Step()) out.total = static_cast<std::int64_t>(q.Real(0));
      GS_RETURN_IF_ERROR(q.status());
    }
    if (!state) {
      static const JobSql sql("SELECT ",
                              " FROM campaign_jobs cj JOIN jobs j ON j.id = cj.job_id "
                              "WHERE cj.campaign_id = ?1 ORDER BY cj.job_id LIMIT ?2 OFFSET ?3");
      Stmt q(c, sql.c_str());
      q.Bind(campaign_id).Bind(limit).Bind(offset);
      while (q.Step()) out.jobs.push_back(ReadJob(q));
      return q.status();
    }
    // One state: walk that state's jobs in id order (index jobs_by_state_id), keep the
    // campaign's.
    static const JobSql sql("SELECT ",
                            " FROM jobs j INDEXED BY jobs_by_state_id WHERE j.state = ?2 AND "
                            "EXISTS (SELECT 1 FROM campaign_jobs cj WHERE cj.campaign_id = ?1 "
                            "AND cj.job_id = j.id) ORDER BY j.id LIMIT ?3 OFFSET ?4");
    Stmt q(c, sql.c_str());
    q.Bind(campaign_id).Bind(state_name).Bind(limit).Bind(offset);
    while (q.Step()) out.jobs.push_back(ReadJob(q));
    return q.status();
  });
  if (!s.ok()) return s;
  return out;
}

base::Result<std::vector<std::int64_t>> Store::CampaignsOfJob(std::int64_t job_id) {
  std::vector<std::int64_t> out;
  base::Status s = impl_->Read([&](Connection& c) {
    Stmt q(c, "SELECT campaign_id FROM campaign_jobs WHERE job_id = ? ORDER BY campaign_id");
    q.Bind(job_id);
    while (q.Step()) out.push_back(q.Int(0));
    return q.status();
  });
  if (!s.ok()) return s;
  return out;
}

base::Result<std::optional<Job>> Store::ClaimNext(const std::string& owner, double lease_seconds,
                                                  std::optional<std::int64_t> campaign) {
  std::optional<Job> out;
  const double now = Now();
  base::Status s = impl_->Write([&](Connection& c) -> base::Status {
    std::optional<std::int64_t> id;
    {
      // Preparations first (a small partial index), then shear jobs whose preparation is done.
      Stmt q(c,
             "SELECT j.id FROM jobs j INDEXED BY jobs_pending_preps WHERE j.state = 'pending' "
             "AND j.kind = 'prep' AND (?1 IS NULL OR EXISTS (SELECT 1 FROM campaign_jobs cj "
             "WHERE cj.campaign_id = ?1 AND cj.job_id = j.id)) ORDER BY j.id LIMIT 1");
      q.Bind(campaign);
      if (q.Step()) id = q.Int(0);
      GS_RETURN_IF_ERROR(q.status());
    }
    if (!id) {
      Stmt q(c,
             "SELECT j.id FROM jobs j INDEXED BY jobs_by_state_id WHERE j.state = 'pending' AND "
             "j.kind = 'shear' AND EXISTS (SELECT 1 FROM jobs p WHERE p.id = j.prep_job_id AND "
             "p.state = 'done') AND (?1 IS NULL OR EXISTS (SELECT 1 FROM campaign_jobs cj "
             "WHERE cj.campaign_id = ?1 AND cj.job_id = j.id)) ORDER BY j.id LIMIT 1");
      q.Bind(campaign);
      if (q.Step()) id = q.Int(0);
      GS_RETURN_IF_ERROR(q.status());
    }
    if (!id) return base::Status::Ok();
    {
      Stmt up(c,
              "UPDATE jobs SET state = 'running', lease_owner = ?, lease_expires_at = ?, "
              "attempts = attempts + 1, cancel_requested = 0, "
              "started_at = COALESCE(started_at, ?), attempt_started_at = ? "
              "WHERE id = ? AND state = 'pending'");
      GS_RETURN_IF_ERROR(
          up.Bind(owner).Bind(now + lease_seconds).Bind(now).Bind(now).Bind(*id).Run());
    }
    static const JobSql sql("SELECT ", " FROM jobs j WHERE j.id = ?");
    Stmt q(c, sql.c_str());
    q.Bind(*id);
    if (q.Step()) out = ReadJob(q);
    GS_RETURN_IF_ERROR(q.status());
    return AddEvent(c, now, *id, std::nullopt, "pending", "running",
                    "claimed, attempt " + std::to_string(out ? out->attempts : 0), owner);
  });
  if (!s.ok()) return s;
  return out;
}

base::Result<LeaseRenewal> Store::RenewLeases(const std::string& owner, double lease_seconds,
                                              const std::vector<Heartbeat>& beats) {
  if (beats.empty()) return LeaseRenewal{};
  auto many = RenewLeasesOfMany({{owner, beats}}, lease_seconds);
  if (!many.ok()) return many.status();
  return std::move(many->front());
}

base::Result<std::vector<LeaseRenewal>> Store::RenewLeasesOfMany(
    const std::vector<OwnerBeats>& owners, double lease_seconds) {
  std::vector<LeaseRenewal> out(owners.size());
  const double now = Now();
  base::Status s = impl_->Write([&](Connection& c) -> base::Status {
    for (std::size_t i = 0; i < owners.size(); ++i) {
      out[i] = {};
      for (const Heartbeat& b : owners[i].beats) {
        Stmt up(c,
                "UPDATE jobs SET lease_expires_at = ?, progress = ?, stage = ?, steps_per_s = ?, "
                "eta_s = ?, checkpoint = COALESCE(NULLIF(?, ''), checkpoint) "
                "WHERE id = ? AND state = 'running' AND lease_owner = ? "
                "RETURNING cancel_requested");
        up.Bind(now + lease_seconds).Bind(std::clamp(b.progress, 0.0, 1.0)).Bind(b.stage);
        up.Bind(b.steps_per_s).Bind(b.eta_s).Bind(b.checkpoint).Bind(b.job_id);
        up.Bind(owners[i].owner);
        bool found = false, cancel = false;
        while (up.Step()) {
          found = true;
          cancel = up.Int(0) != 0;
        }
        GS_RETURN_IF_ERROR(up.status());
        if (!found) out[i].lost.push_back(b.job_id);
        if (found && cancel) out[i].cancel_requested.push_back(b.job_id);
      }
    }
    return base::Status::Ok();
  });
  if (!s.ok()) return s;
  return out;
}

base::Status Store::CompleteJob(std::int64_t id, const std::string& owner,
                                const std::string& result_json, const ResultColumns& r,
                                const std::vector<Artifact>& files) {
  const double now = Now();
  return impl_->Write([&](Connection& c) -> base::Status {
    auto owned = LoadOwned(c, id, owner);
    if (!owned.ok()) return owned.status();
    {
      Stmt up(c,
              "UPDATE jobs SET state = 'done', progress = 1, lease_owner = NULL, "
              "lease_expires_at = NULL, cancel_requested = 0, error = NULL, finished_at = ?1, "
              "eta_s = 0, run_seconds = run_seconds + MAX(0, ?1 - COALESCE(attempt_started_at, "
              "?1)) WHERE id = ?2 AND state = 'running' AND lease_owner = ?3");
      GS_RETURN_IF_ERROR(up.Bind(now).Bind(id).Bind(owner).Run());
    }
    if (owned->kind == JobKind::kShear) {
      Stmt ins(c,
               "INSERT OR REPLACE INTO results (job_id, result_json, storage_modulus, "
               "loss_modulus, storage_modulus_err, loss_modulus_err, storage_modulus_h1, "
               "loss_modulus_h1, phi_mean, z_mean, mu_macro, coupled_stress_ratio_max, "
               "created_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)");
      ins.Bind(id).Bind(result_json).Bind(r.storage_modulus).Bind(r.loss_modulus);
      ins.Bind(r.storage_modulus_err).Bind(r.loss_modulus_err).Bind(r.storage_modulus_h1);
      ins.Bind(r.loss_modulus_h1).Bind(r.phi_mean).Bind(r.z_mean).Bind(r.mu_macro);
      GS_RETURN_IF_ERROR(ins.Bind(r.coupled_stress_ratio_max).Bind(now).Run());
    }
    {
      Stmt del(c, "DELETE FROM artifacts WHERE job_id = ?");
      GS_RETURN_IF_ERROR(del.Bind(id).Run());
    }
    for (const Artifact& f : files) {
      Stmt ins(c,
               "INSERT OR REPLACE INTO artifacts (job_id, name, path, sha256, bytes, created_at) "
               "VALUES (?, ?, ?, ?, ?, ?)");
      GS_RETURN_IF_ERROR(
          ins.Bind(id).Bind(f.name).Bind(f.path).Bind(f.sha256).Bind(f.bytes).Bind(now).Run());
    }
    return AddEvent(c, now, id, std::nullopt, "running", "done",
                    "finished, attempt " + std::to_string(owned->attempts), owner);
  });
}

base::Result<FailOutcome> Store::FailAttempt(std::int64_t id, const std::string& owner,
                                             const std::string& reason) {
  FailOutcome out;
  const double now = Now();
  base::Status s = impl_->Write([&](Connection& c) -> base::Status {
    auto owned = LoadOwned(c, id, owner);
    if (!owned.ok()) return owned.status();
    const bool final = owned->attempts >= owned->max_attempts;
    out.state = final ? JobState::kFailed : JobState::kPending;
    const std::string text = "attempt " + std::to_string(owned->attempts) + "/" +
                             std::to_string(owned->max_attempts) + " failed: " + reason;
    {
      Stmt up(c,
              "UPDATE jobs SET state = ?1, lease_owner = NULL, lease_expires_at = NULL, "
              "cancel_requested = 0, error = ?2, "
              "finished_at = CASE WHEN ?1 = 'failed' THEN ?3 ELSE NULL END, "
              "run_seconds = run_seconds + MAX(0, ?3 - COALESCE(attempt_started_at, ?3)) "
              "WHERE id = ?4 AND state = 'running' AND lease_owner = ?5");
      GS_RETURN_IF_ERROR(
          up.Bind(StateName(out.state)).Bind(text).Bind(now).Bind(id).Bind(owner).Run());
    }
    GS_RETURN_IF_ERROR(AddEvent(c, now, id, std::nullopt, "running", StateName(out.state),
                                text + (final ? "" : "; will retry"), owner));
    if (final && owned->kind == JobKind::kPrep) {
      auto n = FailDependants(c, now, id,
                              "preparation job " + std::to_string(id) + " failed: " + reason);
      if (!n.ok()) return n.status();
      out.dependants_failed = *n;
    }
    return base::Status::Ok();
  });
  if (!s.ok()) return s;
  return out;
}

base::Status Store::AddNotice(std::int64_t id, const std::string& owner, const std::string& text) {
  const double now = Now();
  return impl_->Write([&](Connection& c) -> base::Status {
    auto owned = LoadOwned(c, id, owner);
    if (!owned.ok()) return owned.status();
    return AddEvent(c, now, id, std::nullopt, "running", "notice", text, owner);
  });
}

base::Status Store::WithdrawResult(std::int64_t id, const std::string& reason) {
  const double now = Now();
  return impl_->Write([&](Connection& c) -> base::Status {
    {
      Stmt q(c, "SELECT state FROM jobs WHERE id = ?");
      q.Bind(id);
      if (!q.Step()) {
        GS_RETURN_IF_ERROR(q.status());
        return base::Status::NotFound("job " + std::to_string(id) + " does not exist");
      }
      if (q.Text(0) != "done") {
        return base::Status::FailedPrecondition("job " + std::to_string(id) + " is " + q.Text(0) +
                                                ", not done");
      }
    }
    for (const char* sql :
         {"DELETE FROM results WHERE job_id = ?", "DELETE FROM artifacts WHERE job_id = ?",
          "UPDATE jobs SET state = 'pending', attempts = 0, interruptions = 0, "
          "progress = 0, stage = '', error = NULL, finished_at = NULL, "
          "checkpoint = NULL WHERE id = ?"}) {
      Stmt st(c, sql);
      GS_RETURN_IF_ERROR(st.Bind(id).Run());
    }
    return AddEvent(c, now, id, std::nullopt, "done", "pending", reason);
  });
}

base::Status Store::ReleaseJob(std::int64_t id, const std::string& owner,
                               const std::string& reason) {
  const double now = Now();
  return impl_->Write([&](Connection& c) -> base::Status {
    auto owned = LoadOwned(c, id, owner);
    if (!owned.ok()) return owned.status();
    Stmt up(c,
            "UPDATE jobs SET state = 'pending', lease_owner = NULL, lease_expires_at = NULL, "
            "cancel_requested = 0, attempts = MAX(0, attempts - 1), "
            "run_seconds = run_seconds + MAX(0, ?1 - COALESCE(attempt_started_at, ?1)) "
            "WHERE id = ?2 AND state = 'running' AND lease_owner = ?3");
    GS_RETURN_IF_ERROR(up.Bind(now).Bind(id).Bind(owner).Run());
    return AddEvent(c, now, id, std::nullopt, "running", "pending", reason, owner);
  });
}

base::Status Store::FinishCancelled(std::int64_t id, const std::string& owner,
                                    const std::string& reason) {
  const double now = Now();
  return impl_->Write([&](Connection& c) -> base::Status {
    auto owned = LoadOwned(c, id, owner);
    if (!owned.ok()) return owned.status();
    Stmt up(c,
            "UPDATE jobs SET state = 'cancelled', lease_owner = NULL, lease_expires_at = NULL, "
            "cancel_requested = 0, error = ?4, finished_at = ?1, "
            "run_seconds = run_seconds + MAX(0, ?1 - COALESCE(attempt_started_at, ?1)) "
            "WHERE id = ?2 AND state = 'running' AND lease_owner = ?3");
    GS_RETURN_IF_ERROR(up.Bind(now).Bind(id).Bind(owner).Bind(reason).Run());
    return AddEvent(c, now, id, std::nullopt, "running", "cancelled", reason, owner);
  });
}

namespace {

// Running jobs in `ids` go back to pending as interrupted; too many interruptions fail them.
base::Result<std::int64_t> Interrupt(Store::Connection& c, double now,
                                     const std::vector<std::int64_t>& ids,
                                     const std::string& reason) {
  std::int64_t n = 0;
  for (std::int64_t id : ids) {
    int interruptions = 0;
    std::string kind, owner;
    {
      Stmt q(
          c,
          "SELECT interruptions, kind, lease_owner FROM jobs WHERE id = ? AND state = 'running'");
      q.Bind(id);
      if (!q.Step()) {
        GS_RETURN_IF_ERROR(q.status());
        continue;
      }
      interruptions = q.Int32(0) + 1;
      kind = q.Text(1);
      owner = q.Text(2);
    }
    const bool fail = interruptions >= Store::kMaxInterruptions;
    const std::string text =
        fail ? "interrupted " + std::to_string(interruptions) + " times; last: " + reason : reason;
    {
      Stmt up(c,
              "UPDATE jobs SET state = ?1, lease_owner = NULL, lease_expires_at = NULL, "
              "cancel_requested = 0, attempts = MAX(0, attempts - 1), interruptions = ?2, "
              "error = CASE WHEN ?1 = 'failed' THEN ?3 ELSE error END, "
              "finished_at = CASE WHEN ?1 = 'failed' THEN ?4 ELSE NULL END WHERE id = ?5");
      GS_RETURN_IF_ERROR(up.Bind(fail ? "failed" : "pending")
                             .Bind(interruptions)
                             .Bind(text)
                             .Bind(now)
                             .Bind(id)
                             .Run());
    }
    GS_RETURN_IF_ERROR(
        AddEvent(c, now, id, std::nullopt, "running", fail ? "failed" : "pending", text, owner));
    if (fail && kind == "prep") {
      auto d =
          FailDependants(c, now, id, "preparation job " + std::to_string(id) + " failed: " + text);
      if (!d.ok()) return d.status();
    }
    ++n;
  }
  return n;
}

}  // namespace

base::Result<std::int64_t> Store::ReclaimExpired() {
  std::int64_t n = 0;
  const double now = Now();
  // Most of the time there is nothing to reclaim: look without taking the write lock.
  bool any = false;
  GS_RETURN_IF_ERROR(impl_->Read([&](Connection& c) {
    Stmt q(c, "SELECT 1 FROM jobs WHERE state = 'running' AND lease_expires_at < ? LIMIT 1");
    q.Bind(now);
    any = q.Step();
    return q.status();
  }));
  if (!any) return n;
  base::Status s = impl_->Write([&](Connection& c) -> base::Status {
    std::vector<std::int64_t> ids;
    {
      Stmt q(c, "SELECT id FROM jobs WHERE state = 'running' AND lease_expires_at < ? ORDER BY id");
      q.Bind(now);
      while (q.Step()) ids.push_back(q.Int(0));
      GS_RETURN_IF_ERROR(q.status());
    }
    auto r = Interrupt(c, now, ids, "lease expired; reclaimed");
    if (!r.ok()) return r.status();
    n = *r;
    return base::Status::Ok();
  });
  if (!s.ok()) return s;
  return n;
}

base::Result<std::int64_t> Store::ReclaimOwners(
    const std::function<bool(const std::string&)>& is_dead, const std::string& reason) {
  std::int64_t n = 0;
  const double now = Now();
  base::Status s = impl_->Write([&](Connection& c) -> base::Status {
    std::vector<std::int64_t> ids;
    {
      Stmt q(c, "SELECT id, lease_owner FROM jobs WHERE state = 'running' ORDER BY id");
      while (q.Step()) {
        if (is_dead(q.Text(1))) ids.push_back(q.Int(0));
      }
      GS_RETURN_IF_ERROR(q.status());
    }
    auto r = Interrupt(c, now, ids, reason);
    if (!r.ok()) return r.status();
    n = *r;
    return base::Status::Ok();
  });
  if (!s.ok()) return s;
  return n;
}

// ---------------------------------------------------------------------------------------------
// Results and fits

namespace {

constexpr const char* kResultSelect =
    "SELECT j.id, j.key, j.params_json, j.n, j.seed, j.mu, j.pressure_hat, j.gamma0_eff, "
    "j.omega_hat_over_2pi, r.result_json, r.storage_modulus, r.loss_modulus, "
    "r.storage_modulus_err, r.loss_modulus_err, r.storage_modulus_h1, r.loss_modulus_h1, "
    "r.phi_mean, r.z_mean, r.mu_macro, r.coupled_stress_ratio_max, "
    "(SELECT json FROM protocols WHERE id = j.protocol_id) "
    "FROM campaign_jobs cj JOIN jobs j ON j.id = cj.job_id JOIN results r ON r.job_id = j.id "
    "WHERE cj.campaign_id = ?1 AND j.state = 'done' ";

ResultRow ReadResult(const Stmt& s) {
  ResultRow r;
  r.job_id = s.Int(0);
  r.key = s.Text(1);
  r.params_json = s.Text(2);
  r.point = {s.Int32(3), s.Int(4), s.Real(5), s.Real(6), s.Real(7), s.Real(8)};
  r.result_json = s.Text(9);
  ResultColumns& c = r.columns;
  c.storage_modulus = s.OptReal(10);
  c.loss_modulus = s.OptReal(11);
  c.storage_modulus_err = s.OptReal(12);
  c.loss_modulus_err = s.OptReal(13);
  c.storage_modulus_h1 = s.OptReal(14);
  c.loss_modulus_h1 = s.OptReal(15);
  c.phi_mean = s.OptReal(16);
  c.z_mean = s.OptReal(17);
  c.mu_macro = s.OptReal(18);
  c.coupled_stress_ratio_max = s.OptReal(19);
  if (r.params_json.empty()) r.params_json = AssembleJobSpec(r.point, s.Text(20));
  return r;
}

}  // namespace

base::Result<std::vector<ResultRow>> Store::CampaignResults(std::int64_t campaign_id) {
  std::vector<ResultRow> out;
  base::Status s = impl_->Read([&](Connection& c) -> base::Status {
    auto campaign = LoadCampaign(c, campaign_id);
    if (!campaign.ok()) return campaign.status();
    static const std::string sql = std::string(kResultSelect) + "ORDER BY j.id";
    Stmt q(c, sql.c_str());
    q.Bind(campaign_id);
    while (q.Step()) out.push_back(ReadResult(q));
    return q.status();
  });
  if (!s.ok()) return s;
  return out;
}

base::Result<std::vector<FitGroup>> Store::CampaignGroups(std::int64_t campaign_id) {
  std::vector<FitGroup> out;
  base::Status s = impl_->Read([&](Connection& c) -> base::Status {
    auto campaign = LoadCampaign(c, campaign_id);
    if (!campaign.ok()) return campaign.status();
    Stmt q(c,
           "SELECT j.mu, j.omega_hat_over_2pi, j.n, j.state, COUNT(*) FROM campaign_jobs cj "
           "JOIN jobs j ON j.id = cj.job_id WHERE cj.campaign_id = ? AND j.kind = 'shear' "
           "GROUP BY j.mu, j.omega_hat_over_2pi, j.n, j.state "
           "ORDER BY j.mu, j.omega_hat_over_2pi, j.n");
    q.Bind(campaign_id);
    while (q.Step()) {
      double mu = q.Real(0), omega = q.Real(1);
      int n = q.Int32(2);
      if (out.empty() || out.back().mu != mu || out.back().omega_hat_over_2pi != omega ||
          out.back().n != n) {
        out.push_back(FitGroup{mu, omega, n, {}});
      }
      AddToCounts(out.back().counts, q.Text(3), q.Int(4));
    }
    return q.status();
  });
  if (!s.ok()) return s;
  return out;
}

base::Result<JobCounts> Store::GroupCounts(std::int64_t campaign_id, double mu,
                                           double omega_hat_over_2pi, int n) {
  JobCounts out;
  base::Status s = impl_->Read([&](Connection& c) {
    Stmt q(c,
           "SELECT j.state, COUNT(*) FROM jobs j INDEXED BY jobs_by_group WHERE j.mu = ?2 AND "
           "j.omega_hat_over_2pi = ?3 AND j.n = ?4 AND j.kind = 'shear' AND EXISTS (SELECT 1 "
           "FROM campaign_jobs cj WHERE cj.campaign_id = ?1 AND cj.job_id = j.id) "
           "GROUP BY j.state");
    q.Bind(campaign_id).Bind(mu).Bind(omega_hat_over_2pi).Bind(n);
    while (q.Step()) AddToCounts(out, q.Text(0), q.Int(1));
    return q.status();
  });
  if (!s.ok()) return s;
  return out;
}

base::Result<std::vector<ResultRow>> Store::GroupResults(std::int64_t campaign_id, double mu,
                                                         double omega_hat_over_2pi, int n) {
  std::vector<ResultRow> out;
  base::Status s = impl_->Read([&](Connection& c) {
    static const std::string sql =
        "SELECT j.id, j.key, j.params_json, j.n, j.seed, j.mu, j.pressure_hat, j.gamma0_eff, "
        "j.omega_hat_over_2pi, r.result_json, r.storage_modulus, r.loss_modulus, "
        "r.storage_modulus_err, r.loss_modulus_err, r.storage_modulus_h1, r.loss_modulus_h1, "
        "r.phi_mean, r.z_mean, r.mu_macro, r.coupled_stress_ratio_max, "
        "(SELECT json FROM protocols WHERE id = j.protocol_id) "
        "FROM jobs j INDEXED BY jobs_by_group JOIN results r ON r.job_id = j.id "
        "WHERE j.mu = ?2 AND j.omega_hat_over_2pi = ?3 AND j.n = ?4 AND j.kind = 'shear' "
        "AND j.state = 'done' AND EXISTS (SELECT 1 FROM campaign_jobs cj "
        "WHERE cj.campaign_id = ?1 AND cj.job_id = j.id) ORDER BY j.id";
    Stmt q(c, sql.c_str());
    q.Bind(campaign_id).Bind(mu).Bind(omega_hat_over_2pi).Bind(n);
    while (q.Step()) out.push_back(ReadResult(q));
    return q.status();
  });
  if (!s.ok()) return s;
  return out;
}

namespace {

std::string IdsToJson(const std::vector<std::int64_t>& ids) {
  std::string out = "[";
  for (std::size_t i = 0; i < ids.size(); ++i) {
    if (i) out += ",";
    out += std::to_string(ids[i]);
  }
  return out + "]";
}

std::vector<std::int64_t> IdsFromJson(const std::string& text) {
  std::vector<std::int64_t> out;
  std::int64_t v = 0;
  bool in = false;
  for (char ch : text) {
    if (ch >= '0' && ch <= '9') {
      v = v * 10 + (ch - '0');
      in = true;
    } else if (in) {
      out.push_back(v);
      v = 0;
      in = false;
    }
  }
  if (in) out.push_back(v);
  return out;
}

}  // namespace

base::Status Store::StoreFit(const FitRow& fit) {
  const double now = Now();
  return impl_->Write([&](Connection& c) -> base::Status {
    Stmt ins(c,
             "INSERT INTO fits (campaign_id, group_key, mu, omega_hat_over_2pi, n, status, "
             "fit_json, job_ids_json, created_at) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9) "
             "ON CONFLICT (campaign_id, group_key) DO UPDATE SET status = ?6, fit_json = ?7, "
             "job_ids_json = ?8, created_at = ?9");
    ins.Bind(fit.campaign_id).Bind(fit.group_key).Bind(fit.mu).Bind(fit.omega_hat_over_2pi);
    ins.Bind(fit.n).Bind(fit.status).Bind(fit.fit_json).Bind(IdsToJson(fit.job_ids)).Bind(now);
    GS_RETURN_IF_ERROR(ins.Run());
    return AddEvent(c, now, std::nullopt, fit.campaign_id, nullptr, "fit",
                    fit.group_key + ": " + fit.status + " from " +
                        std::to_string(fit.job_ids.size()) + " jobs");
  });
}

base::Result<std::vector<FitRow>> Store::CampaignFits(std::int64_t campaign_id) {
  std::vector<FitRow> out;
  base::Status s = impl_->Read([&](Connection& c) -> base::Status {
    auto campaign = LoadCampaign(c, campaign_id);
    if (!campaign.ok()) return campaign.status();
    Stmt q(c,
           "SELECT campaign_id, group_key, mu, omega_hat_over_2pi, n, status, fit_json, "
           "job_ids_json, created_at FROM fits WHERE campaign_id = ? "
           "ORDER BY mu, omega_hat_over_2pi, n");
    q.Bind(campaign_id);
    while (q.Step()) {
      FitRow f;
      f.campaign_id = q.Int(0);
      f.group_key = q.Text(1);
      f.mu = q.Real(2);
      f.omega_hat_over_2pi = q.Real(3);
      f.n = q.Int32(4);
      f.status = q.Text(5);
      f.fit_json = q.Text(6);
      f.job_ids = IdsFromJson(q.Text(7));
      f.created_at = q.Real(8);
      out.push_back(std::move(f));
    }
    return q.status();
  });
  if (!s.ok()) return s;
  return out;
}

base::Result<std::vector<StaleGroup>> Store::GroupsNeedingFit(
    std::optional<std::int64_t> campaign) {
  std::vector<StaleGroup> out;
  base::Status s = impl_->Read([&](Connection& c) -> base::Status {
    std::map<std::pair<std::int64_t, std::string>, double> fitted_at;
    {
      Stmt q(c,
             "SELECT campaign_id, group_key, created_at FROM fits WHERE ?1 IS NULL OR "
             "campaign_id = ?1");
      q.Bind(campaign);
      while (q.Step()) fitted_at[{q.Int(0), q.Text(1)}] = q.Real(2);
      GS_RETURN_IF_ERROR(q.status());
    }
    Stmt q(c,
           "SELECT cj.campaign_id, j.mu, j.omega_hat_over_2pi, j.n, "
           "TOTAL(j.state IN ('pending', 'running')), TOTAL(j.state = 'done'), "
           "MAX(CASE WHEN j.state = 'done' THEN j.finished_at END) "
           "FROM campaign_jobs cj JOIN jobs j ON j.id = cj.job_id "
           "WHERE j.kind = 'shear' AND (?1 IS NULL OR cj.campaign_id = ?1) "
           "GROUP BY cj.campaign_id, j.mu, j.omega_hat_over_2pi, j.n "
           "ORDER BY cj.campaign_id, j.mu, j.omega_hat_over_2pi, j.n");
    q.Bind(campaign);
    while (q.Step()) {
      if (q.Real(4) > 0 || q.Real(5) == 0) continue;
      const StaleGroup g{q.Int(0), q.Real(1), q.Real(2), q.Int32(3)};
      auto it = fitted_at.find({g.campaign_id, GroupKey(g.mu, g.omega_hat_over_2pi, g.n)});
      if (it != fitted_at.end() && !(it->second < q.Real(6))) continue;
      out.push_back(g);
    }
    return q.status();
  });
  if (!s.ok()) return s;
  return out;
}

// ---------------------------------------------------------------------------------------------
// Files

base::Result<std::vector<DoneJob>> Store::DoneJobs(std::optional<std::int64_t> campaign) {
  std::vector<DoneJob> out;
  base::Status s = impl_->Read([&](Connection& c) -> base::Status {
    if (campaign) {
      auto found = LoadCampaign(c, *campaign);
      if (!found.ok()) return found.status();
    }
    std::unordered_map<std::int64_t, std::size_t> index;
    {
      static const JobSql sql("SELECT ",
                              ", r.result_json, r.storage_modulus, r.loss_modulus, "
                              "r.storage_modulus_err, r.loss_modulus_err, r.storage_modulus_h1, "
                              "r.loss_modulus_h1, r.phi_mean, r.z_mean, r.mu_macro, "
                              "r.coupled_stress_ratio_max FROM jobs j LEFT JOIN results r "
                              "ON r.job_id = j.id WHERE j.state = 'done' AND (?1 IS NULL OR EXISTS "
                              "(SELECT 1 FROM campaign_jobs cj WHERE cj.campaign_id = ?1 "
                              "AND cj.job_id = j.id)) ORDER BY j.id");
      Stmt q(c, sql.c_str());
      q.Bind(campaign);
      while (q.Step()) {
        DoneJob d;
        d.job = ReadJob(q);
        if (!q.IsNull(30)) d.result_json = q.Text(30);
        ResultColumns& k = d.columns;
        k.storage_modulus = q.OptReal(31);
        k.loss_modulus = q.OptReal(32);
        k.storage_modulus_err = q.OptReal(33);
        k.loss_modulus_err = q.OptReal(34);
        k.storage_modulus_h1 = q.OptReal(35);
        k.loss_modulus_h1 = q.OptReal(36);
        k.phi_mean = q.OptReal(37);
        k.z_mean = q.OptReal(38);
        k.mu_macro = q.OptReal(39);
        k.coupled_stress_ratio_max = q.OptReal(40);
        index[d.job.id] = out.size();
        out.push_back(std::move(d));
      }
      GS_RETURN_IF_ERROR(q.status());
    }
    Stmt q(c,
           "SELECT a.job_id, a.name, a.path, a.sha256, a.bytes FROM artifacts a "
           "JOIN jobs j ON j.id = a.job_id WHERE j.state = 'done' AND (?1 IS NULL OR EXISTS "
           "(SELECT 1 FROM campaign_jobs cj WHERE cj.campaign_id = ?1 AND cj.job_id = j.id)) "
           "ORDER BY a.job_id, a.name");
    q.Bind(campaign);
    while (q.Step()) {
      auto it = index.find(q.Int(0));
      if (it == index.end()) continue;
      out[it->second].files.push_back({q.Text(1), q.Text(2), q.Text(3), q.Int(4)});
    }
    return q.status();
  });
  if (!s.ok()) return s;
  return out;
}

// ---------------------------------------------------------------------------------------------
// Events and metrics

namespace {

Event ReadEvent(const Stmt& q) {
  Event e;
  e.id = q.Int(0);
  e.at = q.Real(1);
  e.job_id = q.OptInt(2);
  e.campaign_id = q.OptInt(3);
  e.from_state = q.Text(4);
  e.to_state = q.Text(5);
  e.reason = q.Text(6);
  e.owner = q.Text(7);
  return e;
}

}  // namespace

base::Result<std::vector<Artifact>> Store::JobArtifacts(std::int64_t id) {
  std::vector<Artifact> out;
  base::Status s = impl_->Read([&](Connection& c) -> base::Status {
    {
      Stmt job(c, "SELECT 1 FROM jobs WHERE id = ?");
      job.Bind(id);
      const bool found = job.Step();
      GS_RETURN_IF_ERROR(job.status());
      if (!found) return base::Status::NotFound("job " + std::to_string(id) + " does not exist");
    }
    Stmt q(c, "SELECT name, path, sha256, bytes FROM artifacts WHERE job_id = ? ORDER BY name");
    q.Bind(id);
    while (q.Step()) out.push_back({q.Text(0), q.Text(1), q.Text(2), q.Int(3)});
    return q.status();
  });
  if (!s.ok()) return s;
  return out;
}

base::Result<std::vector<Event>> Store::JobEvents(std::int64_t job_id) {
  std::vector<Event> out;
  base::Status s = impl_->Read([&](Connection& c) {
    Stmt q(c,
           "SELECT id, at, job_id, campaign_id, from_state, to_state, reason, owner FROM events "
           "WHERE job_id = ? ORDER BY id");
    q.Bind(job_id);
    while (q.Step()) out.push_back(ReadEvent(q));
    return q.status();
  });
  if (!s.ok()) return s;
  return out;
}

base::Result<std::vector<Event>> Store::CampaignEvents(std::int64_t campaign_id,
                                                       std::int64_t limit) {
  std::vector<Event> out;
  base::Status s = impl_->Read([&](Connection& c) {
    Stmt q(c,
           "SELECT id, at, job_id, campaign_id, from_state, to_state, reason, owner FROM events "
           "WHERE campaign_id = ? ORDER BY id DESC LIMIT ?");
    q.Bind(campaign_id).Bind(limit);
    while (q.Step()) out.push_back(ReadEvent(q));
    return q.status();
  });
  if (!s.ok()) return s;
  return out;
}

base::Result<std::vector<Event>> Store::CampaignNotices(std::int64_t campaign_id,
                                                        std::int64_t limit) {
  std::vector<Event> out;
  base::Status s = impl_->Read([&](Connection& c) {
    Stmt q(c,
           "SELECT e.id, e.at, e.job_id, e.campaign_id, e.from_state, e.to_state, e.reason, "
           "e.owner FROM events e INDEXED BY events_notices WHERE e.to_state = 'notice' AND "
           "EXISTS (SELECT 1 FROM campaign_jobs cj WHERE cj.campaign_id = ? "
           "AND cj.job_id = e.job_id) ORDER BY e.id DESC LIMIT ?");
    q.Bind(campaign_id).Bind(limit);
    while (q.Step()) out.push_back(ReadEvent(q));
    return q.status();
  });
  if (!s.ok()) return s;
  return out;
}

base::Result<JobCounts> Store::CountAllJobs() {
  JobCounts out;
  base::Status s = impl_->Read([&](Connection& c) {
    Stmt q(c, "SELECT state, COUNT(*) FROM jobs GROUP BY state");
    while (q.Step()) AddToCounts(out, q.Text(0), q.Int(1));
    return q.status();
  });
  if (!s.ok()) return s;
  return out;
}

base::Result<std::int64_t> Store::QueueDepth() {
  std::int64_t out = 0;
  base::Status s = impl_->Read([&](Connection& c) {
    Stmt q(c,
           "SELECT (SELECT COUNT(*) FROM jobs WHERE state = 'pending' AND kind = 'prep') + "
           "(SELECT COUNT(*) FROM jobs p JOIN jobs s INDEXED BY jobs_by_prep_state "
           "ON s.prep_job_id = p.id AND s.state = 'pending' "
           "WHERE p.kind = 'prep' AND p.state = 'done')");
    if (q.Step()) out = q.Int(0);
    return q.status();
  });
  if (!s.ok()) return s;
  return out;
}

base::Result<std::vector<CampaignQueue>> Store::QueueByCampaign() {
  std::vector<CampaignQueue> out;
  base::Status s = impl_->Read([&](Connection& c) {
    Stmt q(
        c,
        "SELECT cj.campaign_id, "
        "SUM(j.state = 'pending' AND (j.kind = 'prep' OR EXISTS (SELECT 1 FROM jobs p "
        "WHERE p.id = j.prep_job_id AND p.state = 'done'))), "
        "SUM(j.state = 'running'), (SELECT cancelled FROM campaigns WHERE id = cj.campaign_id) "
        "FROM campaign_jobs cj JOIN jobs j ON j.id = cj.job_id "
        "WHERE j.state IN ('pending', 'running') GROUP BY cj.campaign_id ORDER BY cj.campaign_id");
    while (q.Step()) out.push_back({q.Int(0), q.Int(1), q.Int(2), q.Int(3) != 0});
    return q.status();
  });
  if (!s.ok()) return s;
  return out;
}

base::Result<std::vector<std::pair<std::int64_t, std::string>>> Store::RunningOwners() {
  std::vector<std::pair<std::int64_t, std::string>> out;
  base::Status s = impl_->Read([&](Connection& c) {
    Stmt q(c, "SELECT id, lease_owner FROM jobs WHERE state = 'running' ORDER BY id");
    while (q.Step()) out.emplace_back(q.Int(0), q.Text(1));
    return q.status();
  });
  if (!s.ok()) return s;
  return out;
}

base::Result<double> Store::TotalStepsPerSecond() {
  double out = 0;
  base::Status s = impl_->Read([&](Connection& c) {
    Stmt q(c, "SELECT TOTAL(steps_per_s) FROM jobs WHERE state = 'running'");
    if (q.Step()) out = q.Real(0);
    return q.status();
  });
  if (!s.ok()) return s;
  return out;
}

base::Status Store::QuickCheck() {
  std::string findings;
  base::Status s = impl_->Read([&](Connection& c) {
    Stmt q(c, "PRAGMA quick_check(5)");
    while (q.Step()) findings += (findings.empty() ? "" : "; ") + q.Text(0);
    return q.status();
  });
  if (!s.ok()) return s;
  if (findings != "ok") {
    return base::Status::Corruption("database " + path_ + " failed its check: " + findings);
  }
  return base::Status::Ok();
}

base::Status Store::ExecForTest(const std::string& sql) {
  std::lock_guard<std::mutex> lock(impl_->writer_mu);
  return impl_->writer->Exec(sql);
}

base::Result<std::string> Store::QueryTextForTest(const std::string& sql) {
  std::lock_guard<std::mutex> lock(impl_->writer_mu);
  sqlite3_stmt* stmt = nullptr;
  int rc = sqlite3_prepare_v2(impl_->writer->db(), sql.c_str(), -1, &stmt, nullptr);
  if (rc != SQLITE_OK) return SqlStatus(rc, sql, impl_->writer->db());
  std::string out;
  while ((rc = sqlite3_step(stmt)) == SQLITE_ROW) {
    if (!out.empty()) out += "\n";
    for (int i = 0; i < sqlite3_column_count(stmt); ++i) {
      if (i) out += "|";
      const unsigned char* t = sqlite3_column_text(stmt, i);
      if (t) out += reinterpret_cast<const char*>(t);
    }
  }
  sqlite3_finalize(stmt);
  if (rc != SQLITE_DONE) return SqlStatus(rc, sql, impl_->writer->db());
  return out;
}

}  // namespace gs::store
