// grainsweep verify [ID] [--db F] [--data D] [--json] [--repair]: every file a done job left
// (result.json, job.h5, manifest, the prepared state and packing) against the SHA-256 and size
// recorded with its result, each manifest against the record, and the stored result against its
// file and schema/result.schema.json. Files are looked for where the job's key puts them and
// opened inside --data without following links (a recorded path that says otherwise is itself
// a problem). One line per problem and a
// summary; exit 0 when all is well, 1 when something is damaged or missing. --repair sets the
// damaged jobs' files aside and puts the jobs back to pending, so that run/serve recompute them.
#include <chrono>
#include <filesystem>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "base/contained_file.h"
#include "base/durable_file.h"
#include "base/sha256.h"
#include "base/text.h"
#include "cli/commands.h"
#include "cli/shared.h"
#include "pool/pool.h"
#include "pool/remote.h"
#include "runner/job_files.h"
#include "runner/result_schema.h"
#include "store/store.h"

namespace gs::cli {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

struct VerifyOptions {
  std::optional<std::int64_t> campaign;
  std::string db = kDefaultDb;
  std::string data = kDefaultData;
  bool as_json = false;
  bool repair = false;
};

struct Problem {
  const store::DoneJob* job = nullptr;
  std::string file;  // the artifact's name, or "database"
  std::string path;
  std::string kind;  // "damaged", "missing", "unreadable", "inconsistent"
  std::string detail;
};

std::string Short(const std::string& hex) {
  return hex.size() > 12 ? hex.substr(0, 12) + "…" : hex;
}

// Every file is opened inside the data directory, where the job's own place is (not where its
// record says, which came from a worker's report), without following links (base/contained_file.h).
constexpr double kReadDeadlineSeconds = 120;

std::string FullPath(const VerifyOptions& o, const std::string& relative) {
  return (fs::path(o.data) / relative).string();
}

// The manifest of a done shear job against its record: intact, naming the job, and listing the
// digests recorded for result.json and job.h5.
std::optional<Problem> CheckManifest(const VerifyOptions& o, const store::DoneJob& d,
                                     const pool::ExpectedFile& where, const std::string& text) {
  auto manifest = ParseManifest(text, where.relative);
  if (!manifest.ok()) {
    return Problem{&d, "manifest", FullPath(o, where.relative), "damaged",
                   manifest.status().message()};
  }
  if (manifest->job_key != d.job.key) {
    return Problem{&d, "manifest", FullPath(o, where.relative), "inconsistent",
                   "names job " + Short(manifest->job_key) + ", not " + Short(d.job.key)};
  }
  for (const store::Artifact& a : d.files) {
    if (a.name == "manifest") continue;
    if (a.bytes < 0 ||
        !ManifestLists(*manifest, a.name, a.sha256, static_cast<std::uint64_t>(a.bytes))) {
      return Problem{&d, "manifest", FullPath(o, where.relative), "inconsistent",
                     "its entry for " + a.name + " differs from the recorded checksum"};
    }
  }
  return std::nullopt;
}

// The problems of one done job's files; `files_checked` counts the files looked at.
std::vector<Problem> CheckJob(const VerifyOptions& o, const store::DoneJob& d, int* files_checked) {
  std::vector<Problem> out;
  auto expected = pool::ExpectedFiles(d.job);
  if (!expected.ok()) {
    out.push_back({&d, "database", o.db, "inconsistent", expected.status().message()});
    return out;
  }
  const auto deadline = std::chrono::steady_clock::now() +
                        std::chrono::seconds(static_cast<int>(kReadDeadlineSeconds));
  bool result_file_ok = false;
  std::string result_text;
  for (const store::Artifact& a : d.files) {
    ++*files_checked;
    const pool::ExpectedFile* where = nullptr;
    for (const pool::ExpectedFile& e : *expected) {
      if (e.name == a.name) where = &e;
    }
    if (where == nullptr) {
      out.push_back({&d, a.name, o.db, "inconsistent",
                     "a " + std::string(store::KindName(d.job.kind)) + " job leaves no " + a.name});
      continue;
    }
    const std::string path = FullPath(o, where->relative);
    if (a.path != where->relative && FullPath(o, a.path) != path) {
      out.push_back({&d, a.name, path, "inconsistent",
                     "recorded at another path than the job's own; checked here"});
    }
    std::string text;
    const bool keep = a.name == "result.json" || a.name == "manifest";
    auto found = DigestContained(a.name, o.data, where->relative, where->max_bytes, deadline,
                                 keep ? &text : nullptr);
    if (!found.ok()) {
      const bool missing = found.status().code() == base::StatusCode::kNotFound;
      out.push_back({&d, a.name, path, missing ? "missing" : "unreadable",
                     missing ? path + " does not exist" : found.status().message()});
      continue;
    }
    if (found->sha256 != a.sha256 || static_cast<std::int64_t>(found->bytes) != a.bytes) {
      out.push_back({&d, a.name, path, "damaged",
                     "sha256 " + Short(found->sha256) + " (" + std::to_string(found->bytes) +
                         " bytes), recorded " + Short(a.sha256) + " (" + std::to_string(a.bytes) +
                         " bytes)"});
      continue;
    }
    if (a.name == "manifest") {
      if (auto p = CheckManifest(o, d, *where, text)) out.push_back(std::move(*p));
    } else if (a.name == "result.json") {
      result_file_ok = true;
      result_text = std::move(text);
    }
  }
  // The stored result is what is served: it must be the file's content, within the schema, and
  // its indexed moduli the JSON's numbers.
  if (d.result_json && result_file_ok) {
    const json file = json::parse(result_text, nullptr, false);
    const json stored = json::parse(*d.result_json, nullptr, false);
    if (!d.result_sha256.empty() && base::Sha256Hex(*d.result_json) != d.result_sha256) {
      out.push_back({&d, "database", o.db, "damaged",
                     "the stored result does not match the digest stored with it"});
    } else if (stored.is_discarded() || file != stored) {
      out.push_back(
          {&d, "database", o.db, "inconsistent", "the stored result differs from result.json"});
    } else if (base::Status valid = CheckResultSchema(stored); !valid.ok()) {
      out.push_back({&d, "database", o.db, "inconsistent",
                     "the stored result is outside its schema: " + valid.message()});
    } else if (auto columns = pool::CheckResult(stored); columns.ok()) {
      const store::ResultColumns& a = *columns;
      const store::ResultColumns& b = d.columns;
      if (a.storage_modulus != b.storage_modulus || a.loss_modulus != b.loss_modulus ||
          a.storage_modulus_err != b.storage_modulus_err ||
          a.loss_modulus_err != b.loss_modulus_err ||
          a.storage_modulus_h1 != b.storage_modulus_h1 || a.loss_modulus_h1 != b.loss_modulus_h1 ||
          a.phi_mean != b.phi_mean || a.z_mean != b.z_mean || a.mu_macro != b.mu_macro ||
          a.coupled_stress_ratio_max != b.coupled_stress_ratio_max) {
        out.push_back({&d, "database", o.db, "inconsistent",
                       "the stored moduli differ from the stored result"});
      }
    }
  }
  return out;
}

// Sets a damaged file aside inside the data directory (the entry itself, never a link's target).
void SetAsideContained(const VerifyOptions& o, const pool::ExpectedFile& e) {
  const std::string stem = e.relative + ".rejected." + base::UtcNow("%Y%m%dT%H%M%SZ");
  std::string target = stem;
  for (int n = 1; base::FileExists(FullPath(o, target)); ++n) {
    target = stem + "." + std::to_string(n);
  }
  (void)base::RenameContained(o.data, e.relative, target);
}

std::string JobLabel(const store::DoneJob& d) {
  return "job " + std::to_string(d.job.id) + " (" + store::KindName(d.job.kind) + " " +
         Short(d.job.key) + ")";
}

int Verify(const VerifyOptions& o) {
  if (!fs::exists(o.db)) {
    std::cerr << "grainsweep verify: no database at " << o.db << "\n";
    return 2;
  }
  auto opened = store::Store::Open(o.db);
  if (!opened.ok()) {
    std::cerr << "grainsweep verify: " << opened.status().message() << "\n";
    return 1;
  }
  store::Store& s = **opened;
  const base::Status db_check = s.QuickCheck();
  auto done = s.DoneJobs(o.campaign);
  if (!done.ok()) {
    std::cerr << "grainsweep verify: " << done.status().message() << "\n";
    return done.status().code() == base::StatusCode::kNotFound ? 2 : 1;
  }
  int files_checked = 0, unchecked = 0;
  std::vector<Problem> problems;
  for (const store::DoneJob& d : *done) {
    if (d.files.empty()) {
      ++unchecked;
      continue;
    }
    for (Problem& p : CheckJob(o, d, &files_checked)) problems.push_back(std::move(p));
  }
  std::vector<std::int64_t> repaired;
  std::vector<std::string> repair_errors;
  if (o.repair) {
    for (std::size_t i = 0; i < problems.size(); ++i) {
      const store::DoneJob& d = *problems[i].job;
      if (!repaired.empty() && repaired.back() == d.job.id) continue;
      bool files_bad = false;
      std::string reason;
      for (const Problem& p : problems) {
        if (p.job != &d) continue;
        files_bad = files_bad || p.file != "database";
        reason += (reason.empty() ? "" : "; ") + p.file + " " + p.kind + ": " + p.detail;
      }
      // Damaged files are set aside; a stored result that disagrees with intact files is only
      // withdrawn, and the next run records it again from those files.
      if (files_bad) {
        auto expected = pool::ExpectedFiles(d.job);
        if (expected.ok()) {
          for (const pool::ExpectedFile& e : *expected) SetAsideContained(o, e);
        }
      }
      base::Status w = s.WithdrawResult(d.job.id, "grainsweep verify --repair: " + reason);
      if (w.ok()) {
        repaired.push_back(d.job.id);
      } else {
        repair_errors.push_back(JobLabel(d) + ": " + w.message());
      }
    }
  }
  std::int64_t damaged = 0, missing = 0;
  for (const Problem& p : problems) (p.kind == "missing" ? missing : damaged) += 1;
  if (o.as_json) {
    json list = json::array();
    for (const Problem& p : problems) {
      list.push_back({{"job_id", p.job->job.id},
                      {"kind", store::KindName(p.job->job.kind)},
                      {"key", p.job->job.key},
                      {"file", p.file},
                      {"path", p.path},
                      {"problem", p.kind},
                      {"detail", p.detail}});
    }
    json out = {{"campaign", o.campaign ? json(*o.campaign) : json(nullptr)},
                {"database", db_check.ok() ? "ok" : db_check.message()},
                {"jobs_checked", done->size()},
                {"files_checked", files_checked},
                {"jobs_without_checksums", unchecked},
                {"problems", list},
                {"repaired", repaired}};
    std::cout << out.dump(2) << "\n";
  } else {
    if (!db_check.ok()) std::cout << db_check.message() << "\n";
    for (const Problem& p : problems) {
      std::cout << JobLabel(*p.job) << ": " << p.file << " " << p.kind << ": " << p.detail << "\n";
    }
    std::cout << "verified " << done->size() << " done jobs, " << files_checked << " files: ";
    if (problems.empty()) {
      std::cout << "all match their recorded checksums";
    } else {
      std::cout << problems.size() << " problems (" << damaged << " damaged or inconsistent, "
                << missing << " missing)";
    }
    if (unchecked > 0) {
      std::cout << "; " << unchecked << " jobs have no recorded checksums (finished before they "
                << "were kept, or by a runner that leaves no files)";
    }
    std::cout << "\n";
    if (!repaired.empty()) {
      std::cout << "requeued " << repaired.size()
                << " jobs (their results withdrawn, damaged files set aside): `grainsweep run` "
                   "or `serve` computes them again\n";
    }
  }
  for (const std::string& e : repair_errors) std::cerr << "grainsweep verify: " << e << "\n";
  return problems.empty() && db_check.ok() ? 0 : 1;
}

}  // namespace

void AddVerifyCommand(CLI::App& app, int& exit_code) {
  auto [cmd, o] = AddCommand<VerifyOptions>(
      app, "verify", "check the files of done jobs against their recorded checksums", exit_code,
      Verify);
  cmd->add_option("ID", o->campaign, "a campaign id (default: every done job)");
  cmd->add_option("--db", o->db, "the SQLite database")->capture_default_str();
  cmd->add_option("--data", o->data, "the data directory")->capture_default_str();
  cmd->add_flag("--json", o->as_json, "JSON output");
  cmd->add_flag("--repair", o->repair,
                "requeue the damaged jobs (results withdrawn, files set aside)");
}

}  // namespace gs::cli
