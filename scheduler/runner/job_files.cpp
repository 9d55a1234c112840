#include "runner/job_files.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <ctime>
#include <nlohmann/json.hpp>

#include "base/contained_file.h"
#include "base/durable_file.h"
#include "base/sha256.h"
#include "base/text.h"

namespace gs {
namespace {

constexpr char kManifestMagic[8] = {'G', 'S', 'M', 'A', 'N', 'I', '0', '1'};

}  // namespace

base::Result<OutputFile> DigestFile(const std::string& name, const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    if (errno == ENOENT) return base::Status::NotFound(path + " does not exist");
    return base::Status::IOError("cannot open " + path + ": " + std::strerror(errno));
  }
  base::Sha256 hash;
  OutputFile out{name, path, "", 0};
  std::string buf(1 << 20, '\0');
  for (;;) {
    const ssize_t n = ::read(fd, buf.data(), buf.size());
    if (n < 0) {
      if (errno == EINTR) continue;
      const int e = errno;
      ::close(fd);
      return base::Status::IOError("cannot read " + path + ": " + std::strerror(e));
    }
    if (n == 0) break;
    hash.Update(buf.data(), static_cast<std::size_t>(n));
    out.bytes += static_cast<std::uint64_t>(n);
  }
  ::close(fd);
  out.sha256 = hash.HexDigest();
  return out;
}

base::Result<OutputFile> DigestContained(const std::string& name, const std::string& data_dir,
                                         const std::string& relative, std::uint64_t max_bytes,
                                         std::chrono::steady_clock::time_point deadline,
                                         std::string* text) {
  auto file = base::ContainedFile::Open(data_dir, relative, max_bytes);
  if (!file.ok()) return file.status();
  base::Sha256 hash;
  if (text != nullptr) text->clear();
  GS_RETURN_IF_ERROR(file->ReadAll(deadline, [&](const char* data, std::size_t n) {
    hash.Update(data, n);
    if (text != nullptr) text->append(data, n);
  }));
  return OutputFile{name, relative, hash.HexDigest(), file->size()};
}

base::Status WriteManifest(const std::string& path, const Manifest& m) {
  nlohmann::json files = nlohmann::json::array();
  for (const OutputFile& f : m.files) {
    files.push_back({{"name", f.name}, {"sha256", f.sha256}, {"bytes", f.bytes}});
  }
  const nlohmann::json doc = {
      {"job_key", m.job_key}, {"engine_version", m.engine_version}, {"files", files}};
  return base::WriteFramedFile(path, std::string_view(kManifestMagic, 8), doc.dump());
}

namespace {

base::Result<Manifest> ParseManifestPayload(const std::string& payload, const std::string& path) {
  const nlohmann::json doc = nlohmann::json::parse(payload, nullptr, false);
  if (!doc.is_object() || !doc.contains("job_key") || !doc["job_key"].is_string() ||
      !doc.contains("files") || !doc["files"].is_array()) {
    return base::Status::Corruption(path + ": not a manifest");
  }
  Manifest m;
  m.job_key = doc["job_key"].get<std::string>();
  m.engine_version = doc.value("engine_version", "");
  for (const auto& f : doc["files"]) {
    if (!f.is_object() || !f.contains("name") || !f.contains("sha256") || !f.contains("bytes") ||
        !f["name"].is_string() || !f["sha256"].is_string() || !f["bytes"].is_number_unsigned()) {
      return base::Status::Corruption(path + ": a file entry lacks name, sha256 or bytes");
    }
    m.files.push_back({f["name"].get<std::string>(), "", f["sha256"].get<std::string>(),
                       f["bytes"].get<std::uint64_t>()});
  }
  return m;
}

}  // namespace

base::Result<Manifest> ReadManifest(const std::string& path) {
  auto raw = base::ReadFramedFile(path, std::string_view(kManifestMagic, 8));
  if (!raw.ok()) return raw.status();
  return ParseManifestPayload(*raw, path);
}

const OutputFile* FindInManifest(const Manifest& manifest, std::string_view name) {
  for (const OutputFile& f : manifest.files) {
    if (f.name == name) return &f;
  }
  return nullptr;
}

bool ManifestLists(const Manifest& manifest, std::string_view name, const std::string& sha256,
                   std::uint64_t bytes) {
  const OutputFile* f = FindInManifest(manifest, name);
  return f != nullptr && f->sha256 == sha256 && f->bytes == bytes;
}

base::Result<Manifest> ParseManifest(std::string_view bytes, const std::string& path) {
  auto raw = base::UnframeBytes(bytes, std::string_view(kManifestMagic, 8), path);
  if (!raw.ok()) return raw.status();
  return ParseManifestPayload(*raw, path);
}

base::Result<std::string> SetAside(const std::string& path) {
  if (!base::FileExists(path)) return std::string();
  const std::string stem = path + ".rejected." + base::UtcNow("%Y%m%dT%H%M%SZ");
  std::string target = stem;
  for (int n = 1; base::FileExists(target); ++n) target = stem + "." + std::to_string(n);
  if (::rename(path.c_str(), target.c_str()) != 0) {
    return base::Status::IOError("cannot set aside " + path + ": " + std::strerror(errno));
  }
  return target;
}

}  // namespace gs
