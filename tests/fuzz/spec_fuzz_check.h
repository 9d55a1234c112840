// Checks shared by the spec fuzz targets.
#pragma once

#include <cstdio>
#include <string>
#include <vector>

#include "fuzz/fuzz_check.h"
#include "spec/spec.h"

namespace gs::fuzz {

// spec.h: a value or problems, at most kMaxProblems + 1, each short and valid UTF-8.
inline void CheckProblems(const std::vector<Problem>& problems) {
  GS_FUZZ_CHECK(problems.size() <= kMaxProblems + 1);
  for (const Problem& p : problems) {
    CheckMessage(p.field, 160);
    CheckMessage(p.reason, 600);
    GS_FUZZ_CHECK(!p.reason.empty());
  }
}

// A job as `simulate` and the store see it: its job spec parses back to the same job.
inline void CheckJobRoundTrips(const dem::JobParams& job) {
  const std::string text = JobToJson(job).dump();
  const auto again = ParseJobSpecText(text);
  if (!again.ok())
    std::fprintf(stderr, "%s\n%s\n", text.c_str(), FormatProblems(again.problems).c_str());
  GS_FUZZ_CHECK(again.ok());
  GS_FUZZ_CHECK(JobKey(again.value) == JobKey(job));
  GS_FUZZ_CHECK(PrepKey(again.value) == PrepKey(job));
}

}  // namespace gs::fuzz
