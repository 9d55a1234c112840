// The contact law over the touching grain pairs of one block of the pair list, in two builds:
// plain scalar code and AVX2 (four pairs at a time), chosen once per process at run time.
//
// Both give the same bits. The AVX2 build does each pair's IEEE operations in the scalar
// build's order (sqrt and division are correctly rounded in both, no FMA: the engine builds
// with -ffp-contract=off and the AVX2 code is compiled for "avx2" without "fma"), and both add
// the per-pair results into the grains' loads one pair after the other in list order, so every
// per-grain sum is the one of the plain loop. The integrator has the same two builds.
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
// What a grain accumulates, ordered so that one AVX2 addsub (subtract in lanes 0 and 2, add in
// 1 and 3) adds a pair's PairLoad into i's load; pad is scratch of that addsub, read by no one.
struct Load {
  double tq, fx, pad, fy;
};
// What one touching pair adds: fx, fy to i (j gets the opposite), -tq_i to i's torque and -tq_j
// to j's (friction only).
struct PairLoad {
  double tq_i, fx, tq_j, fy;
};

constexpr std::size_t kBlock = 256;

// The touching pairs of one block of the list (filled by the touch test: list index k, grains
// i and j), and what the contact law made of each: its load and overlap.
// Every array starts a cache line, so that the law's loads of four never straddle two (as they
// would, from run to run, wherever the stack put the block).
struct TouchBlock {
  std::size_t n = 0;
  // The touch test of AVX2 writes four entries past the last touching pair.
  alignas(64) std::uint32_t k[kBlock + 4];
  alignas(64) std::uint32_t i[kBlock + 4];
  alignas(64) std::uint32_t j[kBlock + 4];
  alignas(64) double dx[kBlock + 4];
  alignas(64) double dy[kBlock + 4];
  alignas(64) double r2[kBlock + 4];
  alignas(64) PairLoad load[kBlock];
  alignas(64) double delta[kBlock];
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

// Applies the law to the touching pairs [from, b->n) of b and adds each pair's load into load
// right away, in order (and keeps them in b->load, b->delta if kKeep).
template <bool kFriction, bool kKeep>
void LawAddScalar(const ContactLaw& law, const PairView& v, TouchBlock* b, std::size_t from,
                  Load* load);
// The same four pairs at a time, each four's loads added right after it; only where the CPU has
// AVX2. Returns the pairs done: LawAddScalar does the rest.
template <bool kFriction, bool kKeep>
std::size_t LawAddAvx2(const ContactLaw& law, const PairView& v, TouchBlock* b, Load* load);

// Symplectic Euler for grains [0, n): v += load / m dt (om with the torque), then x += v dt;
// leaves every load zero for the next force pass and returns the largest squared displacement
// from (x_ref, y_ref), NaNs left out (std::max).
double IntegrateScalar(double dt, const double* inv_mass, const double* inv_inertia,
                       const double* x_ref, const double* y_ref, Load* load, Body* body,
                       std::size_t n);
// The same; only where the CPU has AVX2.
double IntegrateAvx2(double dt, const double* inv_mass, const double* inv_inertia,
                     const double* x_ref, const double* y_ref, Load* load, Body* body,
                     std::size_t n);

// The build in use (dem/force_kernel.h); one relaxed load.
ForceKernel ActiveKernel();

}  // namespace dem::kernel
