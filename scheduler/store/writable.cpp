#include "store/writable.h"

#include <fcntl.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>

namespace gs::store {
namespace {

bool Writable(const std::string& path, int mode = W_OK) {
  return faccessat(AT_FDCWD, path.c_str(), mode, AT_EACCESS) == 0;
}

bool Exists(const std::string& path) {
  return faccessat(AT_FDCWD, path.c_str(), F_OK, AT_EACCESS) == 0;
}

}  // namespace

base::Status CheckWritable(const std::string& path) {
  const std::filesystem::path parent = std::filesystem::path(path).parent_path();
  const std::string dir = parent.empty() ? std::string(".") : parent.string();
  auto cannot = [&](const std::string& why) {
    std::string m = "cannot open database ";
    m.append(path).append(" for writing: ").append(why);
    return base::Status::IOError(std::move(m));
  };
  auto in_dir = [&](const char* what) {
    std::string m = "directory ";
    m.append(dir).append(": ").append(what);
    return m;
  };
  struct statvfs fs {};
  if (statvfs(dir.c_str(), &fs) != 0) return cannot(in_dir(std::strerror(errno)));
  if (fs.f_flag & ST_RDONLY) {
    std::string m = "read-only file system (";
    m.append(dir).append(")");
    return cannot(m);
  }
  const bool exists = Exists(path);
  const int exists_error = errno;
  if (!exists && exists_error != ENOENT) return cannot(std::strerror(exists_error));
  if (exists && !Writable(path)) {
    const int error = errno;
    return cannot(error == EACCES  ? "no write permission on the file"
                  : error == EPERM ? "the file may not be modified (immutable?)"
                                   : std::strerror(error));
  }
  // Beside an existing file, -wal and -shm that exist and are writable need no directory write.
  const bool sidecars = exists && Writable(path + "-wal") && Writable(path + "-shm");
  if (!sidecars && !Writable(dir, W_OK | X_OK)) {
    const int error = errno;
    std::string m =
        error == EACCES ? "permission denied on directory " + dir : in_dir(std::strerror(error));
    m.append(" (SQLite needs to create ");
    if (!exists) m.append(path).append(" and ");
    m.append(path).append("-wal there)");
    return cannot(m);
  }
  return base::Status::Ok();
}

}  // namespace gs::store
