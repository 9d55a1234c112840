// Durable files: write to a temporary name, fsync, rename, fsync the directory — so a reader
// (or a crash at any moment) sees either the old file or the whole new one.
//
// Framed files add a magic, a length and a CRC-32, so that a damaged or truncated file is
// detected on read and never parsed.
#pragma once

#include <string>
#include <string_view>

#include "dem/status.h"

namespace gs {

dem::Status WriteFileAtomically(const std::string& path, std::string_view contents);
dem::Result<std::string> ReadWholeFile(const std::string& path);

dem::Status WriteFramedFile(const std::string& path, std::string_view magic8,
                            std::string_view payload);
// kNotFound when absent, kCorruption when damaged or truncated.
dem::Result<std::string> ReadFramedFile(const std::string& path, std::string_view magic8);

dem::Status MakeDirectories(const std::string& path);
bool FileExists(const std::string& path);

}  // namespace gs
