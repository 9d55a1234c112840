// What the rooms of the store share (private to scheduler/store/): the connection with its
// statement cache, the one statement wrapper, the one read and the one write path, and the row
// readers and SQL helpers that more than one room uses. See store.h for which room holds what.
#pragma once

#include <sqlite3.h>

#include <cmath>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <type_traits>
#include <unordered_map>
#include <utility>
#include <vector>

#include "base/status.h"
#include "base/thread_annotations.h"
#include "store/store.h"

namespace gs::store {

// A SQLite result code as a Status: full or busy is kResourceExhausted, a constraint
// kFailedPrecondition, a damaged file kCorruption, anything else kIOError.
base::Status SqlStatus(int rc, const std::string& what, sqlite3* db);
// True for SqlStatus's answer to SQLITE_FULL (busy is kResourceExhausted too, but not full).
bool IsFull(const base::Status& status);

// One SQLite connection and its prepared statements. Used by one thread at a time: the writer
// under Impl::writer_mu, a reader while taken out of the pool.
class Store::Connection {
 public:
  explicit Connection(sqlite3* db) : db_(db) {}
  ~Connection();
  Connection(const Connection&) = delete;
  Connection& operator=(const Connection&) = delete;
  sqlite3* db() const { return db_; }

  base::Status Exec(const std::string& sql);
  // `sql` must outlive the connection (a literal or a static string): statements are cached
  // by its address.
  sqlite3_stmt* Prepare(const char* sql, base::Status& status);

 private:
  sqlite3* db_;
  std::unordered_map<const char*, sqlite3_stmt*> cache_;
};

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
  // NULL for nullptr or "" (optional text columns).
  Stmt& BindOrNull(const char* v) { return v && *v ? Bind(v) : Null(); }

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
  // Every row read by `read` (a function of const Stmt&), or the first error.
  template <class Read>
  auto Rows(Read&& read) -> base::Result<std::vector<std::invoke_result_t<Read&, const Stmt&>>> {
    std::vector<std::invoke_result_t<Read&, const Stmt&>> out;
    while (Step()) out.push_back(read(*this));
    if (!status_.ok()) return status_;
    return out;
  }
  // Column 0 of the first row, or `otherwise` when there is none.
  base::Result<std::int64_t> IntOr(std::int64_t otherwise) {
    std::int64_t v = Step() ? Int(0) : otherwise;
    if (!status_.ok()) return status_;
    return v;
  }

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

inline const base::Status& StatusOf(const base::Status& s) {
  return s;
}
template <class T>
const base::Status& StatusOf(const base::Result<T>& r) {
  return r.status();
}

// The writer and the reader pool, and the one read and the one write path every method takes.
// A body is a function of Connection& returning base::Status or base::Result<T>; Read and
// Write return what it returns, or the error of the transaction around it.
struct Store::Impl {
  base::Mutex writer_mu;
  std::unique_ptr<Connection> writer GS_GUARDED_BY(writer_mu);
  base::Mutex readers_mu;
  std::vector<std::unique_ptr<Connection>> idle_readers GS_GUARDED_BY(readers_mu);
  std::string path;  // path and options: set before the store is shared, read-only after
  StoreOptions options;
  // Apart from writer_mu, so that LastWrite() never waits for a long transaction.
  mutable base::Mutex write_health_mu;
  WriteHealth write_health GS_GUARDED_BY(write_health_mu);
  // PRAGMA page_count after the last full write while write_health.full, else -1.
  std::int64_t pages_when_full GS_GUARDED_BY(writer_mu) = -1;

  static base::Result<std::unique_ptr<Connection>> OpenConnection(const std::string& path,
                                                                  const StoreOptions& options,
                                                                  bool writer);

  // `body` in one BEGIN IMMEDIATE transaction on the writer: committed when it succeeds,
  // rolled back otherwise.
  template <class Body>
  auto Write(Body&& body) -> std::invoke_result_t<Body&, Connection&> {
    base::MutexLock lock(writer_mu);
    Connection& c = *writer;
    GS_RETURN_IF_ERROR(c.Exec("BEGIN IMMEDIATE"));
    auto out = body(c);
    base::Status s = StatusOf(out);
    if (s.ok()) s = c.Exec("COMMIT");
    if (!s.ok() && !sqlite3_get_autocommit(c.db())) (void)c.Exec("ROLLBACK");
    NoteWrite(c, s);
    if (s.ok()) return out;
    return s;
  }
  // Write's outcome into write_health (WriteHealth), on the writer after the transaction.
  void NoteWrite(Connection& c, const base::Status& s) GS_REQUIRES(writer_mu);

