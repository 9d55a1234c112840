#include "store/migrations.h"

#include <algorithm>
#include <cstdlib>

namespace gs::store {
namespace {

base::Status Exec(sqlite3* db, const std::string& sql, const std::string& what) {
  char* err = nullptr;
  int rc = sqlite3_exec(db, sql.c_str(), nullptr, nullptr, &err);
  if (rc == SQLITE_OK) return base::Status::Ok();
  std::string message = what + ": " + (err ? err : sqlite3_errstr(rc));
  sqlite3_free(err);
  if ((rc & 0xff) == SQLITE_FULL) return base::Status::ResourceExhausted(message);
  return base::Status::IOError(message);
}

std::vector<Migration> LoadMigrations() {
  std::vector<Migration> out;
  for (const base::EmbeddedFile& file : kMigrationFiles) {
    Migration m;
    m.name = file.name;
    m.version = std::atoi(m.name.c_str());
    m.sql = file.text;
    out.push_back(std::move(m));
  }
  std::sort(out.begin(), out.end(),
            [](const Migration& a, const Migration& b) { return a.version < b.version; });
  return out;
}

}  // namespace

const std::vector<Migration>& Migrations() {
  static const std::vector<Migration> migrations = LoadMigrations();
  return migrations;
}

int LatestSchemaVersion() {
  return Migrations().empty() ? 0 : Migrations().back().version;
}

base::Result<int> SchemaVersion(sqlite3* db) {
  sqlite3_stmt* stmt = nullptr;
  int rc = sqlite3_prepare_v2(db, "PRAGMA user_version", -1, &stmt, nullptr);
  if (rc != SQLITE_OK)
    return base::Status::IOError(std::string("user_version: ") + sqlite3_errmsg(db));
  int version = 0;
  rc = sqlite3_step(stmt);
  if (rc == SQLITE_ROW) version = sqlite3_column_int(stmt, 0);
  sqlite3_finalize(stmt);
  if (rc != SQLITE_ROW) {
    return base::Status::IOError(std::string("user_version: ") + sqlite3_errstr(rc));
  }
  return version;
}

base::Status ApplyMigrations(sqlite3* db) {
  const auto& migrations = Migrations();
  for (std::size_t i = 0; i < migrations.size(); ++i) {
    if (migrations[i].version != static_cast<int>(i) + 1) {
      return base::Status::Internal("embedded migrations are not numbered 1..n: " +
                                    migrations[i].name);
    }
  }
  const int latest = LatestSchemaVersion();
  // Up to date already (the common case): no write lock needed.
  auto before = SchemaVersion(db);
  if (before.ok() && *before == latest) return base::Status::Ok();
  for (const Migration& m : migrations) {
    // Re-read the version inside the write transaction: another process may have migrated.
    GS_RETURN_IF_ERROR(Exec(db, "BEGIN IMMEDIATE", "begin migration " + m.name));
    auto current = SchemaVersion(db);
    if (!current.ok()) {
      (void)Exec(db, "ROLLBACK", "rollback");
      return current.status();
    }
    if (*current > latest) {
      (void)Exec(db, "ROLLBACK", "rollback");
      return base::Status::FailedPrecondition(
          "database schema version " + std::to_string(*current) + " is newer than this binary's (" +
          std::to_string(latest) + "); use a newer grainsweep");
    }
    if (*current >= m.version) {
      GS_RETURN_IF_ERROR(Exec(db, "ROLLBACK", "rollback"));
      continue;
    }
    base::Status s = Exec(db, m.sql, "migration " + m.name);
    if (s.ok()) {
      s = Exec(db, "PRAGMA user_version = " + std::to_string(m.version), "set user_version");
    }
    if (s.ok()) s = Exec(db, "COMMIT", "commit migration " + m.name);
    if (!s.ok()) {
      (void)Exec(db, "ROLLBACK", "rollback");
      return s;
    }
  }
  return base::Status::Ok();
}

}  // namespace gs::store
