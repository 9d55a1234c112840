// Whether a database file can be written, checked before SQLite opens it.
//
// SQLite opens a file it cannot write read-only without saying so, and then every write fails
// ("attempt to write a readonly database"); on a read-only file system it fails with "unable to
// open database file", naming neither the file nor the reason. This check runs first and says
// which: the file system is read-only, the file lacks write permission, or its directory does
// (in WAL mode SQLite creates FILE-wal and FILE-shm beside FILE, and FILE itself if missing).
#pragma once

#include <string>

#include "base/status.h"

namespace gs::store {

// Ok, or an IOError naming `path` (or its directory) and what is missing. Uses the effective
// user's permissions, as open(2) will.
base::Status CheckWritable(const std::string& path);

}  // namespace gs::store
