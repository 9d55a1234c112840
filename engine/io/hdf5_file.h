// A small RAII wrapper over the serial HDF5 C library for the engine's output files.
//
// Paths name objects inside the file ("/moduli/per_cycle/storage"; a missing leading '/' is
// implied). Writers create missing intermediate groups and replace an existing object or
// attribute of the same name. Doubles are stored as H5T_IEEE_F64LE, integers as H5T_STD_I64LE,
// strings as variable-length UTF-8 (h5py reads them as str). Datasets above 64 KiB are chunked
// and deflated. Object headers carry no timestamps, so the same writes give the same bytes.
// Every failure comes back as a Status naming the file and the object; HDF5's own error
// printing is switched off.
//
// A created file is built in memory and written to its path by Flush() and Close() (and the
// destructor) atomically: a temporary file, fsync, rename. So a write that fails (a full disk,
// a file size limit) reports its error, leaves no partial file and no open HDF5 identifier:
// a disk-backed HDF5 file whose final flush fails cannot be closed at all, and the library then
// loops at exit trying to close it.
//
// Thread safety: the serial library is not thread-safe, so every public call (and the
// destructor) holds one process-wide mutex for its whole duration. Distinct File objects may be
// used from distinct threads; one File must not be used from two threads at once without
// external locking. Code that calls HDF5 directly must hold Mutex() as well.
#pragma once

#include <concepts>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

#include "base/status.h"
#include "base/thread_annotations.h"

namespace dem::h5 {

// The process-wide lock around every HDF5 call.
base::Mutex& Mutex();

// HDF5 identifiers of files, groups, datasets, ... open in this process (0 once every File is
// closed).
int OpenObjectCount();

// Integer types other than int64 and bool.
template <class T>
concept OtherInteger = std::integral<T> && !std::same_as<T, std::int64_t> && !std::same_as<T, bool>;

struct Matrix {
  std::size_t rows = 0;
  std::size_t cols = 0;
  std::vector<double> data;  // row-major, rows * cols values
};

class File {
 public:
  // A new file for writing, replacing `path` when written (see above). kIOError at once when
  // the directory of `path` is missing or not writable.
  static base::Result<File> Create(const std::string& path);
  // Opens an existing file read-only. A missing file is NotFound; a file that is not HDF5 or
  // is damaged (e.g. truncated) is Corruption with HDF5's reason.
  static base::Result<File> Open(const std::string& path);

  File(File&& other) noexcept;
  File& operator=(File&& other) noexcept;
  File(const File&) = delete;
  File& operator=(const File&) = delete;
  ~File();  // closes (and writes) the file; errors are dropped (call Close() to see them)

  // Attributes on the group or dataset at object_path; a missing object becomes a new group.
  base::Status WriteAttribute(std::string_view object_path, std::string_view name, double value);
  base::Status WriteAttribute(std::string_view object_path, std::string_view name,
                              std::int64_t value);
  base::Status WriteAttribute(std::string_view object_path, std::string_view name,
                              std::string_view value);
  base::Status WriteAttribute(std::string_view object_path, std::string_view name,
                              const char* value) {
    return WriteAttribute(object_path, name, std::string_view(value));
  }
  // A one-dimensional attribute of UTF-8 strings (h5py reads it as a list of str).
  base::Status WriteStringArrayAttribute(std::string_view object_path, std::string_view name,
                                         std::span<const std::string> values);
  // Other integer types (int, std::size_t, ...) are stored as int64.
  template <OtherInteger T>
  base::Status WriteAttribute(std::string_view object_path, std::string_view name, T value) {
    return WriteAttribute(object_path, name, static_cast<std::int64_t>(value));
  }

  base::Status WriteDataset(std::string_view path, std::span<const double> values);
  base::Status WriteDataset(std::string_view path, std::span<const std::int64_t> values);
  base::Status WriteStringDataset(std::string_view path, std::span<const std::string> values);
  // A rows x cols dataset from row-major data (data.size() must be rows * cols).
  base::Status WriteMatrix(std::string_view path, std::size_t rows, std::size_t cols,
                           std::span<const double> data);

  base::Result<double> ReadAttributeDouble(std::string_view object_path,
                                           std::string_view name) const;
  base::Result<std::int64_t> ReadAttributeInt(std::string_view object_path,
                                              std::string_view name) const;
  base::Result<std::string> ReadAttributeString(std::string_view object_path,
                                                std::string_view name) const;
  // Any floating-point dataset, flattened in row-major order.
  base::Result<std::vector<double>> ReadDataset(std::string_view path) const;
  // Any integer dataset, flattened in row-major order.
  base::Result<std::vector<std::int64_t>> ReadDatasetInt(std::string_view path) const;
  base::Result<std::vector<std::string>> ReadStringDataset(std::string_view path) const;
  // A rank-2 floating-point dataset.
  base::Result<Matrix> ReadMatrix(std::string_view path) const;

  // True when path names an object (group or dataset) in the file; "/" always exists.
  bool Exists(std::string_view path) const;

  // Writes a created file to its path as it is now; nothing for a file opened read-only.
  base::Status Flush();
  // Closes the file, writing a created one to its path; later calls fail with
  // FailedPrecondition. Closing twice is ok.
  base::Status Close();

  bool is_open() const { return id_ >= 0; }
  const std::string& path() const { return path_; }

 private:
  File(std::int64_t id, std::string path, bool writable)
      : id_(id), path_(std::move(path)), writable_(writable) {}
  // Every access: under the library's lock, object_path normalised and checked (writable when
  // `write`), then op(the normalised path).
  template <class Op>
  std::invoke_result_t<Op&, const std::string&> Access(std::string_view object_path, bool write,
                                                       Op&& op) const;

  std::int64_t id_ = -1;  // hid_t, kept as its underlying type so HDF5 stays out of this header
  std::string path_;
  bool writable_ = false;
};

}  // namespace dem::h5
