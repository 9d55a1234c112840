// The engine's identity, recorded in every output and in every job's content key.
#pragma once

namespace dem {

// Part of every job key: a result is reused by any build whose engine version is the same, so
// this names the physics, not the build. Bump it in the same commit as any change that can
// alter a bit of a trajectory or of a result computed from one (contact law, integrator,
// neighbour or summation order, walls, drive, protocol, measurements); such a change also moves
// the pinned hash of tests/unit/engine_golden_test.cpp, which must be updated with it. Changes
// that keep every bit (speed-ups, the state image format of dem/state_format.h, I/O) keep it.
inline constexpr const char* kEngineVersion = "grainsweep-dem-1";

const char* EngineVersion();  // kEngineVersion
const char* EngineCommit();   // the git commit the binary was built from, or "unknown"

}  // namespace dem
