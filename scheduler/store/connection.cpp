// Connection and statements: opening connections, the statement cache, the reader pool and
// the transactions around every read and write (Store::Impl); the store's own lifetime and
// whole-file checks.
#include <algorithm>
#include <chrono>
#include <mutex>

#include "store/migrations.h"
#include "store/store.h"
#include "store/store_internal.h"

namespace gs::store {

namespace {
constexpr const char* kFullMessage = "database or disk is full";
}  // namespace

bool IsFull(const base::Status& status) {
  return status.code() == base::StatusCode::kResourceExhausted &&
         status.message().find(kFullMessage) != std::string::npos;
}

base::Status SqlStatus(int rc, const std::string& what, sqlite3* db) {
  std::string message = what + ": " + (db ? sqlite3_errmsg(db) : sqlite3_errstr(rc));
  switch (rc & 0xff) {
    case SQLITE_FULL:
      return base::Status::ResourceExhausted(kFullMessage + (" (" + message + ")"));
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

// ---------------------------------------------------------------------------------------------
// Connection

Store::Connection::~Connection() {
  for (auto& [sql, stmt] : cache_) sqlite3_finalize(stmt);
  sqlite3_close_v2(db_);
}

base::Status Store::Connection::Exec(const std::string& sql) {
  char* err = nullptr;
  int rc = sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, &err);
  sqlite3_free(err);
  if (rc != SQLITE_OK) return SqlStatus(rc, sql.substr(0, 60), db_);
  return base::Status::Ok();
}

sqlite3_stmt* Store::Connection::Prepare(const char* sql, base::Status& status) {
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

// ---------------------------------------------------------------------------------------------
// Impl: the writer and the reader pool

namespace {

base::Status ConfigureConnection(Store::Connection& c, bool writer) {
  GS_RETURN_IF_ERROR(c.Exec("PRAGMA foreign_keys = ON"));
  // Page caches large enough for a 100 000-job campaign's indexes (sizes in KiB).
  GS_RETURN_IF_ERROR(c.Exec(writer ? "PRAGMA cache_size = -131072" : "PRAGMA cache_size = -8192"));
  if (!writer) return c.Exec("PRAGMA query_only = ON");
  // WAL: readers run beside the one writer. FULL: a commit is on disk when it returns.
  GS_RETURN_IF_ERROR(c.Exec("PRAGMA journal_mode = WAL"));
  return c.Exec("PRAGMA synchronous = FULL");
}

double WallClock() {
  using namespace std::chrono;
  return duration<double>(system_clock::now().time_since_epoch()).count();
}

}  // namespace

base::Result<std::unique_ptr<Store::Connection>> Store::Impl::OpenConnection(
    const std::string& path, const StoreOptions& options, bool writer) {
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
  GS_RETURN_IF_ERROR(ConfigureConnection(*c, writer));
  return c;
}

base::Result<std::unique_ptr<Store::Connection>> Store::Impl::TakeReader() {
  {
    base::MutexLock lock(readers_mu);
    if (!idle_readers.empty()) {
      std::unique_ptr<Connection> c = std::move(idle_readers.back());
      idle_readers.pop_back();
      return c;
    }
  }
  return OpenConnection(path, options, false);
}

void Store::Impl::GiveBackReader(std::unique_ptr<Connection> c) {
  base::MutexLock lock(readers_mu);
  if (static_cast<int>(idle_readers.size()) < options.read_connections) {
    idle_readers.push_back(std::move(c));
  }
}

void Store::Impl::NoteWrite(Connection& c, const base::Status& s) {
  const bool full = IsFull(s);
  if (!full && !(s.ok() && pages_when_full >= 0)) return;  // the common case: nothing to note
  std::int64_t pages = -1;
  {
    Stmt q(c, "PRAGMA page_count");
    if (q.Step()) pages = q.Int(0);
  }
  if (s.ok() && pages <= pages_when_full) return;  // no page added: no sign of room yet
  base::MutexLock lock(write_health_mu);
  WriteHealth& h = write_health;
  if (s.ok()) {
    h.full = false;
    pages_when_full = -1;
    return;
  }
  const double now = options.clock();
  if (!h.full) h.full_since = now;
  h.full = true;
  h.last_full_at = now;
  h.last_error = s.message();
  ++h.full_failures;
  pages_when_full = std::max<std::int64_t>(pages, 0);
}

base::Status Store::Impl::EndRead(Connection& c) {
  if (sqlite3_get_autocommit(c.db())) return base::Status::Ok();
  return c.Exec("COMMIT");
}

// ---------------------------------------------------------------------------------------------
// Store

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
  {
    Store::Impl& impl = *store->impl_;
    base::MutexLock lock(impl.writer_mu);
    impl.writer = std::move(writer).value();
    GS_RETURN_IF_ERROR(ApplyMigrations(impl.writer->db()));
  }
  return store;
}

base::Result<int> Store::SchemaVersion() {
  return impl_->OnWriter([](Connection& c) { return gs::store::SchemaVersion(c.db()); });
}

WriteHealth Store::LastWrite() const {
  base::MutexLock lock(impl_->write_health_mu);
  return impl_->write_health;
}

base::Status Store::QuickCheck() {
  auto findings = impl_->Read([&](Connection& c) -> base::Result<std::string> {
    std::string out;
    Stmt q(c, "PRAGMA quick_check(5)");
    while (q.Step()) out += (out.empty() ? "" : "; ") + q.Text(0);
    GS_RETURN_IF_ERROR(q.status());
    return out;
  });
  if (!findings.ok()) return findings.status();
  if (*findings != "ok") {
    return base::Status::Corruption("database " + path_ + " failed its check: " + *findings);
  }
  return base::Status::Ok();
}

base::Status Store::ExecForTest(const std::string& sql) {
  return impl_->OnWriter([&](Connection& c) { return c.Exec(sql); });
}

base::Result<std::string> Store::QueryTextForTest(const std::string& sql) {
  return impl_->OnWriter([&](Connection& c) -> base::Result<std::string> {
    sqlite3_stmt* stmt = nullptr;
    int rc = sqlite3_prepare_v2(c.db(), sql.c_str(), -1, &stmt, nullptr);
    if (rc != SQLITE_OK) return SqlStatus(rc, sql, c.db());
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
    if (rc != SQLITE_DONE) return SqlStatus(rc, sql, c.db());
    return out;
  });
}

}  // namespace gs::store
