// Numeric constants shared by the engine and the scheduler.
#pragma once

#include <limits>

namespace base {

// "Not measured": a quiet NaN, which every comparison rejects and every report prints as null.
inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

}  // namespace base
