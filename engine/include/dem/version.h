// The engine's identity, recorded in every output and in every job's content key.
#pragma once

namespace dem {

// Bumped whenever a change can alter any bit of a result; part of every job key.
inline constexpr const char* kEngineVersion = "grainsweep-dem-1";

const char* EngineVersion();  // kEngineVersion
const char* EngineCommit();   // the git commit the binary was built from, or "unknown"

}  // namespace dem
