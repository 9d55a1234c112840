// The AVX2 build of pair_kernel_text.h. The text and the contact law are compiled here for the
// "avx2" target by the pragma around their #include, which is why both are templates only and
// why everything else they use (the standard headers, wide.h, dem/world.h) is included before
// it, compiled as everywhere else: an inline function compiled for AVX2 here could otherwise be
// the copy the linker keeps for the scalar build too. The entry points below the pragma are
// plain functions that call into it, so that callers need no target of their own.
#include "pair_kernel_avx2.h"

#include <immintrin.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>

#include "base/assert.h"
#include "dem/world.h"
#include "pair_kernel.h"
#include "wide.h"

// GCC's pragma; clang (the fuzz build) has its own form of the same region.
#if defined(__clang__)
#pragma clang attribute push(__attribute__((target("avx2"))), apply_to = function)
#else
#pragma GCC push_options
#pragma GCC target("avx2")
#endif
#include "contact_law.h"
#include "pair_kernel_text.h"

namespace dem::kernel::avx2 {
namespace {

template <bool kFriction>
void TouchBuild(const PairView& v, std::size_t k0, std::size_t k1, TouchBlock* b) {
  text::Touch<wide::Avx2, kFriction>(v, k0, k1, b);
}
template <bool kFriction, bool kKeep, Normal kNormal>
void LawAddBuild(const ContactParams& contact, double dt, const LawView& v, TouchBlock* b) {
  text::LawAdd<wide::Avx2, kFriction, kKeep, kNormal>(contact, dt, v, b);
}
double IntegrateBuild(double dt, const Grains& g) {
  return text::Integrate<wide::Avx2>(dt, g);
}

}  // namespace
}  // namespace dem::kernel::avx2
#if defined(__clang__)
#pragma clang attribute pop
#else
#pragma GCC pop_options
#endif

namespace dem::kernel::avx2 {

template <bool kFriction>
void Touch(const PairView& v, std::size_t k0, std::size_t k1, TouchBlock* b) {
  TouchBuild<kFriction>(v, k0, k1, b);
}
template <bool kFriction, bool kKeep, Normal kNormal>
void LawAdd(const ContactParams& contact, double dt, const LawView& v, TouchBlock* b) {
  LawAddBuild<kFriction, kKeep, kNormal>(contact, dt, v, b);
}
double Integrate(double dt, const Grains& g) {
  return IntegrateBuild(dt, g);
}

template void Touch<false>(const PairView&, std::size_t, std::size_t, TouchBlock*);
template void Touch<true>(const PairView&, std::size_t, std::size_t, TouchBlock*);
#define DEM_LAW_ADD(friction, keep, normal)                                                  \
  template void LawAdd<friction, keep, normal>(const ContactParams&, double, const LawView&, \
                                               TouchBlock*);
DEM_LAW_ADD(false, false, Normal::kTimesReciprocal)
DEM_LAW_ADD(false, true, Normal::kTimesReciprocal)
DEM_LAW_ADD(true, false, Normal::kTimesReciprocal)
DEM_LAW_ADD(true, true, Normal::kTimesReciprocal)
DEM_LAW_ADD(false, false, Normal::kDivided)
DEM_LAW_ADD(false, true, Normal::kDivided)
DEM_LAW_ADD(true, false, Normal::kDivided)
DEM_LAW_ADD(true, true, Normal::kDivided)
#undef DEM_LAW_ADD

}  // namespace dem::kernel::avx2
