// Files opened inside a directory that a caller trusts, by a relative path that it does not:
// a worker's report, a path recorded in the job store. Nothing here opens, renames or reads a
// file outside `root`, whatever the path or the links under root say.
//
// The path is walked one component at a time from root with O_NOFOLLOW (a symbolic link
// anywhere on it is refused, not followed), "..", "." and empty components are refused, and
// the last component is opened with O_NONBLOCK and checked with fstat: only a regular file of
// at most `max_bytes` is accepted (a FIFO, a device, a socket or a directory is refused before a
// byte is read, so that none can hold the caller). Reads stop at `deadline`: a file on a
// failing disk costs the caller that long at most between two reads.
//
// Errors: kNotFound when a component is absent; kInvalidArgument for a path of another shape,
// a link, or a file that is not regular or too large (the message names the relative path and
// the reason, never what a link points at); kIOError for the rest (including the deadline).
#pragma once

#include <chrono>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "base/status.h"

namespace base {

// The relative path's components if it has the shape accepted here: no leading '/', no empty,
// "." or ".." component, at most 8 components of at most 255 bytes without NUL.
Result<std::vector<std::string>> ContainedPathParts(std::string_view relative);

class ContainedFile {
 public:
  static Result<ContainedFile> Open(const std::string& root, std::string_view relative,
                                    std::uint64_t max_bytes);
  ContainedFile(ContainedFile&& other) noexcept;
  ContainedFile& operator=(ContainedFile&& other) noexcept;
  ContainedFile(const ContainedFile&) = delete;
  ContainedFile& operator=(const ContainedFile&) = delete;
  ~ContainedFile();

  std::uint64_t size() const { return size_; }
  int fd() const { return fd_; }
  // Calls `chunk(data, n)` for the file's bytes in order, up to size() (a file that grew since
  // Open is read no further; one that shrank is kIOError), stopping at `deadline`.
  template <class Chunk>
  Status ReadAll(std::chrono::steady_clock::time_point deadline, Chunk chunk);
  // The whole file (size() bytes) as a string.
  Result<std::string> ReadText(std::chrono::steady_clock::time_point deadline);

 private:
  ContainedFile(int fd, std::uint64_t size, std::string relative)
      : fd_(fd), size_(size), relative_(std::move(relative)) {}
  Status ReadInto(char* buf, std::size_t cap, std::size_t* n);
  int fd_ = -1;
  std::uint64_t size_ = 0;
  std::string relative_;
};

// Renames root/relative to root/relative_to (both walked as above). rename(2) moves the entry
// itself: a link among the last components is renamed, never what it points at.
Status RenameContained(const std::string& root, std::string_view relative,
                       std::string_view relative_to);

template <class Chunk>
Status ContainedFile::ReadAll(std::chrono::steady_clock::time_point deadline, Chunk chunk) {
  std::string buf(1 << 20, '\0');
  std::uint64_t left = size_;
  while (left > 0) {
    if (std::chrono::steady_clock::now() > deadline) {
      return Status::IOError(relative_ + ": reading took past its deadline");
    }
    std::size_t n = 0;
    const std::size_t want = left < buf.size() ? static_cast<std::size_t>(left) : buf.size();
    GS_RETURN_IF_ERROR(ReadInto(buf.data(), want, &n));
    if (n == 0) return Status::IOError(relative_ + ": shorter than when it was opened");
    chunk(buf.data(), n);
    left -= n;
  }
  return Status::Ok();
}

}  // namespace base
