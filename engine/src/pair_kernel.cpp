#include "pair_kernel.h"

#include <immintrin.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <cstring>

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

template <bool kFriction>
void LawScalar(const ContactLaw& law, const PairView& v, TouchBlock* b, std::size_t from) {
  for (std::size_t c = from; c < b->n; ++c) {
    const std::size_t k = b->k[c];
    const Body& bi = v.body[v.i[k]];
    const Body& bj = v.body[v.j[k]];
    const double dx = b->dx[c], dy = b->dy[c];
    const double r = std::sqrt(b->r2[c]);
    const double inv_r = 1.0 / r;
    const double nx = dx * inv_r, ny = dy * inv_r;
    const double delta = (bi.rad + bj.rad) - r;
    const double dvx = bi.vx - bj.vx, dvy = bi.vy - bj.vy;
    const double fn = law.Normal(delta, dvx * nx + dvy * ny);
    double ft = 0;
    if constexpr (kFriction) {
      const double ct = dvy * nx - dvx * ny - (bi.rad * bi.om + bj.rad * bj.om);
      ft = law.Tangential(fn, ct, &v.spring[k]);
      b->tq_i[c] = law.Arm(bi.rad, delta) * ft;
      b->tq_j[c] = law.Arm(bj.rad, delta) * ft;
    }
    b->fx[c] = fn * nx - ft * ny;
    b->fy[c] = fn * ny + ft * nx;
    b->delta[c] = delta;
  }
}

