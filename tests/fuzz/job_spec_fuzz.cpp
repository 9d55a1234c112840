// ParseJobSpecText (the job spec of `grainsweep simulate`) on any bytes: no crash, sanitizer
// report or exception; problems short and valid UTF-8; an accepted job round-trips through
// JobToJson with the same keys.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "fuzz/spec_fuzz_check.h"
#include "spec/spec.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  const auto parsed = gs::ParseJobSpecText(text);
  gs::fuzz::CheckProblems(parsed.problems);
  if (parsed.ok()) gs::fuzz::CheckJobRoundTrips(parsed.value);
  return 0;
}
