// Waiting on events in tests: WaitUntil(predicate, deadline, what) polls `predicate` until it
// holds or the deadline passes, and on failure says what it waited for, for how long, and (with
// a `describe` callback) what it saw last. Use it instead of a sleep: a sleep is either too short
// on a loaded machine or wasted time on an idle one; a wait on the event itself is neither.
//   ASSERT_TRUE(WaitUntil([&] { return fs::exists(marker); }, 30s, "the job's first checkpoint"));
// The deadline bounds a test that would otherwise hang; it is not a timing assumption, so make it
// generous (tens of seconds), never tight.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <functional>
#include <string>
#include <string_view>
#include <thread>

namespace gs::testing {

using WaitClock = std::chrono::steady_clock;

// Whether `ready()` held before `deadline`; the failure message names `what` and, if given, the
// last `describe()`. Polls quickly at first (events in tests are usually near) and then every
// 20 ms, so that a long wait costs little CPU beside the process it waits on.
inline ::testing::AssertionResult WaitUntil(const std::function<bool()>& ready,
                                            WaitClock::time_point deadline, std::string_view what,
                                            const std::function<std::string()>& describe = {}) {
  const auto start = WaitClock::now();
  auto pause = std::chrono::microseconds(500);
  for (;;) {
    if (ready()) return ::testing::AssertionSuccess();
    const auto now = WaitClock::now();
    if (now >= deadline) break;
    std::this_thread::sleep_for(std::min<WaitClock::duration>(pause, deadline - now));
    pause = std::min<std::chrono::microseconds>(pause * 2, std::chrono::milliseconds(20));
  }
  const double waited = std::chrono::duration<double>(WaitClock::now() - start).count();
  auto failure = ::testing::AssertionFailure()
                 << "waited " << waited << " s for " << what << ", in vain";
  if (describe) failure << "; last seen: " << describe();
  return failure;
}

template <class Rep, class Period>
::testing::AssertionResult WaitUntil(const std::function<bool()>& ready,
                                     std::chrono::duration<Rep, Period> timeout,
                                     std::string_view what,
                                     const std::function<std::string()>& describe = {}) {
  return WaitUntil(ready,
                   WaitClock::now() + std::chrono::duration_cast<WaitClock::duration>(timeout),
                   what, describe);
}

}  // namespace gs::testing
