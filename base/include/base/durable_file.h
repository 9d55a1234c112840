// Durable files: write to a temporary name unique to this writer (so two writers of one path
// never share a temp file), fsync it, rename it over the path, fsync the directory, so that a
// reader (or a crash at any moment) sees either the old file or the whole new one.
// RenameDurably does the last two steps for a file written by other means (HDF5).
//
// Concurrent writers of one path are allowed and never see each other's temporary file; the
// last rename wins, whole. Nothing here says whether the winner's bytes are right: a reader
// checks what it reads (the framed files below, or digests recorded elsewhere).
//
// Framed files add a magic, a length and a CRC-32, so that a damaged or truncated file is
// detected on read and never parsed.
#pragma once

#include <string>
#include <string_view>

#include "base/status.h"

namespace base {

Status WriteFileAtomically(const std::string& path, std::string_view contents);
// A temporary name beside `path` that no other writer (thread or process) uses.
std::string UniqueTempPath(const std::string& path);
// fsync `from`, rename it to `to`, fsync the directory of `to`.
Status RenameDurably(const std::string& from, const std::string& to);
Result<std::string> ReadWholeFile(const std::string& path);

Status WriteFramedFile(const std::string& path, std::string_view magic8, std::string_view payload);
// kNotFound when absent, kCorruption when damaged or truncated.
Result<std::string> ReadFramedFile(const std::string& path, std::string_view magic8);
// The payload of a framed file's bytes read by other means; `what` names them in errors.
Result<std::string> UnframeBytes(std::string_view bytes, std::string_view magic8,
                                 const std::string& what);

Status MakeDirectories(const std::string& path);
bool FileExists(const std::string& path);

}  // namespace base
