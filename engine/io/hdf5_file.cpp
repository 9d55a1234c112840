#include "hdf5_file.h"

#include <hdf5.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <filesystem>
#include <system_error>
#include <type_traits>
#include <utility>

#include "base/durable_file.h"

namespace dem::h5 {

static_assert(std::is_same_v<hid_t, std::int64_t>, "File keeps its hid_t as std::int64_t");

base::Mutex& Mutex() {
  static base::Mutex mutex;
  return mutex;
}

namespace {

// Above this a dataset is chunked and deflated; chunks aim at kChunkBytes.
constexpr std::size_t kCompressAboveBytes = 64 * 1024;
constexpr std::size_t kChunkBytes = 256 * 1024;
constexpr unsigned kDeflateLevel = 4;
// Growth step of an in-memory file.
constexpr std::size_t kCoreIncrementBytes = 1 << 20;

// Holds Mutex() for one public call. Also starts each call with an empty error stack, so that
// a failure's message is about this call only, and keeps HDF5 from printing to stderr.
class Guard {
 public:
  Guard() : lock_(Mutex()) {
    static const bool silenced = H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr) >= 0;
    (void)silenced;
    H5Eclear2(H5E_DEFAULT);
  }

 private:
  base::MutexLock lock_;
};

// Owns one HDF5 identifier. Only ever lives inside a Guard's scope.
class Handle {
 public:
  using Closer = herr_t (*)(hid_t);
  Handle() = default;
  Handle(hid_t id, Closer close) : id_(id), close_(close) {}
  Handle(Handle&& other) noexcept
      : id_(std::exchange(other.id_, H5I_INVALID_HID)), close_(other.close_) {}
  Handle& operator=(Handle&& other) noexcept {
    if (this != &other) {
      if (id_ >= 0) close_(id_);
      id_ = std::exchange(other.id_, H5I_INVALID_HID);
      close_ = other.close_;
    }
    return *this;
  }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  ~Handle() {
    if (id_ >= 0) close_(id_);
  }

  hid_t get() const { return id_; }
  bool valid() const { return id_ >= 0; }

 private:
  hid_t id_ = H5I_INVALID_HID;
  Closer close_ = nullptr;
};

struct ErrorTrail {
  std::string outermost, innermost;
};

herr_t CollectError(unsigned n, const H5E_error2_t* error, void* data) {
  auto* trail = static_cast<ErrorTrail*>(data);
  const std::string desc = error->desc != nullptr ? error->desc : "";
  if (n == 0) trail->outermost = desc;
  trail->innermost = desc;
  return 0;
}

// The API-level and the innermost description on HDF5's error stack, e.g. "unable to open
// file: truncated file: eof = 800, ...".
std::string Hdf5Reason() {
  ErrorTrail trail;
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_DOWNWARD, CollectError, &trail);
  H5Eclear2(H5E_DEFAULT);
  if (trail.outermost.empty()) return "unknown HDF5 error";
  if (trail.innermost == trail.outermost) return trail.outermost;
  return trail.outermost + ": " + trail.innermost;
}

base::Status Failure(base::StatusCode code, const std::string& file, const std::string& what,
                     std::string_view object, const std::string& reason) {
  std::string message = "hdf5 '" + file + "': " + what;
  if (!object.empty()) message += " '" + std::string(object) + "'";
  return {code, message + ": " + reason};
}

// "a/b" and "/a/b/" both mean "/a/b"; an empty path is invalid.
std::string Normalize(std::string_view path) {
  if (path.empty()) return {};
  std::string p;
  if (path.front() != '/') p.push_back('/');
  p.append(path);
  while (p.size() > 1 && p.back() == '/') p.pop_back();
  return p;
}

// H5Lexists needs every parent to exist, so walk the path one component at a time.
bool ObjectExists(hid_t file, const std::string& path) {
  if (path == "/") return true;
  for (std::size_t pos = path.find('/', 1); pos != std::string::npos;
       pos = path.find('/', pos + 1)) {
    if (H5Lexists(file, path.substr(0, pos).c_str(), H5P_DEFAULT) <= 0) return false;
  }
  return H5Lexists(file, path.c_str(), H5P_DEFAULT) > 0 &&
         H5Oexists_by_name(file, path.c_str(), H5P_DEFAULT) > 0;
}

