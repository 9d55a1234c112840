#include "base/contained_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace base {
namespace {

constexpr std::size_t kMaxParts = 8;
constexpr std::size_t kMaxPartBytes = 255;

// Closes a descriptor on every path out of a walk.
struct Fd {
  int fd = -1;
  explicit Fd(int f) : fd(f) {}
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  ~Fd() {
    if (fd >= 0) ::close(fd);
  }
  int Release() {
    const int f = fd;
    fd = -1;
    return f;
  }
};

Status OpenError(std::string_view relative, const std::string& part, int error) {
  const std::string where = std::string(relative);
  switch (error) {
    case ENOENT:
      return Status::NotFound(where + " does not exist");
    case ELOOP:
      return Status::InvalidArgument(where + ": " + part + " is a symbolic link");
    case ENOTDIR:
      return Status::InvalidArgument(where + ": " + part + " is not a directory");
    default:
      return Status::IOError("cannot open " + where + ": " + std::strerror(error));
  }
}

// The directory that holds the last component, opened without following a link below root.
Result<int> OpenParent(const std::string& root, std::string_view relative,
                       const std::vector<std::string>& parts) {
  Fd dir(::open(root.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC));
  if (dir.fd < 0) {
    return Status::IOError("cannot open the directory " + root + ": " + std::strerror(errno));
  }
  for (std::size_t i = 0; i + 1 < parts.size(); ++i) {
    const int next =
        ::openat(dir.fd, parts[i].c_str(), O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
    if (next < 0) {
      int error = errno;
      // With O_DIRECTORY, Linux says ENOTDIR for a link to a directory: say which it is.
      struct stat st {};
      if (error == ENOTDIR && ::fstatat(dir.fd, parts[i].c_str(), &st, AT_SYMLINK_NOFOLLOW) == 0 &&
          S_ISLNK(st.st_mode)) {
        error = ELOOP;
      }
      return OpenError(relative, parts[i], error);
    }
    ::close(dir.Release());
    dir.fd = next;
  }
  return dir.Release();
}

}  // namespace

Result<std::vector<std::string>> ContainedPathParts(std::string_view relative) {
  const std::string shown(relative.substr(0, 300));
  if (relative.empty() || relative.front() == '/') {
    return Status::InvalidArgument("\"" + shown + "\" is not a relative path");
  }
  std::vector<std::string> parts;
  for (;;) {
    const std::size_t slash = relative.find('/');
    const std::string_view part = relative.substr(0, slash);
    if (part.empty() || part == "." || part == ".." || part.size() > kMaxPartBytes ||
        part.find('\0') != std::string_view::npos) {
      return Status::InvalidArgument("\"" + shown + "\" is not a plain path below the directory");
    }
    parts.emplace_back(part);
    if (parts.size() > kMaxParts) {
      return Status::InvalidArgument("\"" + shown + "\" has too many components");
    }
    if (slash == std::string_view::npos) break;
    relative.remove_prefix(slash + 1);
  }
  return parts;
}

Result<ContainedFile> ContainedFile::Open(const std::string& root, std::string_view relative,
                                          std::uint64_t max_bytes) {
  auto parts = ContainedPathParts(relative);
  if (!parts.ok()) return parts.status();
  auto parent = OpenParent(root, relative, *parts);
  if (!parent.ok()) return parent.status();
  Fd dir(*parent);
  // O_NONBLOCK: opening a FIFO without a writer would wait here forever.
  Fd file(::openat(dir.fd, parts->back().c_str(),
                   O_RDONLY | O_NOFOLLOW | O_NONBLOCK | O_NOCTTY | O_CLOEXEC));
  if (file.fd < 0) return OpenError(relative, parts->back(), errno);
  struct stat st {};
  if (::fstat(file.fd, &st) != 0) {
    return Status::IOError("cannot stat " + std::string(relative) + ": " + std::strerror(errno));
  }
  if (!S_ISREG(st.st_mode)) {
    return Status::InvalidArgument(std::string(relative) + " is not a regular file");
  }
  const auto size = static_cast<std::uint64_t>(st.st_size);
  if (size > max_bytes) {
    return Status::InvalidArgument(std::string(relative) + " is larger than " +
                                   std::to_string(max_bytes) + " bytes");
  }
  return ContainedFile(file.Release(), size, std::string(relative));
}

ContainedFile::ContainedFile(ContainedFile&& other) noexcept
    : fd_(other.fd_), size_(other.size_), relative_(std::move(other.relative_)) {
  other.fd_ = -1;
}

ContainedFile& ContainedFile::operator=(ContainedFile&& other) noexcept {
  if (this != &other) {
    if (fd_ >= 0) ::close(fd_);
    fd_ = other.fd_;
    size_ = other.size_;
    relative_ = std::move(other.relative_);
    other.fd_ = -1;
  }
  return *this;
}

ContainedFile::~ContainedFile() {
  if (fd_ >= 0) ::close(fd_);
}

Status ContainedFile::ReadInto(char* buf, std::size_t cap, std::size_t* n) {
  for (;;) {
    const ssize_t got = ::read(fd_, buf, cap);
    if (got >= 0) {
      *n = static_cast<std::size_t>(got);
      return Status::Ok();
    }
    if (errno != EINTR) {
      return Status::IOError("cannot read " + relative_ + ": " + std::strerror(errno));
    }
  }
}

Result<std::string> ContainedFile::ReadText(std::chrono::steady_clock::time_point deadline) {
  std::string out;
  out.reserve(static_cast<std::size_t>(size_));
  GS_RETURN_IF_ERROR(ReadAll(deadline, [&out](const char* d, std::size_t n) { out.append(d, n); }));
  return out;
}

Status RenameContained(const std::string& root, std::string_view relative,
                       std::string_view relative_to) {
  auto from = ContainedPathParts(relative);
  if (!from.ok()) return from.status();
  auto to = ContainedPathParts(relative_to);
  if (!to.ok()) return to.status();
  auto from_dir = OpenParent(root, relative, *from);
  if (!from_dir.ok()) return from_dir.status();
  Fd a(*from_dir);
  auto to_dir = OpenParent(root, relative_to, *to);
  if (!to_dir.ok()) return to_dir.status();
  Fd b(*to_dir);
  if (::renameat(a.fd, from->back().c_str(), b.fd, to->back().c_str()) != 0) {
    return Status::IOError("cannot rename " + std::string(relative) + ": " + std::strerror(errno));
  }
  return Status::Ok();
}

}  // namespace base