  // `body` on the writer outside any transaction (the schema version; the test hooks).
  template <class Body>
  auto OnWriter(Body&& body) -> std::invoke_result_t<Body&, Connection&> {
    base::MutexLock lock(writer_mu);
    return body(*writer);
  }

  // `body` in one read transaction on a pooled reader: every query it makes sees the same
  // snapshot, and none waits for the writer (WAL).
  template <class Body>
  auto Read(Body&& body) -> std::invoke_result_t<Body&, Connection&> {
    auto taken = TakeReader();
    if (!taken.ok()) return taken.status();
    std::unique_ptr<Connection> c = std::move(taken).value();
    base::Status s = c->Exec("BEGIN");
    if (!s.ok()) {
      GiveBackReader(std::move(c));
      return s;
    }
    auto out = body(*c);
    s = EndRead(*c);
    GiveBackReader(std::move(c));
    if (!StatusOf(out).ok() || s.ok()) return out;
    return s;
  }

 private:
  base::Result<std::unique_ptr<Connection>> TakeReader();
  void GiveBackReader(std::unique_ptr<Connection> c);
  static base::Status EndRead(Connection& c);
};

// ---- rows shared by the rooms (rows.cpp) ----

// The columns ReadJob reads, for SELECTs over `jobs j`.
extern const char* const kJobColumns;
Job ReadJob(const Stmt& s);
// SQL with the job columns spliced in, built once per call site (a static).
struct JobSql {
  std::string text;
  JobSql(const char* before, const char* after) : text(std::string(before) + kJobColumns + after) {}
  const char* c_str() const { return text.c_str(); }
};

// The ResultColumns in columns first .. first + 9 (as ResultColumnsSql lists them).
ResultColumns ReadResultColumns(const Stmt& s, int first);

void AddToCounts(JobCounts& counts, std::string_view state, std::int64_t n);

// ---- shared steps of the rooms ----

// campaigns.cpp: the campaign, or kNotFound.
base::Result<Campaign> LoadCampaign(Store::Connection& c, std::int64_t id);
// The rows `read` reads from `sql` with ?1 bound to the campaign; kNotFound when there is no
// campaign `campaign_id`.
template <class Read>
auto CampaignRows(Store::Connection& c, std::int64_t campaign_id, const char* sql, Read&& read)
    -> decltype(std::declval<Stmt&>().Rows(read)) {
  GS_RETURN_IF_ERROR(LoadCampaign(c, campaign_id).status());
  Stmt q(c, sql);
  return q.Bind(campaign_id).Rows(read);
}
// campaigns.cpp: SELECT COUNT(*) of the campaign's links.
base::Result<std::int64_t> CountLinks(Store::Connection& c, std::int64_t campaign_id);

// events.cpp: appends one event (`from` nullptr and `owner` "" are stored as NULL).
base::Status AddEvent(Store::Connection& c, double at, std::optional<std::int64_t> job_id,
                      std::optional<std::int64_t> campaign_id, const char* from, const char* to,
                      const std::string& reason, const std::string& owner = {});

// results.cpp: records the result of shear job `id` (replacing one recorded before).
base::Status WriteResult(Store::Connection& c, double now, std::int64_t id,
                         const std::string& result_json, const ResultColumns& r);
// results.cpp: the files of job `id` become `files`.
base::Status ReplaceArtifacts(Store::Connection& c, double now, std::int64_t id,
                              const std::vector<Artifact>& files);
// results.cpp: drops the result and files of job `id`.
base::Status DropResult(Store::Connection& c, std::int64_t id);

// fits.cpp: stores the fit of one group (replacing the one stored before), with its event.
base::Status WriteFit(Store::Connection& c, double now, const FitRow& fit);
// fits.cpp: drops the stored fit of one group of the campaign.
base::Status DropFit(Store::Connection& c, std::int64_t campaign_id, const std::string& group_key);

}  // namespace gs::store