// Object headers would otherwise record creation and modification times, so that two runs
// writing the same data would give different bytes.
Handle UntimedCreationList(hid_t plist_class) {
  Handle plist(H5Pcreate(plist_class), H5Pclose);
  if (plist.valid()) H5Pset_obj_track_times(plist.get(), 0);
  return plist;
}

H5I_type_t ObjectType(hid_t file, const std::string& path) {
  Handle object(H5Oopen(file, path.c_str(), H5P_DEFAULT), H5Oclose);
  return object.valid() ? H5Iget_type(object.get()) : H5I_BADID;
}

Handle Utf8StringType() {
  Handle type(H5Tcopy(H5T_C_S1), H5Tclose);
  if (type.valid()) {
    H5Tset_size(type.get(), H5T_VARIABLE);
    H5Tset_cset(type.get(), H5T_CSET_UTF8);
  }
  return type;
}

std::size_t ElementCount(hid_t space) {
  const hssize_t n = H5Sget_simple_extent_npoints(space);
  return n > 0 ? static_cast<std::size_t>(n) : 0;
}

// Chunk shape for a dataset of the given shape: whole rows where they fit in kChunkBytes.
std::vector<hsize_t> ChunkShape(const std::vector<hsize_t>& dims, std::size_t element_bytes) {
  const hsize_t budget = std::max<hsize_t>(1, kChunkBytes / element_bytes);
  std::vector<hsize_t> chunk(dims.size(), 1);
  hsize_t inner = 1;
  for (std::size_t i = dims.size(); i-- > 0;) {
    chunk[i] = std::clamp<hsize_t>(budget / inner, 1, std::max<hsize_t>(dims[i], 1));
    inner *= chunk[i];
  }
  return chunk;
}

Handle DatasetCreationList(const std::vector<hsize_t>& dims, std::size_t element_bytes) {
  Handle dcpl = UntimedCreationList(H5P_DATASET_CREATE);
  hsize_t count = 1;
  for (hsize_t d : dims) count *= d;
  const bool large = count * element_bytes > kCompressAboveBytes;
  if (dcpl.valid() && large && H5Zfilter_avail(H5Z_FILTER_DEFLATE) > 0) {
    const std::vector<hsize_t> chunk = ChunkShape(dims, element_bytes);
    H5Pset_chunk(dcpl.get(), static_cast<int>(chunk.size()), chunk.data());
    H5Pset_shuffle(dcpl.get());
    H5Pset_deflate(dcpl.get(), kDeflateLevel);
  }
  return dcpl;
}

struct TypePair {
  hid_t file;
  hid_t memory;
};

}  // namespace

// ---- Lifetime ----------------------------------------------------------------------------

base::Result<File> File::Create(const std::string& path) {
  // Fail now, as a disk file would, when the file could not be written at Close().
  const std::filesystem::path parent = std::filesystem::path(path).parent_path();
  const std::string dir = parent.empty() ? "." : parent.string();
  if (::access(dir.c_str(), W_OK) != 0) {
    return Failure(base::StatusCode::kIOError, path, "cannot create file", "",
                   "directory " + dir + " does not exist or is not writable");
  }
  Guard guard;
  Handle fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
  Handle fcpl = UntimedCreationList(H5P_FILE_CREATE);
  if (!fapl.valid() || !fcpl.valid() ||
      H5Pset_fapl_core(fapl.get(), kCoreIncrementBytes, /*backing_store=*/0) < 0) {
    return Failure(base::StatusCode::kIOError, path, "cannot create file", "", Hdf5Reason());
  }
  // The in-memory file needs a name of its own: two Files created for one path must not meet.
  static std::atomic<std::uint64_t> counter{0};
  const std::string name = path + ".in-memory." + std::to_string(++counter);
  const hid_t id = H5Fcreate(name.c_str(), H5F_ACC_TRUNC, fcpl.get(), fapl.get());
  if (id < 0)
    return Failure(base::StatusCode::kIOError, path, "cannot create file", "", Hdf5Reason());
  return File(id, path, true);
}

