// The progress a foreground `run` prints while its campaign works.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>

#include "store/store.h"

namespace gs::cli {

// Prints the progress line until the campaign has nothing pending or running, or a stop signal
// came. With `refine` nothing pending or running is not the end while a complete group has no
// current fit: the fit of a group's last job may add a refine round (pool/refine.h); `nudge`
// (the pool's Notify, which fits such groups) is called every few seconds meanwhile. Returns the
// last summary read.
std::optional<store::CampaignSummary> WatchProgress(store::Store& store, std::int64_t id,
                                                    bool refine,
                                                    const std::function<void()>& nudge);

}  // namespace gs::cli
