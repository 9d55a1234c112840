#include "pool/disk_check.h"

#include <chrono>
#include <vector>

#include "base/contained_file.h"
#include "pool/remote.h"
#include "runner/job_files.h"

namespace gs::pool {
namespace {

constexpr double kReadDeadlineSeconds = 60;

bool Exists(const std::string& data_dir, const std::string& relative) {
  return base::ContainedFile::Open(data_dir, relative, ~std::uint64_t{0}).ok();
}

// Whether every file the finished job would have left is there and, for a shear job, vouched
// for by its manifest.
bool FinishedOnDisk(const store::Job& job, const std::string& data_dir) {
  auto expected = ExpectedFiles(job);
  if (!expected.ok()) return false;
  for (const ExpectedFile& e : *expected) {
    if (!Exists(data_dir, e.relative)) return false;
  }
  if (job.kind != store::JobKind::kShear) return true;
  const auto deadline = std::chrono::steady_clock::now() +
                        std::chrono::seconds(static_cast<int>(kReadDeadlineSeconds));
  std::vector<OutputFile> found;
  std::string manifest_text;
  for (const ExpectedFile& e : *expected) {
    auto d = DigestContained(e.name, data_dir, e.relative, e.max_bytes, deadline,
                             e.name == "manifest" ? &manifest_text : nullptr);
    if (!d.ok()) return false;
    found.push_back(std::move(*d));
  }
  auto manifest = ParseManifest(manifest_text, "manifest");
  if (!manifest.ok() || manifest->job_key != job.key) return false;
  for (const OutputFile& f : found) {
    if (f.name != "manifest" && !ManifestLists(*manifest, f.name, f.sha256, f.bytes)) return false;
  }
  return true;
}

}  // namespace

base::Result<std::int64_t> NoteResultsOnDisk(store::Store& store, const std::string& data_dir,
                                             const std::string& by) {
  auto jobs = store.JobsNotDone();
  if (!jobs.ok()) return jobs.status();
  std::int64_t noted = 0;
  for (const store::Job& job : *jobs) {
    if (!FinishedOnDisk(job, data_dir)) continue;
    GS_RETURN_IF_ERROR(store.NoteJob(
        job.id,
        std::string("at start-up: its finished files are on disk and intact, though the "
                    "database records it ") +
            store::StateName(job.state) +
            " (a completion lost to a crash or a damaged database?); its next run records "
            "them without computing it again",
        by));
    ++noted;
  }
  return noted;
}

void NoteLostCheckpoint(store::Store& store, const store::Job& job, const std::string& owner,
                        const std::string& data_dir) {
  if (job.checkpoint.empty()) return;
  const std::string dir = "jobs/" + job.key + "/";
  if (Exists(data_dir, dir + "checkpoint") || Exists(data_dir, dir + "checkpoint.prev")) return;
  if (FinishedOnDisk(job, data_dir)) return;
  (void)store.AddNotice(job.id, owner,
                        "its last checkpoint is gone (" + dir +
                            "checkpoint and checkpoint.prev are both missing, though one was "
                            "recorded): it starts again from its beginning");
}

}  // namespace gs::pool