base::Result<File> File::Open(const std::string& path) {
  Guard guard;
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) {
    return Failure(base::StatusCode::kNotFound, path, "cannot open file", "", "no such file");
  }
  const htri_t is_hdf5 = H5Fis_hdf5(path.c_str());
  if (is_hdf5 < 0)
    return Failure(base::StatusCode::kIOError, path, "cannot read file", "", Hdf5Reason());
  if (is_hdf5 == 0) {
    return Failure(base::StatusCode::kCorruption, path, "cannot open file", "",
                   "not an HDF5 file (no superblock signature)");
  }
  Handle fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
  if (fapl.valid()) H5Pset_file_locking(fapl.get(), 1, 1);
  const hid_t id = H5Fopen(path.c_str(), H5F_ACC_RDONLY, fapl.get());
  if (id < 0)
    return Failure(base::StatusCode::kCorruption, path, "cannot open file", "", Hdf5Reason());
  return File(id, path, false);
}

File::File(File&& other) noexcept
    : id_(std::exchange(other.id_, H5I_INVALID_HID)),
      path_(std::move(other.path_)),
      writable_(other.writable_) {}

File& File::operator=(File&& other) noexcept {
  if (this != &other) {
    (void)Close();
    id_ = std::exchange(other.id_, H5I_INVALID_HID);
    path_ = std::move(other.path_);
    writable_ = other.writable_;
  }
  return *this;
}

File::~File() {
  (void)Close();
}

namespace {

// The bytes of the in-memory file `id`, flushed.
base::Result<std::string> FileImage(hid_t id, const std::string& path) {
  if (H5Fflush(id, H5F_SCOPE_GLOBAL) < 0) {
    return Failure(base::StatusCode::kIOError, path, "cannot flush file", "", Hdf5Reason());
  }
  const ssize_t size = H5Fget_file_image(id, nullptr, 0);
  std::string image(size > 0 ? static_cast<std::size_t>(size) : 0, '\0');
  if (size < 0 || H5Fget_file_image(id, image.data(), image.size()) != size) {
    return Failure(base::StatusCode::kIOError, path, "cannot take the file's image", "",
                   Hdf5Reason());
  }
  return image;
}

base::Status WriteImage(const std::string& path, const std::string& image) {
  base::Status s = base::WriteFileAtomically(path, image);
  if (s.ok()) return s;
  return {s.code(), "hdf5 '" + path + "': cannot write file: " + s.message()};
}

}  // namespace

base::Status File::Flush() {
  std::string image;
  {
    Guard guard;
    if (!is_open())
      return Failure(base::StatusCode::kFailedPrecondition, path_, "flush", "", "closed");
    if (!writable_) return base::Status::Ok();
    auto taken = FileImage(id_, path_);
    if (!taken.ok()) return taken.status();
    image = std::move(taken).value();
  }
  return WriteImage(path_, image);
}

base::Status File::Close() {
  if (!is_open()) return base::Status::Ok();
  std::string image;
  base::Status status;
  {
    Guard guard;
    const hid_t id = std::exchange(id_, H5I_INVALID_HID);
    if (writable_) {
      auto taken = FileImage(id, path_);
      if (taken.ok()) {
        image = std::move(taken).value();
      } else {
        status = taken.status();
      }
    }
    // An in-memory file closes without touching the disk, so its identifier is released
    // whatever happens to the write below.
    if (H5Fclose(id) < 0 && status.ok()) {
      status = Failure(base::StatusCode::kIOError, path_, "cannot close file", "", Hdf5Reason());
    }
  }
  // Outside the lock: other threads' HDF5 calls need not wait for this disk write.
  if (status.ok() && writable_) status = WriteImage(path_, image);
  return status;
}

int OpenObjectCount() {
  Guard guard;
  const ssize_t n = H5Fget_obj_count(H5F_OBJ_ALL, H5F_OBJ_ALL);
  return n > 0 ? static_cast<int>(n) : 0;
}

// ---- Shared checks -----------------------------------------------------------------------

