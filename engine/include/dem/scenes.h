// Ready-made systems shared by the tests and the benchmark.
#pragma once

#include <cstdint>

#include "base/status.h"
#include "dem/protocol_params.h"
#include "dem/world.h"

namespace dem {

// A disordered tetradisperse packing in a fully periodic square box at area fraction phi,
// relaxed without friction (eta as given) until its overlaps are small; velocities zeroed.
base::Result<World> MakePeriodicPacking(int n, double phi, std::uint64_t seed,
                                        const ContactParams& contact, double dt = 0.05);

// The production geometry: the seed's preparation (growth, then compression by the walls at
// pressure_hat), frictionless, ready for the shear. Returns the world and L0.
base::Result<World> MakePreparedPacking(int n, double pressure_hat, std::uint64_t seed,
                                        double* box_length, const PreparationParams& prep = {});

}  // namespace dem