namespace {

// vx, vy, om, rad of four grains, one field per register.
struct Quad {
  __m256d vx, vy, om, rad;
};

__attribute__((target("avx2"))) inline Quad LoadQuad(const Body* body, const std::uint32_t* idx,
                                                     const std::uint32_t* k) {
  const __m256d r0 = _mm256_loadu_pd(&body[idx[k[0]]].vx);
  const __m256d r1 = _mm256_loadu_pd(&body[idx[k[1]]].vx);
  const __m256d r2 = _mm256_loadu_pd(&body[idx[k[2]]].vx);
  const __m256d r3 = _mm256_loadu_pd(&body[idx[k[3]]].vx);
  const __m256d t0 = _mm256_unpacklo_pd(r0, r1);  // vx0 vx1 om0 om1
  const __m256d t1 = _mm256_unpackhi_pd(r0, r1);  // vy0 vy1 rad0 rad1
  const __m256d t2 = _mm256_unpacklo_pd(r2, r3);
  const __m256d t3 = _mm256_unpackhi_pd(r2, r3);
  return {_mm256_permute2f128_pd(t0, t2, 0x20), _mm256_permute2f128_pd(t1, t3, 0x20),
          _mm256_permute2f128_pd(t0, t2, 0x31), _mm256_permute2f128_pd(t1, t3, 0x31)};
}

// Line by line the scalar law above, four pairs per register; returns the pairs done.
template <bool kFriction>
__attribute__((target("avx2"))) std::size_t Avx2Quads(const ContactLaw& law, const PairView& v,
                                                      TouchBlock* b) {
  const __m256d sign = _mm256_set1_pd(-0.0);
  const __m256d one = _mm256_set1_pd(1.0);
  const __m256d kn = _mm256_set1_pd(law.kn), eta_n = _mm256_set1_pd(law.eta_n);
  const __m256d neg_kt = _mm256_set1_pd(-law.kt), kt = _mm256_set1_pd(law.kt);
  const __m256d eta_t = _mm256_set1_pd(law.eta_t), mu = _mm256_set1_pd(law.mu);
  const __m256d dt = _mm256_set1_pd(law.dt), shrink = _mm256_set1_pd(law.arm_shrink);
  std::size_t c = 0;
  for (; c + 4 <= b->n; c += 4) {
    const std::uint32_t* k = &b->k[c];
    const Quad qi = LoadQuad(v.body, v.i, k);
    const Quad qj = LoadQuad(v.body, v.j, k);
    const __m256d dx = _mm256_loadu_pd(&b->dx[c]), dy = _mm256_loadu_pd(&b->dy[c]);
    const __m256d r = _mm256_sqrt_pd(_mm256_loadu_pd(&b->r2[c]));
    const __m256d inv_r = _mm256_div_pd(one, r);
    const __m256d nx = _mm256_mul_pd(dx, inv_r), ny = _mm256_mul_pd(dy, inv_r);
    const __m256d delta = _mm256_sub_pd(_mm256_add_pd(qi.rad, qj.rad), r);
    const __m256d dvx = _mm256_sub_pd(qi.vx, qj.vx), dvy = _mm256_sub_pd(qi.vy, qj.vy);
    const __m256d vn = _mm256_add_pd(_mm256_mul_pd(dvx, nx), _mm256_mul_pd(dvy, ny));
    const __m256d fn = _mm256_sub_pd(_mm256_mul_pd(kn, delta), _mm256_mul_pd(eta_n, vn));
    __m256d ft = _mm256_setzero_pd();
    if constexpr (kFriction) {
      const __m256d ct =
          _mm256_sub_pd(_mm256_sub_pd(_mm256_mul_pd(dvy, nx), _mm256_mul_pd(dvx, ny)),
                        _mm256_add_pd(_mm256_mul_pd(qi.rad, qi.om), _mm256_mul_pd(qj.rad, qj.om)));
      double* s = v.spring;
      const __m256d spring = _mm256_set_pd(s[k[3]], s[k[2]], s[k[1]], s[k[0]]);
      __m256d ht = _mm256_add_pd(spring, _mm256_mul_pd(ct, dt));
      ft = _mm256_sub_pd(_mm256_mul_pd(neg_kt, ht), _mm256_mul_pd(eta_t, ct));
      const __m256d cap = _mm256_mul_pd(mu, _mm256_andnot_pd(sign, fn));
      const __m256d slip = _mm256_cmp_pd(_mm256_andnot_pd(sign, ft), cap, _CMP_GT_OQ);
      const __m256d ft_cap =
          _mm256_or_pd(_mm256_andnot_pd(sign, cap), _mm256_and_pd(sign, ft));  // copysign
      const __m256d ht_cap =
          _mm256_div_pd(_mm256_xor_pd(sign, _mm256_add_pd(ft_cap, _mm256_mul_pd(eta_t, ct))), kt);
      ft = _mm256_blendv_pd(ft, ft_cap, slip);
      ht = _mm256_blendv_pd(ht, ht_cap, slip);
      alignas(32) double hs[4];
      _mm256_store_pd(hs, ht);
      for (int q = 0; q < 4; ++q) s[k[q]] = hs[q];
      _mm256_storeu_pd(&b->tq_i[c],
                       _mm256_mul_pd(_mm256_sub_pd(qi.rad, _mm256_mul_pd(shrink, delta)), ft));
      _mm256_storeu_pd(&b->tq_j[c],
                       _mm256_mul_pd(_mm256_sub_pd(qj.rad, _mm256_mul_pd(shrink, delta)), ft));
    }
    _mm256_storeu_pd(&b->fx[c], _mm256_sub_pd(_mm256_mul_pd(fn, nx), _mm256_mul_pd(ft, ny)));
    _mm256_storeu_pd(&b->fy[c], _mm256_add_pd(_mm256_mul_pd(fn, ny), _mm256_mul_pd(ft, nx)));
    _mm256_storeu_pd(&b->delta[c], delta);
  }
  return c;
}

}  // namespace

template <bool kFriction>
void LawAvx2(const ContactLaw& law, const PairView& v, TouchBlock* b) {
  LawScalar<kFriction>(law, v, b, Avx2Quads<kFriction>(law, v, b));
}

template void LawScalar<false>(const ContactLaw&, const PairView&, TouchBlock*, std::size_t);
template void LawScalar<true>(const ContactLaw&, const PairView&, TouchBlock*, std::size_t);
template void LawAvx2<false>(const ContactLaw&, const PairView&, TouchBlock*);
template void LawAvx2<true>(const ContactLaw&, const PairView&, TouchBlock*);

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