namespace {

// Checks common to every call that touches an object at `path`.
base::Status CheckAccess(const File& file, const std::string& path, std::string_view raw_path,
                         bool write, bool writable) {
  if (!file.is_open()) {
    return Failure(base::StatusCode::kFailedPrecondition, file.path(), "access", raw_path,
                   "file is closed");
  }
  if (path.empty()) {
    return Failure(base::StatusCode::kInvalidArgument, file.path(), "access", raw_path,
                   "empty path");
  }
  if (write && !writable) {
    return Failure(base::StatusCode::kFailedPrecondition, file.path(), "write", path,
                   "file is open read-only");
  }
  return base::Status::Ok();
}

// HDF5's own message for a dataset in the middle of a path is obscure ("message type not
// found"), so say it plainly before creating anything below it.
base::Status CheckParentsAreGroups(hid_t file, const std::string& file_path,
                                   const std::string& path) {
  for (std::size_t pos = path.find('/', 1); pos != std::string::npos;
       pos = path.find('/', pos + 1)) {
    const std::string parent = path.substr(0, pos);
    if (!ObjectExists(file, parent)) return base::Status::Ok();
    if (ObjectType(file, parent) != H5I_GROUP) {
      return Failure(base::StatusCode::kInvalidArgument, file_path, "cannot write", path,
                     "'" + parent + "' is not a group");
    }
  }
  return base::Status::Ok();
}

// Removes a dataset that a write is about to replace; a group in the way is an error, since
// replacing it would drop everything below it.
base::Status MakeRoomForDataset(hid_t file, const std::string& file_path, const std::string& path) {
  GS_RETURN_IF_ERROR(CheckParentsAreGroups(file, file_path, path));
  if (!ObjectExists(file, path)) return base::Status::Ok();
  if (ObjectType(file, path) != H5I_DATASET) {
    return Failure(base::StatusCode::kAlreadyExists, file_path, "cannot write dataset", path,
                   "a group of that name exists");
  }
  if (H5Ldelete(file, path.c_str(), H5P_DEFAULT) < 0) {
    return Failure(base::StatusCode::kIOError, file_path, "cannot replace dataset", path,
                   Hdf5Reason());
  }
  return base::Status::Ok();
}

// Creates the missing groups on the way to `path` (and `path` itself when include_self), one
// at a time, so that each gets the untimed creation list.
base::Status CreateGroups(hid_t file, const std::string& file_path, const std::string& path,
                          bool include_self) {
  std::vector<std::string> prefixes;
  for (std::size_t pos = path.find('/', 1); pos != std::string::npos;
       pos = path.find('/', pos + 1)) {
    prefixes.push_back(path.substr(0, pos));
  }
  if (include_self && path != "/") prefixes.push_back(path);
  for (const std::string& prefix : prefixes) {
    if (ObjectExists(file, prefix)) continue;
    Handle gcpl = UntimedCreationList(H5P_GROUP_CREATE);
    Handle group(H5Gcreate2(file, prefix.c_str(), H5P_DEFAULT, gcpl.get(), H5P_DEFAULT), H5Gclose);
    if (!group.valid()) {
      return Failure(base::StatusCode::kIOError, file_path, "cannot create group", prefix,
                     Hdf5Reason());
    }
  }
  return base::Status::Ok();
}

base::Status WriteArray(hid_t file, const std::string& file_path, const std::string& path,
                        TypePair types, std::size_t element_bytes, const std::vector<hsize_t>& dims,
                        const void* data) {
  GS_RETURN_IF_ERROR(MakeRoomForDataset(file, file_path, path));
  GS_RETURN_IF_ERROR(CreateGroups(file, file_path, path, false));
  Handle space(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr), H5Sclose);
  Handle dcpl = DatasetCreationList(dims, element_bytes);
  Handle dataset(
      H5Dcreate2(file, path.c_str(), types.file, space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT),
      H5Dclose);
  if (!dataset.valid()) {
    return Failure(base::StatusCode::kIOError, file_path, "cannot create dataset", path,
                   Hdf5Reason());
  }
  if (ElementCount(space.get()) > 0 &&
      H5Dwrite(dataset.get(), types.memory, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) < 0) {
    return Failure(base::StatusCode::kIOError, file_path, "cannot write dataset", path,
                   Hdf5Reason());
  }
  return base::Status::Ok();
}

// Opens the object at path, creating it as a group (with its parents) when missing.
base::Result<Handle> OpenOrCreateObject(hid_t file, const std::string& file_path,
                                        const std::string& path) {
  GS_RETURN_IF_ERROR(CheckParentsAreGroups(file, file_path, path));
  GS_RETURN_IF_ERROR(CreateGroups(file, file_path, path, true));
  Handle object(H5Oopen(file, path.c_str(), H5P_DEFAULT), H5Oclose);
  if (!object.valid()) {
    return Failure(base::StatusCode::kIOError, file_path, "cannot open object", path, Hdf5Reason());
  }
  return object;
}

