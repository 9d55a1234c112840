#include "base/durable_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdint>
#include <cstring>
#include <filesystem>

#include "base/crc32.h"

namespace base {
namespace {

Status Errno(const std::string& what, const std::string& path) {
  const int e = errno;
  const std::string msg = what + " " + path + ": " + std::strerror(e);
  return e == ENOSPC ? Status::ResourceExhausted(msg) : Status::IOError(msg);
}

Status FsyncDirectoryOf(const std::string& path) {
  const std::string dir = std::filesystem::path(path).parent_path().string();
  const int dfd = ::open(dir.empty() ? "." : dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd < 0) return Errno("cannot open directory of", path);
  const int rc = ::fsync(dfd);
  ::close(dfd);
  if (rc != 0) return Errno("cannot fsync directory of", path);
  return Status::Ok();
}

}  // namespace

bool FileExists(const std::string& path) {
  struct stat st;
  return ::stat(path.c_str(), &st) == 0;
}

Status MakeDirectories(const std::string& path) {
  std::error_code ec;
  std::filesystem::create_directories(path, ec);
  if (ec) return Status::IOError("cannot create directory " + path + ": " + ec.message());
  return Status::Ok();
}

std::string UniqueTempPath(const std::string& path) {
  static std::atomic<std::uint64_t> counter{0};
  return path + ".tmp." + std::to_string(::getpid()) + "." + std::to_string(++counter);
}

Status RenameDurably(const std::string& from, const std::string& to) {
  const int fd = ::open(from.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return Errno("cannot open", from);
  const int rc = ::fsync(fd);
  ::close(fd);
  if (rc != 0) return Errno("cannot fsync", from);
  if (::rename(from.c_str(), to.c_str()) != 0) return Errno("cannot rename onto", to);
  return FsyncDirectoryOf(to);
}

Status WriteFileAtomically(const std::string& path, std::string_view contents) {
  const std::string tmp = UniqueTempPath(path);
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) return Errno("cannot create", tmp);
  std::size_t off = 0;
  while (off < contents.size()) {
    const ssize_t n = ::write(fd, contents.data() + off, contents.size() - off);
    if (n < 0) {
      if (errno == EINTR) continue;
      Status s = Errno("cannot write", tmp);
      ::close(fd);
      ::unlink(tmp.c_str());
      return s;
    }
    off += static_cast<std::size_t>(n);
  }
  if (::fsync(fd) != 0) {
    Status s = Errno("cannot fsync", tmp);
    ::close(fd);
    ::unlink(tmp.c_str());
    return s;
  }
  ::close(fd);
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    Status s = Errno("cannot rename onto", path);
    ::unlink(tmp.c_str());
    return s;
  }
  return FsyncDirectoryOf(path);
}

Result<std::string> ReadWholeFile(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    if (errno == ENOENT) return Status::NotFound(path + " does not exist");
    return Errno("cannot open", path);
  }
  std::string out;
  char buf[1 << 16];
  for (;;) {
    const ssize_t n = ::read(fd, buf, sizeof buf);
    if (n < 0) {
      if (errno == EINTR) continue;
      Status s = Errno("cannot read", path);
      ::close(fd);
      return s;
    }
    if (n == 0) break;
    out.append(buf, static_cast<std::size_t>(n));
  }
  ::close(fd);
  return out;
}

Status WriteFramedFile(const std::string& path, std::string_view magic8, std::string_view payload) {
  std::string framed(magic8.substr(0, 8));
  const std::uint64_t len = payload.size();
  framed.append(reinterpret_cast<const char*>(&len), sizeof len);
  framed.append(payload);
  const std::uint32_t crc = Crc32(payload);
  framed.append(reinterpret_cast<const char*>(&crc), sizeof crc);
  return WriteFileAtomically(path, framed);
}

Result<std::string> ReadFramedFile(const std::string& path, std::string_view magic8) {
  auto raw = ReadWholeFile(path);
  if (!raw.ok()) return raw.status();
  return UnframeBytes(*raw, magic8, path);
}

Result<std::string> UnframeBytes(std::string_view s, std::string_view magic8,
                                 const std::string& what) {
  if (s.size() < 8 + 8 + 4 || s.substr(0, 8) != magic8.substr(0, 8)) {
    return Status::Corruption(what + ": not a " + std::string(magic8) + " file or truncated");
  }
  std::uint64_t len = 0;
  std::memcpy(&len, s.data() + 8, sizeof len);
  if (len != s.size() - 20) return Status::Corruption(what + ": truncated (length mismatch)");
  std::uint32_t crc = 0;
  std::memcpy(&crc, s.data() + s.size() - 4, sizeof crc);
  std::string payload(s.substr(16, len));
  if (Crc32(payload) != crc) return Status::Corruption(what + ": checksum mismatch");
  return payload;
}

}  // namespace base
