#include "cli/shared.h"

#include <filesystem>
#include <iostream>

#include "api/server.h"

namespace gs::cli {

void AddTargetOptionsTo(CLI::App* cmd, Target& t) {
  auto* server =
      cmd->add_option("--server", t.server, "URL of a grainsweep serve (http://host:port)");
  auto* db = cmd->add_option("--db", t.db, "the SQLite database (when no --server)")
                 ->capture_default_str();
  server->excludes(db);
  cmd->add_option("--token-file", t.token_file, "file holding the server's bearer token");
}

base::Result<std::unique_ptr<store::Store>> OpenExistingStore(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) {
    return base::Status::NotFound("no database at " + path +
                                  " (run, serve or submit create one; --db names another)");
  }
  return store::Store::Open(path);
}

base::Result<std::unique_ptr<api::ApiClient>> ClientOf(const Target& t) {
  if (t.server.rfind("http://", 0) != 0 && t.server.rfind("https://", 0) != 0) {
    return base::Status::InvalidArgument("--server " + t.server +
                                         ": the URL needs its scheme, e.g. http://" + t.server);
  }
  std::string token;
  if (!t.token_file.empty()) {
    auto read = api::ReadTokenFile(t.token_file);
    if (!read.ok()) return read.status();
    token = *read;
  }
  return std::make_unique<api::ApiClient>(t.server, token);
}

int ExitStatusOf(const base::Status& s) {
  if (s.ok()) return 0;
  if (s.code() == base::StatusCode::kInvalidArgument || s.code() == base::StatusCode::kNotFound) {
    return 2;
  }
  return 1;
}

int ExitStatusOfHttp(int status) {
  if (status >= 200 && status < 300) return 0;
  if (status == 400 || status == 404 || status == 413 || status == 422) return 2;
  return 1;
}

int Report(const std::string& cmd, const base::Status& s) {
  std::cerr << "grainsweep " << cmd << ": " << s.message() << "\n";
  return ExitStatusOf(s);
}

}  // namespace gs::cli