// An attribute of `dims` elements (none: a scalar), replacing one of that name.
base::Status WriteAttributeOfShape(hid_t file, const std::string& file_path,
                                   const std::string& path, std::string_view name, TypePair types,
                                   const std::vector<hsize_t>& dims, const void* value) {
  base::Result<Handle> object = OpenOrCreateObject(file, file_path, path);
  if (!object.ok()) return object.status();
  const std::string attr_name(name);
  const std::string where = path + "@" + attr_name;
  if (attr_name.empty()) {
    return Failure(base::StatusCode::kInvalidArgument, file_path, "write attribute", where,
                   "empty name");
  }
  if (H5Aexists(object->get(), attr_name.c_str()) > 0 &&
      H5Adelete(object->get(), attr_name.c_str()) < 0) {
    return Failure(base::StatusCode::kIOError, file_path, "cannot replace attribute", where,
                   Hdf5Reason());
  }
  Handle space(dims.empty() ? H5Screate(H5S_SCALAR)
                            : H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr),
               H5Sclose);
  Handle attr(H5Acreate2(object->get(), attr_name.c_str(), types.file, space.get(), H5P_DEFAULT,
                         H5P_DEFAULT),
              H5Aclose);
  if (!attr.valid() || H5Awrite(attr.get(), types.memory, value) < 0) {
    return Failure(base::StatusCode::kIOError, file_path, "cannot write attribute", where,
                   Hdf5Reason());
  }
  return base::Status::Ok();
}

base::Status WriteScalarAttribute(hid_t file, const std::string& file_path, const std::string& path,
                                  std::string_view name, TypePair types, const void* value) {
  return WriteAttributeOfShape(file, file_path, path, name, types, {}, value);
}

// An open attribute together with the object it belongs to (closed in reverse order).
struct OpenAttribute {
  Handle object;
  Handle attr;
  Handle type;
  std::string where;
};

base::Result<OpenAttribute> OpenAttributeAt(hid_t file, const std::string& file_path,
                                            const std::string& path, std::string_view name) {
  const std::string attr_name(name);
  const std::string where = path + "@" + attr_name;
  if (!ObjectExists(file, path)) {
    return Failure(base::StatusCode::kNotFound, file_path, "cannot read attribute", where,
                   "no such object");
  }
  Handle object(H5Oopen(file, path.c_str(), H5P_DEFAULT), H5Oclose);
  if (!object.valid() || H5Aexists(object.get(), attr_name.c_str()) <= 0) {
    return Failure(base::StatusCode::kNotFound, file_path, "cannot read attribute", where,
                   "no such attribute");
  }
  Handle attr(H5Aopen(object.get(), attr_name.c_str(), H5P_DEFAULT), H5Aclose);
  Handle type(attr.valid() ? H5Aget_type(attr.get()) : H5I_INVALID_HID, H5Tclose);
  if (!type.valid()) {
    return Failure(base::StatusCode::kIOError, file_path, "cannot open attribute", where,
                   Hdf5Reason());
  }
  Handle space(H5Aget_space(attr.get()), H5Sclose);
  if (ElementCount(space.get()) != 1) {
    return Failure(base::StatusCode::kInvalidArgument, file_path, "cannot read attribute", where,
                   "not a single value");
  }
  return OpenAttribute{std::move(object), std::move(attr), std::move(type), where};
}

template <class T>
base::Result<T> ReadNumericAttribute(hid_t file, const std::string& file_path,
                                     const std::string& path, std::string_view name,
                                     H5T_class_t expected, hid_t memory_type, const char* kind) {
  base::Result<OpenAttribute> a = OpenAttributeAt(file, file_path, path, name);
  if (!a.ok()) return a.status();
  if (H5Tget_class(a->type.get()) != expected) {
    return Failure(base::StatusCode::kInvalidArgument, file_path, "cannot read attribute", a->where,
                   std::string("not ") + kind);
  }
  T value{};
  if (H5Aread(a->attr.get(), memory_type, &value) < 0) {
    return Failure(base::StatusCode::kIOError, file_path, "cannot read attribute", a->where,
                   Hdf5Reason());
  }
  return value;
}

