#include "cli/watch.h"

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <iostream>
#include <string>
#include <thread>

#include "cli/campaigns.h"
#include "service/views.h"

namespace gs::cli {
namespace {

// What runs, for the progress line: "preparations 5/5 · shear 31/70 · 44% · ETA 6m".
std::string ProgressLine(const store::CampaignSummary& s) {
  const store::JobCounts& all = s.counts;
  const store::JobCounts& shear = s.shear_counts;
  char pct[32];
  std::snprintf(pct, sizeof pct, "%.0f%%", 100.0 * s.progress);
  std::string line = "preparations " + std::to_string(all.done - shear.done) + "/" +
                     std::to_string(all.total() - shear.total()) + " · shear " +
                     std::to_string(shear.done) + "/" + std::to_string(shear.total()) + " · " +
                     pct + " · ETA " + (s.eta_s ? service::FormatDuration(*s.eta_s) : "-");
  if (all.failed) line += " · failed " + std::to_string(all.failed);
  return line;
}

}  // namespace

std::optional<store::CampaignSummary> WatchProgress(store::Store& store, std::int64_t id,
                                                    bool refine,
                                                    const std::function<void()>& nudge) {
  const bool tty = isatty(STDERR_FILENO) != 0;
  std::int64_t last_done = -1;
  auto last_line = std::chrono::steady_clock::now() - std::chrono::hours(1);
  auto last_nudge = std::chrono::steady_clock::now();
  std::optional<store::CampaignSummary> summary;
  for (;;) {
    auto s = store.Summarize(id);
    if (s.ok()) {
      summary = *s;
      const auto now = std::chrono::steady_clock::now();
      bool finished = s->counts.pending + s->counts.running == 0;
      if (finished && refine) {
        auto unfitted = store.GroupsNeedingFit(id);
        if (!unfitted.ok() || !unfitted->empty()) {
          finished = false;
          if (now - last_nudge > std::chrono::seconds(5)) {
            nudge();
            last_nudge = now;
          }
        }
      }
      const std::string line = ProgressLine(*s);
      if (tty) {
        std::cerr << "\r\033[K" << line << std::flush;
      } else if (s->counts.done != last_done || now - last_line > std::chrono::seconds(30) ||
                 finished) {
        std::cerr << line << "\n";
        last_line = now;
      }
      last_done = s->counts.done;
      if (finished) break;
    }
    if (StopRequested()) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(tty ? 250 : 500));
  }
  if (tty) std::cerr << "\n";
  return summary;
}

}  // namespace gs::cli
