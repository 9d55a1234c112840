#include "pair_kernel.h"

#include <atomic>
#include <cstdlib>
#include <cstring>

#include "base/assert.h"
#include "contact_law.h"
#include "pair_kernel_avx2.h"
#include "pair_kernel_text.h"
#include "wide.h"

namespace dem {
namespace kernel {
namespace {

bool CpuHasAvx2() {
  return __builtin_cpu_supports("avx2");
}

ForceKernel DefaultKernel() {
  const char* env = std::getenv("GRAINSWEEP_FORCE_KERNEL");
  if (env != nullptr && std::strcmp(env, "scalar") == 0) return ForceKernel::kScalar;
  return CpuHasAvx2() ? ForceKernel::kAvx2 : ForceKernel::kScalar;
}

std::atomic<ForceKernel>& Selected() {
  static std::atomic<ForceKernel> selected{DefaultKernel()};
  return selected;
}

}  // namespace

ForceKernel ActiveKernel() {
  return Selected().load(std::memory_order_relaxed);
}

void TouchBlock::Append(std::uint32_t spring, std::uint32_t bi, std::uint32_t bj, double bx,
                        double by, double br2) {
  GS_ASSERT(n < kBlock, "a touch block holds at most kBlock pairs");
  k[n] = spring;
  i[n] = bi;
  j[n] = bj;
  dx[n] = bx;
  dy[n] = by;
  r2[n] = br2;
  ++n;
}

void TouchBlock::Pad() {
  GS_ASSERT(Padded() <= kBlock, "the padded block fits its arrays");
  for (std::size_t c = n; c < Padded(); ++c) {
    k[c] = k[n - 1];
    i[c] = i[n - 1];
    j[c] = j[n - 1];
    dx[c] = dx[n - 1];
    dy[c] = dy[n - 1];
    r2[c] = r2[n - 1];
  }
}

template <bool kFriction>
void Touch(ForceKernel kernel, const PairView& v, std::size_t k0, std::size_t k1, TouchBlock* b) {
  if (kernel == ForceKernel::kAvx2) {
    avx2::Touch<kFriction>(v, k0, k1, b);
  } else {
    text::Touch<wide::Scalar, kFriction>(v, k0, k1, b);
  }
}

template <bool kFriction, bool kKeep, Normal kNormal>
void LawAdd(ForceKernel kernel, const ContactParams& contact, double dt, const LawView& v,
            TouchBlock* b) {
  if (kernel == ForceKernel::kAvx2) {
    avx2::LawAdd<kFriction, kKeep, kNormal>(contact, dt, v, b);
  } else {
    text::LawAdd<wide::Scalar, kFriction, kKeep, kNormal>(contact, dt, v, b);
  }
}

double Integrate(ForceKernel kernel, double dt, const Grains& g) {
  return kernel == ForceKernel::kAvx2 ? avx2::Integrate(dt, g)
                                      : text::Integrate<wide::Scalar>(dt, g);
}

template void Touch<false>(ForceKernel, const PairView&, std::size_t, std::size_t, TouchBlock*);
template void Touch<true>(ForceKernel, const PairView&, std::size_t, std::size_t, TouchBlock*);
#define DEM_LAW_ADD(friction, keep, normal)                                               \
  template void LawAdd<friction, keep, normal>(ForceKernel, const ContactParams&, double, \
                                               const LawView&, TouchBlock*);
DEM_LAW_ADD(false, false, Normal::kTimesReciprocal)
DEM_LAW_ADD(false, true, Normal::kTimesReciprocal)
DEM_LAW_ADD(true, false, Normal::kTimesReciprocal)
DEM_LAW_ADD(true, true, Normal::kTimesReciprocal)
DEM_LAW_ADD(false, false, Normal::kDivided)
DEM_LAW_ADD(false, true, Normal::kDivided)
DEM_LAW_ADD(true, false, Normal::kDivided)
DEM_LAW_ADD(true, true, Normal::kDivided)
#undef DEM_LAW_ADD

}  // namespace kernel

ForceKernel CurrentForceKernel() {
  return kernel::ActiveKernel();
}

bool SetForceKernel(ForceKernel k) {
  if (k == ForceKernel::kAvx2 && !kernel::CpuHasAvx2()) return false;
  kernel::Selected().store(k, std::memory_order_relaxed);
  return true;
}

}  // namespace dem