// Reads a fixed-length string buffer of `count` strings of `size` bytes, cut at the first NUL.
std::vector<std::string> SplitFixedStrings(const std::vector<char>& buffer, std::size_t count,
                                           std::size_t size) {
  std::vector<std::string> out;
  for (std::size_t i = 0; i < count; ++i) {
    const char* begin = buffer.data() + i * size;
    out.emplace_back(begin, std::find(begin, begin + size, '\0'));
  }
  return out;
}

base::Result<std::string> ReadStringAttribute(const OpenAttribute& a,
                                              const std::string& file_path) {
  if (H5Tget_class(a.type.get()) != H5T_STRING) {
    return Failure(base::StatusCode::kInvalidArgument, file_path, "cannot read attribute", a.where,
                   "not a string");
  }
  if (H5Tis_variable_str(a.type.get()) > 0) {
    Handle memory = Utf8StringType();
    char* text = nullptr;
    if (H5Aread(a.attr.get(), memory.get(), &text) < 0) {
      return Failure(base::StatusCode::kIOError, file_path, "cannot read attribute", a.where,
                     Hdf5Reason());
    }
    std::string value = text != nullptr ? text : "";
    H5free_memory(text);
    return value;
  }
  const std::size_t size = H5Tget_size(a.type.get());
  std::vector<char> buffer(std::max<std::size_t>(size, 1), '\0');
  if (H5Aread(a.attr.get(), a.type.get(), buffer.data()) < 0) {
    return Failure(base::StatusCode::kIOError, file_path, "cannot read attribute", a.where,
                   Hdf5Reason());
  }
  return SplitFixedStrings(buffer, 1, size).front();
}

struct OpenDataset {
  Handle dataset;
  Handle type;
  Handle space;
  std::vector<hsize_t> dims;
  std::size_t count = 0;
};

base::Result<OpenDataset> OpenDatasetAt(hid_t file, const std::string& file_path,
                                        const std::string& path) {
  if (!ObjectExists(file, path)) {
    return Failure(base::StatusCode::kNotFound, file_path, "cannot read dataset", path,
                   "no such object");
  }
  if (ObjectType(file, path) != H5I_DATASET) {
    return Failure(base::StatusCode::kInvalidArgument, file_path, "cannot read dataset", path,
                   "not a dataset");
  }
  OpenDataset d{Handle(H5Dopen2(file, path.c_str(), H5P_DEFAULT), H5Dclose), {}, {}, {}, 0};
  if (d.dataset.valid()) {
    d.type = Handle(H5Dget_type(d.dataset.get()), H5Tclose);
    d.space = Handle(H5Dget_space(d.dataset.get()), H5Sclose);
  }
  const int rank = d.space.valid() ? H5Sget_simple_extent_ndims(d.space.get()) : -1;
  if (!d.type.valid() || rank < 0) {
    return Failure(base::StatusCode::kIOError, file_path, "cannot open dataset", path,
                   Hdf5Reason());
  }
  d.dims.resize(rank);
  H5Sget_simple_extent_dims(d.space.get(), d.dims.data(), nullptr);
  d.count = ElementCount(d.space.get());
  return d;
}

template <class T>
base::Result<std::vector<T>> ReadNumericDataset(const OpenDataset& d, const std::string& file_path,
                                                const std::string& path, H5T_class_t expected,
                                                hid_t memory_type, const char* kind) {
  if (H5Tget_class(d.type.get()) != expected) {
    return Failure(base::StatusCode::kInvalidArgument, file_path, "cannot read dataset", path,
                   std::string("not ") + kind);
  }
  std::vector<T> values(d.count);
  if (d.count > 0 &&
      H5Dread(d.dataset.get(), memory_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, values.data()) < 0) {
    return Failure(base::StatusCode::kIOError, file_path, "cannot read dataset", path,
                   Hdf5Reason());
  }
  return values;
}

