#include "base/assert.h"

#include <cstdio>
#include <cstdlib>

namespace base {

void AssertionFailed(const char* file, int line, const char* condition, const char* what) {
  std::fprintf(stderr, "%s:%d: assertion failed: %s (%s)\n", file, line, condition, what);
  std::fflush(stderr);
  std::abort();
}

}  // namespace base
