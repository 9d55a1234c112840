// The contact law over the touching grain pairs of one block of the pair list, in two builds:
// plain scalar code and AVX2 (four pairs at a time), chosen once per process at run time.
//
// Both give the same bits. The AVX2 build does each pair's IEEE operations in the scalar
// build's order (sqrt and division are correctly rounded in both, no FMA: the engine builds
// with -ffp-contract=off and the AVX2 code is compiled for "avx2" without "fma"), and neither
// accumulates anything: the caller adds the per-pair results into the grains' loads in list
// order, so every per-grain sum is the one of the plain loop.
#pragma once

#include <cstddef>
#include <cstdint>

#include "contact_law.h"
#include "dem/force_kernel.h"

namespace dem::kernel {

// What a contact reads of each grain, packed so that the indirect access to the partner j
// touches one or two cache lines instead of one per field (the list is in cell order, but j
// is up to a row of cells away); vx, vy, om, rad are contiguous for one 32-byte load.
struct Body {
  double x, y, vx, vy, om, rad;
};
// What a grain accumulates.
struct Load {
  double fx, fy, tq, pad;
};

constexpr std::size_t kBlock = 256;

// The touching pairs of one block of the list (filled by the touch test), and what the contact
// law made of each: the force fx, fy on i (j gets its opposite), the torque terms subtracted
// from i's and j's torques (friction only), the overlap.
struct TouchBlock {
  std::size_t n = 0;
  // The touch test of AVX2 writes four entries past the last touching pair.
  std::uint32_t k[kBlock + 4];
  double dx[kBlock + 4], dy[kBlock + 4], r2[kBlock + 4];
  double fx[kBlock], fy[kBlock], tq_i[kBlock], tq_j[kBlock], delta[kBlock];
};

// The pair list and grains the law reads; spring[k] is pair k's tangential spring, updated.
struct PairView {
  const std::uint32_t* i;
  const std::uint32_t* j;
  double* spring;
  const Body* body;
};

// The AVX2 touch test of pairs [k0, k1) four at a time (the scalar test in world.cpp does the
// rest): appends the touching pairs to b and, with friction, zeroes the springs of the others.
// Returns the first pair not tested.
template <bool kFriction>
std::size_t TouchAvx2(const PairView& v, const std::int8_t* image_x, const std::int8_t* image_y,
                      double lx, double ly, std::size_t k0, std::size_t k1, TouchBlock* b);

// Applies the law to the touching pairs [from, b->n) of b.
template <bool kFriction>
void LawScalar(const ContactLaw& law, const PairView& v, TouchBlock* b, std::size_t from);
// The same for all of b's touching pairs; only where the CPU has AVX2.
template <bool kFriction>
void LawAvx2(const ContactLaw& law, const PairView& v, TouchBlock* b);

// The build in use (dem/force_kernel.h); one relaxed load.
ForceKernel ActiveKernel();

}  // namespace dem::kernel