base::Result<std::vector<std::string>> ReadVariableStrings(const OpenDataset& d,
                                                           const std::string& file_path,
                                                           const std::string& path) {
  Handle memory = Utf8StringType();
  std::vector<char*> texts(d.count, nullptr);
  if (d.count > 0 &&
      H5Dread(d.dataset.get(), memory.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, texts.data()) < 0) {
    return Failure(base::StatusCode::kIOError, file_path, "cannot read dataset", path,
                   Hdf5Reason());
  }
  std::vector<std::string> values;
  for (const char* text : texts) values.emplace_back(text != nullptr ? text : "");
  if (d.count > 0) H5Dvlen_reclaim(memory.get(), d.space.get(), H5P_DEFAULT, texts.data());
  return values;
}

base::Result<std::vector<std::string>> ReadFixedStrings(const OpenDataset& d,
                                                        const std::string& file_path,
                                                        const std::string& path) {
  const std::size_t size = H5Tget_size(d.type.get());
  std::vector<char> buffer(std::max<std::size_t>(d.count * size, 1), '\0');
  if (d.count > 0 &&
      H5Dread(d.dataset.get(), d.type.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, buffer.data()) < 0) {
    return Failure(base::StatusCode::kIOError, file_path, "cannot read dataset", path,
                   Hdf5Reason());
  }
  return SplitFixedStrings(buffer, d.count, size);
}

}  // namespace

// ---- Writes ------------------------------------------------------------------------------

template <class Op>
std::invoke_result_t<Op&, const std::string&> File::Access(std::string_view object_path, bool write,
                                                           Op&& op) const {
  Guard guard;
  const std::string path = Normalize(object_path);
  GS_RETURN_IF_ERROR(CheckAccess(*this, path, object_path, write, writable_));
  return op(path);
}

base::Status File::WriteAttribute(std::string_view object_path, std::string_view name,
                                  double value) {
  return Access(object_path, true, [&](const std::string& path) {
    return WriteScalarAttribute(id_, path_, path, name, {H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE},
                                &value);
  });
}

base::Status File::WriteAttribute(std::string_view object_path, std::string_view name,
                                  std::int64_t value) {
  return Access(object_path, true, [&](const std::string& path) {
    return WriteScalarAttribute(id_, path_, path, name, {H5T_STD_I64LE, H5T_NATIVE_INT64}, &value);
  });
}

base::Status File::WriteAttribute(std::string_view object_path, std::string_view name,
                                  std::string_view value) {
  return Access(object_path, true, [&](const std::string& path) {
    const std::string text(value);
    const char* data = text.c_str();
    Handle type = Utf8StringType();
    return WriteScalarAttribute(id_, path_, path, name, {type.get(), type.get()}, &data);
  });
}

base::Status File::WriteStringArrayAttribute(std::string_view object_path, std::string_view name,
                                             std::span<const std::string> values) {
  return Access(object_path, true, [&](const std::string& path) {
    std::vector<const char*> texts;
    for (const std::string& v : values) texts.push_back(v.c_str());
    Handle type = Utf8StringType();
    return WriteAttributeOfShape(id_, path_, path, name, {type.get(), type.get()},
                                 {static_cast<hsize_t>(values.size())}, texts.data());
  });
}

base::Status File::WriteDataset(std::string_view path, std::span<const double> values) {
  return Access(path, true, [&](const std::string& p) {
    return WriteArray(id_, path_, p, {H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE}, sizeof(double),
                      {values.size()}, values.data());
  });
}

base::Status File::WriteDataset(std::string_view path, std::span<const std::int64_t> values) {
  return Access(path, true, [&](const std::string& p) {
    return WriteArray(id_, path_, p, {H5T_STD_I64LE, H5T_NATIVE_INT64}, sizeof(std::int64_t),
                      {values.size()}, values.data());
  });
}

base::Status File::WriteStringDataset(std::string_view path, std::span<const std::string> values) {
  return Access(path, true, [&](const std::string& p) {
    std::vector<const char*> texts;
    for (const std::string& v : values) texts.push_back(v.c_str());
    Handle type = Utf8StringType();
    // Deflate would only see the heap pointers of variable-length strings, so skip it.
    return WriteArray(id_, path_, p, {type.get(), type.get()}, 1, {values.size()}, texts.data());
  });
}

