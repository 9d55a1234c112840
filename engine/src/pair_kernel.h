// The force kernel: the touch test over the pair list, the contact law over the touching pairs
// (grain-grain and grain-wall) and the integrator, in two builds chosen once per process at run
// time (dem/force_kernel.h): plain scalar code and AVX2. Both are one text, pair_kernel_text.h,
// written over the four-lane type of wide.h, so they give the same bits: every lane does the
// IEEE operations of one pair (one grain) in the same order, and the per-pair results are added
// into the grains' loads one pair after the other in list order, so every per-grain sum is the
// one of a plain loop.
#pragma once

#include <cstddef>
#include <cstdint>

#include "dem/force_kernel.h"
#include "dem/world.h"

namespace dem::kernel {

// What a contact reads of each grain, packed so that the indirect access to the partner j
// touches one or two cache lines instead of one per field (the list is in cell order, but j
// is up to a row of cells away); vx, vy, om, rad are contiguous for one 32-byte load.
struct Body {
  double x, y, vx, vy, om, rad;
};
// What a grain accumulates, ordered so that one SubAdd (wide.h) adds a pair's PairLoad into i's
// load; pad is scratch of that SubAdd, read by no one.
struct Load {
  double tq, fx, pad, fy;
};
// What one touching pair adds: fx, fy to i (j gets the opposite), -tq_i to i's torque and -tq_j
// to j's (friction only).
struct PairLoad {
  double tq_i, fx, tq_j, fy;
};

// Pairs per block: the touch test lists a block's touching pairs, then the law takes them.
constexpr std::size_t kBlock = 256;
// The law takes the touching pairs four at a time.
constexpr std::size_t kLanes = 4;
static_assert(kBlock % kLanes == 0);

// The touching pairs of one block (k: index of the pair's spring; i, j: the two bodies; the
// branch dx, dy and its square r2), and what the law made of each: its load and overlap.
//
// The padding contract: the law reads whole fours, so after Pad() the entries [n, Padded())
// repeat the last touching pair (a stand-in whose results the law computes and drops), and the
// touch test of four pairs writes four entries at n, the touching ones first. Both stay inside
// the arrays because kBlock is a multiple of four and a block holds at most kBlock pairs: the
// writers assert it.
// Every array starts a cache line, so that the loads of four never straddle two (as they
// would, from run to run, wherever the stack put the block).
struct TouchBlock {
  std::size_t n = 0;
  alignas(64) std::uint32_t k[kBlock];
  alignas(64) std::uint32_t i[kBlock];
  alignas(64) std::uint32_t j[kBlock];
  alignas(64) double dx[kBlock];
  alignas(64) double dy[kBlock];
  alignas(64) double r2[kBlock];
  alignas(64) PairLoad load[kBlock];
  alignas(64) double delta[kBlock];

  // n rounded up to whole fours.
  std::size_t Padded() const { return (n + kLanes - 1) / kLanes * kLanes; }
  // Appends a touching pair; only while n < kBlock.
  void Append(std::uint32_t spring, std::uint32_t bi, std::uint32_t bj, double bx, double by,
              double br2);
  // Fills [n, Padded()) with copies of the last pair.
  void Pad();
};

// The pair list and grains the touch test reads; spring[k] is pair k's tangential spring.
struct PairView {
  const std::uint32_t* i;
  const std::uint32_t* j;
  const std::int8_t* image_x;
  const std::int8_t* image_y;
  double* spring;
  const Body* body;
  double lx, ly;
};

// What the law reads and writes: i indexes body_i and load_i, j body_j and load_j (both the
// grains for grain pairs; for grain-wall contacts j indexes the wall's stand-in disk and its
// load, the force on the wall), spring[k] the contact's tangential spring.
struct LawView {
  const Body* body_i;
  const Body* body_j;
  Load* load_i;
  Load* load_j;
  double* spring;
};

// How the law finds the unit normal n from the branch (dx, dy) of length r: the grain-grain
// kernel multiplies by 1 / r, the grain-wall contacts divide by r (two roundings apart, so each
// keeps its own to keep its bits).
enum class Normal { kTimesReciprocal, kDivided };

// The touch test of pairs [k0, k1) (at most kBlock): lists the touching pairs in b (b->n = 0
// first), pads b, and with friction zeroes the springs of the others.
template <bool kFriction>
void Touch(ForceKernel kernel, const PairView& v, std::size_t k0, std::size_t k1, TouchBlock* b);

// Applies the law to the pairs of a padded b and adds each pair's load into v's loads right
// away, in order (and keeps them in b->load, b->delta if kKeep).
template <bool kFriction, bool kKeep, Normal kNormal>
void LawAdd(ForceKernel kernel, const ContactParams& contact, double dt, const LawView& v,
            TouchBlock* b);

// Symplectic Euler for grains [0, n): v += load / m dt (om with the torque), then x += v dt;
// leaves every load zero for the next force pass and returns the largest squared displacement
// from (x_ref, y_ref), NaNs left out (std::max).
struct Grains {
  const double* inv_mass;
  const double* inv_inertia;
  const double* x_ref;
  const double* y_ref;
  Load* load;
  Body* body;
  std::size_t n;
};
double Integrate(ForceKernel kernel, double dt, const Grains& g);

// The build in use (dem/force_kernel.h); one relaxed load.
ForceKernel ActiveKernel();

}  // namespace dem::kernel
