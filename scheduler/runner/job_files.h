// What a job leaves on disk and when it may be trusted.
//
// A finished job's folder holds result.json, job.h5 and, written last, `manifest`: a framed
// file (magic GSMANI01, CRC-32) naming the job key, the engine version and the SHA-256 and
// size of result.json and job.h5. A finished result is reused only when the manifest is intact,
// names this job, and both files still have the recorded digests; anything else is set aside
// (renamed <name>.rejected.<UTC time>, never deleted) and the job is computed again.
//
// Digests are lowercase hex SHA-256 of the file's bytes.
#pragma once

#include <chrono>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "base/status.h"

namespace gs {

// A file a job left, with its digest. `name` is the file's role: "result.json", "job.h5",
// "manifest", "prepared.state", "prepared.h5".
struct OutputFile {
  std::string name;
  std::string path;
  std::string sha256;
  std::uint64_t bytes = 0;
};

// SHA-256 and size of the file at `path`; kNotFound when it is absent.
base::Result<OutputFile> DigestFile(const std::string& name, const std::string& path);

// The same for data_dir/relative, opened as base::ContainedFile does (inside data_dir, no link
// followed, a regular file of at most max_bytes, read by `deadline`); `text`, when given, gets
// the bytes hashed, so that what is parsed is what was hashed. out.path is `relative`.
base::Result<OutputFile> DigestContained(const std::string& name, const std::string& data_dir,
                                         const std::string& relative, std::uint64_t max_bytes,
                                         std::chrono::steady_clock::time_point deadline,
                                         std::string* text = nullptr);

struct Manifest {
  std::string job_key;
  std::string engine_version;
  std::vector<OutputFile> files;  // name, sha256, bytes (path left empty)
};

base::Status WriteManifest(const std::string& path, const Manifest& manifest);
// kNotFound when absent; kCorruption when damaged or not a manifest.
base::Result<Manifest> ReadManifest(const std::string& path);
// The manifest's entry for `name`, or null when it lists none.
const OutputFile* FindInManifest(const Manifest& manifest, std::string_view name);
// Whether the manifest lists `name` with exactly this digest and size.
bool ManifestLists(const Manifest& manifest, std::string_view name, const std::string& sha256,
                   std::uint64_t bytes);
// The same from the file's bytes, read by other means (DigestContained); `path` names it.
base::Result<Manifest> ParseManifest(std::string_view bytes, const std::string& path);

// Renames `path` to <path>.rejected.<UTC time>[.n] so that it is kept for inspection but never
// read again. Returns the new path ("" when there was nothing to move).
base::Result<std::string> SetAside(const std::string& path);

}  // namespace gs
