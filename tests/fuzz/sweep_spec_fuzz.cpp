// ParseSweepSpecText on any bytes: no crash, sanitizer report or exception, and the contract of
// spec.h: either a spec or problems (short, valid UTF-8); an accepted spec stores as JSON and
// expands to JobCount jobs, each of which round-trips through its job spec with the same keys.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "fuzz/spec_fuzz_check.h"
#include "spec/spec.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  gs::SpecLimits limits;
  limits.max_jobs = 64;  // keeps each input's expansion cheap
  const auto parsed = gs::ParseSweepSpecText(text, limits);
  gs::fuzz::CheckProblems(parsed.problems);
  if (!parsed.ok()) {
    GS_FUZZ_CHECK(parsed.value.name.empty());
    return 0;
  }
  (void)parsed.value.source.dump();  // what the store keeps
  const auto jobs = gs::Expand(parsed.value);
  GS_FUZZ_CHECK(static_cast<std::int64_t>(jobs.size()) == gs::JobCount(parsed.value));
  GS_FUZZ_CHECK(!jobs.empty() && jobs.size() <= 64);
  for (const auto& job : jobs) gs::fuzz::CheckJobRoundTrips(job);
  return 0;
}
