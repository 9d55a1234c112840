// The build of the grain-grain force kernel and of the integrator, process-wide. Both builds
// give the same bits (see engine/src/pair_kernel.h); kAvx2 is the default where the CPU has AVX2,
// unless the environment sets GRAINSWEEP_FORCE_KERNEL=scalar.
#pragma once

namespace dem {

enum class ForceKernel { kScalar, kAvx2 };

ForceKernel CurrentForceKernel();
// Selects k for the force passes that follow; false (and nothing changes) for kAvx2 on a CPU
// without AVX2.
bool SetForceKernel(ForceKernel k);

}  // namespace dem
