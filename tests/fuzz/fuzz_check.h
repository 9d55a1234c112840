// Checks of the fuzz targets: a failed one aborts, which libFuzzer reports as a crash and
// saves the input.
#pragma once

#include <cstdio>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <string>

#define GS_FUZZ_CHECK(condition)                                                         \
  do {                                                                                   \
    if (!(condition)) {                                                                  \
      std::fprintf(stderr, "%s:%d: check failed: %s\n", __FILE__, __LINE__, #condition); \
      std::abort();                                                                      \
    }                                                                                    \
  } while (false)

namespace gs::fuzz {

// A message may be printed and sent as JSON as it is: dump (strict) throws on invalid UTF-8,
// and an uncaught exception is a crash too.
inline void CheckMessage(const std::string& text, std::size_t max_bytes) {
  (void)nlohmann::json(text).dump();
  if (text.size() > max_bytes) std::fprintf(stderr, "too long: %s\n", text.c_str());
  GS_FUZZ_CHECK(text.size() <= max_bytes);
}

}  // namespace gs::fuzz
