// Small text helpers that several modules share.
#pragma once

#include <cstddef>
#include <string>

namespace base {

// s cut to at most max_chars characters (code points of valid UTF-8), with "…" when cut.
std::string CutToChars(std::string s, std::size_t max_chars);

// The current time in UTC, formatted by strftime (e.g. "%Y%m%dT%H%M%SZ").
std::string UtcNow(const char* format);

}  // namespace base
