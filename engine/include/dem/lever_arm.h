// The torque lever arm of a contact, shared by the world (dem/world.h) and the job
// (dem/protocol_params.h).
#pragma once

#include <cstdint>

namespace dem {

// kRadius: the full radius r_i (the seed's, the default). kContactPoint: r_i - delta/2, the
// distance to the middle of the overlap, as LAMMPS's pair granular, which, like this mode, keeps
// the full radii in the slip velocity c_t. See README "The model".
enum class LeverArm : std::uint8_t { kRadius = 0, kContactPoint = 1 };

}  // namespace dem
