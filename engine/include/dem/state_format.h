// State image format (placeholder; prose below is written with the serialisers).
#pragma once

#include <cstdint>

namespace dem {

inline constexpr char kStateMagic[9] = "GS-STATE";
inline constexpr std::uint32_t kStateFormatVersion = 2;

}  // namespace dem