base::Status File::WriteMatrix(std::string_view path, std::size_t rows, std::size_t cols,
                               std::span<const double> data) {
  return Access(path, true, [&](const std::string& p) -> base::Status {
    if (data.size() != rows * cols) {
      return Failure(base::StatusCode::kInvalidArgument, path_, "cannot write matrix", p,
                     std::to_string(data.size()) + " values for " + std::to_string(rows) + " x " +
                         std::to_string(cols));
    }
    return WriteArray(id_, path_, p, {H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE}, sizeof(double),
                      {rows, cols}, data.data());
  });
}

// ---- Reads -------------------------------------------------------------------------------

base::Result<double> File::ReadAttributeDouble(std::string_view object_path,
                                               std::string_view name) const {
  return Access(object_path, false, [&](const std::string& path) {
    return ReadNumericAttribute<double>(id_, path_, path, name, H5T_FLOAT, H5T_NATIVE_DOUBLE,
                                        "floating-point");
  });
}

base::Result<std::int64_t> File::ReadAttributeInt(std::string_view object_path,
                                                  std::string_view name) const {
  return Access(object_path, false, [&](const std::string& path) {
    return ReadNumericAttribute<std::int64_t>(id_, path_, path, name, H5T_INTEGER, H5T_NATIVE_INT64,
                                              "an integer");
  });
}

base::Result<std::string> File::ReadAttributeString(std::string_view object_path,
                                                    std::string_view name) const {
  return Access(object_path, false, [&](const std::string& path) -> base::Result<std::string> {
    base::Result<OpenAttribute> a = OpenAttributeAt(id_, path_, path, name);
    if (!a.ok()) return a.status();
    return ReadStringAttribute(*a, path_);
  });
}

base::Result<std::vector<double>> File::ReadDataset(std::string_view path) const {
  return Access(path, false, [&](const std::string& p) -> base::Result<std::vector<double>> {
    base::Result<OpenDataset> d = OpenDatasetAt(id_, path_, p);
    if (!d.ok()) return d.status();
    return ReadNumericDataset<double>(*d, path_, p, H5T_FLOAT, H5T_NATIVE_DOUBLE, "floating-point");
  });
}

base::Result<std::vector<std::int64_t>> File::ReadDatasetInt(std::string_view path) const {
  return Access(path, false, [&](const std::string& p) -> base::Result<std::vector<std::int64_t>> {
    base::Result<OpenDataset> d = OpenDatasetAt(id_, path_, p);
    if (!d.ok()) return d.status();
    return ReadNumericDataset<std::int64_t>(*d, path_, p, H5T_INTEGER, H5T_NATIVE_INT64,
                                            "an integer");
  });
}

base::Result<std::vector<std::string>> File::ReadStringDataset(std::string_view path) const {
  return Access(path, false, [&](const std::string& p) -> base::Result<std::vector<std::string>> {
    base::Result<OpenDataset> d = OpenDatasetAt(id_, path_, p);
    if (!d.ok()) return d.status();
    if (H5Tget_class(d->type.get()) != H5T_STRING) {
      return Failure(base::StatusCode::kInvalidArgument, path_, "cannot read dataset", p,
                     "not strings");
    }
    if (H5Tis_variable_str(d->type.get()) > 0) return ReadVariableStrings(*d, path_, p);
    return ReadFixedStrings(*d, path_, p);
  });
}

base::Result<Matrix> File::ReadMatrix(std::string_view path) const {
  return Access(path, false, [&](const std::string& p) -> base::Result<Matrix> {
    base::Result<OpenDataset> d = OpenDatasetAt(id_, path_, p);
    if (!d.ok()) return d.status();
    if (d->dims.size() != 2) {
      return Failure(base::StatusCode::kInvalidArgument, path_, "cannot read matrix", p,
                     "rank " + std::to_string(d->dims.size()) + ", not 2");
    }
    base::Result<std::vector<double>> values =
        ReadNumericDataset<double>(*d, path_, p, H5T_FLOAT, H5T_NATIVE_DOUBLE, "floating-point");
    if (!values.ok()) return values.status();
    return Matrix{d->dims[0], d->dims[1], std::move(values).value()};
  });
}

bool File::Exists(std::string_view path) const {
  Guard guard;
  const std::string p = Normalize(path);
  if (!is_open() || p.empty()) return false;
  const bool exists = ObjectExists(id_, p);
  H5Eclear2(H5E_DEFAULT);
  return exists;
}

}  // namespace dem::h5
