// Schema migrations: the numbered files schema/NNNN_*.sql, embedded at build time.
//
// A database records the last migration applied in PRAGMA user_version. ApplyMigrations runs
// every newer migration, each in its own BEGIN IMMEDIATE transaction that also sets
// user_version, so a crash leaves the database at one version or the next, never between.
// A database newer than this binary is refused.
#pragma once

#include <sqlite3.h>

#include <string>
#include <vector>

#include "base/embedded_file.h"
#include "base/status.h"

namespace gs::store {

extern const base::EmbeddedFiles kMigrationFiles;

struct Migration {
  int version;       // NNNN from the file name
  std::string name;  // the file name
  std::string sql;
};

// The embedded migrations in version order (1, 2, ... without gaps).
const std::vector<Migration>& Migrations();
int LatestSchemaVersion();

// Brings the database up to LatestSchemaVersion(). Idempotent.
base::Status ApplyMigrations(sqlite3* db);

// PRAGMA user_version.
base::Result<int> SchemaVersion(sqlite3* db);

}  // namespace gs::store
