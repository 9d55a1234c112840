#include "pair_kernel.h"

#include <immintrin.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstddef>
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

template <bool kFriction, bool kKeep>
void LawAddScalar(const ContactLaw& law, const PairView& v, TouchBlock* b, std::size_t from,
                  Load* load) {
  for (std::size_t c = from; c < b->n; ++c) {
    const std::size_t k = b->k[c];
    const Body& bi = v.body[b->i[c]];
    const Body& bj = v.body[b->j[c]];
    const double dx = b->dx[c], dy = b->dy[c];
    const double r = std::sqrt(b->r2[c]);
    const double inv_r = 1.0 / r;
    const double nx = dx * inv_r, ny = dy * inv_r;
    const double delta = (bi.rad + bj.rad) - r;
    const double dvx = bi.vx - bj.vx, dvy = bi.vy - bj.vy;
    const double fn = law.Normal(delta, dvx * nx + dvy * ny);
    double ft = 0, tq_i = 0, tq_j = 0;
    if constexpr (kFriction) {
      const double ct = dvy * nx - dvx * ny - (bi.rad * bi.om + bj.rad * bj.om);
      ft = law.Tangential(fn, ct, &v.spring[k]);
      tq_i = law.Arm(bi.rad, delta) * ft;
      tq_j = law.Arm(bj.rad, delta) * ft;
    }
    const double fx = fn * nx - ft * ny;
    const double fy = fn * ny + ft * nx;
    if constexpr (kKeep) {
      b->load[c] = {tq_i, fx, tq_j, fy};
      b->delta[c] = delta;
    }
    Load& li = load[b->i[c]];
    Load& lj = load[b->j[c]];
    if constexpr (kFriction) {
      li.tq -= tq_i;
      lj.tq -= tq_j;
    }
    li.fx += fx;
    li.fy += fy;
    lj.fx -= fx;
    lj.fy -= fy;
  }
}

double IntegrateScalar(double dt, const double* inv_mass, const double* inv_inertia,
                       const double* x_ref, const double* y_ref, Load* load, Body* body,
                       std::size_t n) {
  double max_d2 = 0;
  for (std::size_t k = 0; k < n; ++k) {
    Body& b = body[k];
    const Load l = load[k];
    load[k] = Load{0, 0, 0, 0};
    const double vx = b.vx + l.fx * inv_mass[k] * dt;
    const double vy = b.vy + l.fy * inv_mass[k] * dt;
    b.om += l.tq * inv_inertia[k] * dt;
    const double x = b.x + vx * dt;
    const double y = b.y + vy * dt;
    b.vx = vx;
    b.vy = vy;
    b.x = x;
    b.y = y;
    const double ddx = x - x_ref[k], ddy = y - y_ref[k];
    max_d2 = std::max(max_d2, ddx * ddx + ddy * ddy);
  }
  return max_d2;
}

namespace {

// vx, vy, om, rad of four grains, one field per register.
struct Quad {
  __m256d vx, vy, om, rad;
};

__attribute__((target("avx2"))) inline Quad LoadQuad(const Body* body, const std::uint32_t* idx) {
  const __m256d r0 = _mm256_loadu_pd(&body[idx[0]].vx);
  const __m256d r1 = _mm256_loadu_pd(&body[idx[1]].vx);
  const __m256d r2 = _mm256_loadu_pd(&body[idx[2]].vx);
  const __m256d r3 = _mm256_loadu_pd(&body[idx[3]].vx);
  const __m256d t0 = _mm256_unpacklo_pd(r0, r1);  // vx0 vx1 om0 om1
  const __m256d t1 = _mm256_unpackhi_pd(r0, r1);  // vy0 vy1 rad0 rad1
  const __m256d t2 = _mm256_unpacklo_pd(r2, r3);
  const __m256d t3 = _mm256_unpackhi_pd(r2, r3);
  return {_mm256_permute2f128_pd(t0, t2, 0x20), _mm256_permute2f128_pd(t1, t3, 0x20),
          _mm256_permute2f128_pd(t0, t2, 0x31), _mm256_permute2f128_pd(t1, t3, 0x31)};
}

// For each 4-bit touch mask, the lanes that touch in order: as 32-bit lane numbers and as the
// pairs of 32-bit halves that move those doubles to the front.
struct Compress {
  std::int32_t lane[16][4];
  std::int32_t half[16][8];
};

constexpr Compress MakeCompress() {
  Compress t{};
  for (int m = 0; m < 16; ++m) {
    int q = 0;
    for (int l = 0; l < 4; ++l) {
      if ((m >> l) & 1) {
        t.lane[m][q] = l;
        t.half[m][2 * q] = 2 * l;
        t.half[m][2 * q + 1] = 2 * l + 1;
        ++q;
      }
    }
  }
  return t;
}

constexpr Compress kCompress = MakeCompress();

__attribute__((target("avx2"))) inline __m256d Packed(__m256d v, __m256i half) {
  return _mm256_castps_pd(_mm256_permutevar8x32_ps(_mm256_castpd_ps(v), half));
}

// x0 x1 x2 x3 and y0 y1 y2 y3 of four grains, or om and rad with at = om.
struct Pairs {
  __m256d lo, hi;
};

__attribute__((target("avx2"))) inline Pairs LoadPairs(const Body* const* g, std::size_t at) {
  auto field = [&](int q) { return reinterpret_cast<const double*>(g[q]) + at; };
  // lo hi of grains 0 2 and of grains 1 3: unpacking gives the four lo and the four hi.
  const __m256d g02 = _mm256_insertf128_pd(_mm256_castpd128_pd256(_mm_loadu_pd(field(0))),
                                           _mm_loadu_pd(field(2)), 1);
  const __m256d g13 = _mm256_insertf128_pd(_mm256_castpd128_pd256(_mm_loadu_pd(field(1))),
                                           _mm_loadu_pd(field(3)), 1);
  return {_mm256_unpacklo_pd(g02, g13), _mm256_unpackhi_pd(g02, g13)};
}

// Line by line the scalar touch test of world.cpp for w fours of pairs from k, four pairs per
// register, the fours' operations interleaved; appends the touching pairs to b in order.
template <bool kFriction, int w>
__attribute__((target("avx2"))) inline void Touch(const PairView& v, const std::int8_t* image_x,
                                                  const std::int8_t* image_y, __m256d vlx,
                                                  __m256d vly, std::size_t k, TouchBlock* b) {
  constexpr std::size_t kOm = offsetof(Body, om) / sizeof(double);
  static_assert(offsetof(Body, rad) == offsetof(Body, om) + sizeof(double));
  const Body* bd = v.body;
  __m256d dx[w], dy[w], r2[w], t[w];
  for (int h = 0; h < w; ++h) {
    const std::size_t kh = k + 4 * static_cast<std::size_t>(h);
    const Body* i[4] = {&bd[v.i[kh]], &bd[v.i[kh + 1]], &bd[v.i[kh + 2]], &bd[v.i[kh + 3]]};
    const Body* j[4] = {&bd[v.j[kh]], &bd[v.j[kh + 1]], &bd[v.j[kh + 2]], &bd[v.j[kh + 3]]};
    const Pairs pi = LoadPairs(i, 0), pj = LoadPairs(j, 0);
    const __m256d rad_i = LoadPairs(i, kOm).hi, rad_j = LoadPairs(j, kOm).hi;
    std::int32_t ix, iy;
    std::memcpy(&ix, &image_x[kh], 4);
    std::memcpy(&iy, &image_y[kh], 4);
    const __m256d mx = _mm256_cvtepi32_pd(_mm_cvtepi8_epi32(_mm_cvtsi32_si128(ix)));
    const __m256d my = _mm256_cvtepi32_pd(_mm_cvtepi8_epi32(_mm_cvtsi32_si128(iy)));
    dx[h] = _mm256_add_pd(_mm256_sub_pd(pi.lo, pj.lo), _mm256_mul_pd(mx, vlx));
    dy[h] = _mm256_add_pd(_mm256_sub_pd(pi.hi, pj.hi), _mm256_mul_pd(my, vly));
    r2[h] = _mm256_add_pd(_mm256_mul_pd(dx[h], dx[h]), _mm256_mul_pd(dy[h], dy[h]));
    const __m256d sr = _mm256_add_pd(rad_i, rad_j);
    t[h] = _mm256_cmp_pd(r2[h], _mm256_mul_pd(sr, sr), _CMP_LT_OQ);
  }
  std::size_t nt = b->n;
  for (int h = 0; h < w; ++h) {
    const std::size_t kh = k + 4 * static_cast<std::size_t>(h);
    const int m = _mm256_movemask_pd(t[h]);
    const __m256i half = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(kCompress.half[m]));
    _mm256_storeu_pd(&b->dx[nt], Packed(dx[h], half));
    _mm256_storeu_pd(&b->dy[nt], Packed(dy[h], half));
    _mm256_storeu_pd(&b->r2[nt], Packed(r2[h], half));
    const __m128i lane = _mm_loadu_si128(reinterpret_cast<const __m128i*>(kCompress.lane[m]));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(&b->k[nt]),
                     _mm_add_epi32(_mm_set1_epi32(static_cast<std::int32_t>(kh)), lane));
    _mm_storeu_ps(reinterpret_cast<float*>(&b->i[nt]),
                  _mm_permutevar_ps(_mm_loadu_ps(reinterpret_cast<const float*>(&v.i[kh])), lane));
    _mm_storeu_ps(reinterpret_cast<float*>(&b->j[nt]),
                  _mm_permutevar_ps(_mm_loadu_ps(reinterpret_cast<const float*>(&v.j[kh])), lane));
    nt += static_cast<std::size_t>(__builtin_popcount(static_cast<unsigned>(m)));
    if constexpr (kFriction) {
      _mm256_storeu_pd(&v.spring[kh], _mm256_and_pd(_mm256_loadu_pd(&v.spring[kh]), t[h]));
    }
  }
  b->n = nt;
}

// The touch test over [k0, k1), two fours at a time; returns the first pair not tested.
template <bool kFriction>
__attribute__((target("avx2"))) std::size_t TouchQuads(const PairView& v,
                                                       const std::int8_t* image_x,
                                                       const std::int8_t* image_y, double lx,
                                                       double ly, std::size_t k0, std::size_t k1,
                                                       TouchBlock* b) {
  const __m256d vlx = _mm256_set1_pd(lx), vly = _mm256_set1_pd(ly);
  std::size_t k = k0;
  for (; k + 8 <= k1; k += 8) Touch<kFriction, 2>(v, image_x, image_y, vlx, vly, k, b);
  if (k + 4 <= k1) {
    Touch<kFriction, 1>(v, image_x, image_y, vlx, vly, k, b);
    k += 4;
  }
  return k;
}

// Adds the loads of four pairs into load, in order: a Load is tq fx pad fy and a PairLoad
// tq_i fx tq_j fy, so i's load is an addsub (tq - tq_i, fx + fx, pad - tq_j, fy + fy) and j's
// a sub of the PairLoad with tq_i and tq_j swapped, each lane the scalar LawAddScalar's operation.
__attribute__((target("avx2"))) inline void AddQuad(__m256d tq_i, __m256d fx, __m256d tq_j,
                                                    __m256d fy, const std::uint32_t* i,
                                                    const std::uint32_t* j, Load* load,
                                                    PairLoad* keep) {
  const __m256d a = _mm256_unpacklo_pd(tq_i, fx);  // tq_i0 fx0 tq_i2 fx2
  const __m256d b = _mm256_unpackhi_pd(tq_i, fx);  // tq_i1 fx1 tq_i3 fx3
  const __m256d c = _mm256_unpacklo_pd(tq_j, fy);  // tq_j0 fy0 tq_j2 fy2
  const __m256d d = _mm256_unpackhi_pd(tq_j, fy);  // tq_j1 fy1 tq_j3 fy3
  const __m256d pl[4] = {_mm256_permute2f128_pd(a, c, 0x20), _mm256_permute2f128_pd(b, d, 0x20),
                         _mm256_permute2f128_pd(a, c, 0x31), _mm256_permute2f128_pd(b, d, 0x31)};
  for (int q = 0; q < 4; ++q) {
    double* li = &load[i[q]].tq;
    _mm256_storeu_pd(li, _mm256_addsub_pd(_mm256_loadu_pd(li), pl[q]));
    double* lj = &load[j[q]].tq;
    _mm256_storeu_pd(lj, _mm256_sub_pd(_mm256_loadu_pd(lj), _mm256_permute4x64_pd(pl[q], 0xC6)));
    if (keep != nullptr) _mm256_storeu_pd(&keep[q].tq_i, pl[q]);
  }
}

// The law's constants, one per lane.
struct LawConsts {
  __m256d sign, one, kn, eta_n, neg_kt, kt, eta_t, mu, dt, shrink;
};

// Line by line the scalar law above for w fours of pairs from c, four pairs per register, the w
// fours' operations interleaved (each is a long chain through sqrt and two divisions), and the
// fours' loads added after, in order.
template <bool kFriction, bool kKeep, int w>
__attribute__((target("avx2"))) inline void LawAdd(const LawConsts& m, const PairView& v,
                                                   TouchBlock* b, Load* load, std::size_t c) {
  Quad qi[w], qj[w];
  __m256d dx[w], dy[w], r[w], spring[w];
  for (int h = 0; h < w; ++h) {
    const std::size_t ch = c + 4 * static_cast<std::size_t>(h);
    qi[h] = LoadQuad(v.body, &b->i[ch]);
    qj[h] = LoadQuad(v.body, &b->j[ch]);
    dx[h] = _mm256_loadu_pd(&b->dx[ch]);
    dy[h] = _mm256_loadu_pd(&b->dy[ch]);
    r[h] = _mm256_sqrt_pd(_mm256_loadu_pd(&b->r2[ch]));
    if constexpr (kFriction) {
      const std::uint32_t* k = &b->k[ch];
      const double* s = v.spring;
      spring[h] = _mm256_set_pd(s[k[3]], s[k[2]], s[k[1]], s[k[0]]);
    }
  }
  __m256d nx[w], ny[w], delta[w], dvx[w], dvy[w], fn[w];
  for (int h = 0; h < w; ++h) {
    const __m256d inv_r = _mm256_div_pd(m.one, r[h]);
    nx[h] = _mm256_mul_pd(dx[h], inv_r);
    ny[h] = _mm256_mul_pd(dy[h], inv_r);
    delta[h] = _mm256_sub_pd(_mm256_add_pd(qi[h].rad, qj[h].rad), r[h]);
    dvx[h] = _mm256_sub_pd(qi[h].vx, qj[h].vx);
    dvy[h] = _mm256_sub_pd(qi[h].vy, qj[h].vy);
  }
  for (int h = 0; h < w; ++h) {
    const __m256d vn = _mm256_add_pd(_mm256_mul_pd(dvx[h], nx[h]), _mm256_mul_pd(dvy[h], ny[h]));
    fn[h] = _mm256_sub_pd(_mm256_mul_pd(m.kn, delta[h]), _mm256_mul_pd(m.eta_n, vn));
  }
  __m256d ft[w], tq_i[w], tq_j[w];
  for (int h = 0; h < w; ++h) {
    ft[h] = _mm256_setzero_pd();
    tq_i[h] = _mm256_setzero_pd();
    tq_j[h] = _mm256_setzero_pd();
  }
  if constexpr (kFriction) {
    __m256d ct[w], ht[w], slip[w], ft_cap[w];
    for (int h = 0; h < w; ++h) {
      ct[h] = _mm256_sub_pd(
          _mm256_sub_pd(_mm256_mul_pd(dvy[h], nx[h]), _mm256_mul_pd(dvx[h], ny[h])),
          _mm256_add_pd(_mm256_mul_pd(qi[h].rad, qi[h].om), _mm256_mul_pd(qj[h].rad, qj[h].om)));
      ht[h] = _mm256_add_pd(spring[h], _mm256_mul_pd(ct[h], m.dt));
      ft[h] = _mm256_sub_pd(_mm256_mul_pd(m.neg_kt, ht[h]), _mm256_mul_pd(m.eta_t, ct[h]));
    }
    for (int h = 0; h < w; ++h) {
      const __m256d cap = _mm256_mul_pd(m.mu, _mm256_andnot_pd(m.sign, fn[h]));
      slip[h] = _mm256_cmp_pd(_mm256_andnot_pd(m.sign, ft[h]), cap, _CMP_GT_OQ);
      ft_cap[h] =
          _mm256_or_pd(_mm256_andnot_pd(m.sign, cap), _mm256_and_pd(m.sign, ft[h]));  // copysign
    }
    for (int h = 0; h < w; ++h) {
      const __m256d ht_cap = _mm256_div_pd(
          _mm256_xor_pd(m.sign, _mm256_add_pd(ft_cap[h], _mm256_mul_pd(m.eta_t, ct[h]))), m.kt);
      ft[h] = _mm256_blendv_pd(ft[h], ft_cap[h], slip[h]);
      ht[h] = _mm256_blendv_pd(ht[h], ht_cap, slip[h]);
    }
    for (int h = 0; h < w; ++h) {
      const std::uint32_t* k = &b->k[c + 4 * static_cast<std::size_t>(h)];
      alignas(32) double hs[4];
      _mm256_store_pd(hs, ht[h]);
      for (int q = 0; q < 4; ++q) v.spring[k[q]] = hs[q];
      tq_i[h] = _mm256_mul_pd(_mm256_sub_pd(qi[h].rad, _mm256_mul_pd(m.shrink, delta[h])), ft[h]);
      tq_j[h] = _mm256_mul_pd(_mm256_sub_pd(qj[h].rad, _mm256_mul_pd(m.shrink, delta[h])), ft[h]);
    }
  }
  for (int h = 0; h < w; ++h) {
    const std::size_t ch = c + 4 * static_cast<std::size_t>(h);
    const __m256d fx = _mm256_sub_pd(_mm256_mul_pd(fn[h], nx[h]), _mm256_mul_pd(ft[h], ny[h]));
    const __m256d fy = _mm256_add_pd(_mm256_mul_pd(fn[h], ny[h]), _mm256_mul_pd(ft[h], nx[h]));
    AddQuad(tq_i[h], fx, tq_j[h], fy, &b->i[ch], &b->j[ch], load, kKeep ? &b->load[ch] : nullptr);
    if constexpr (kKeep) _mm256_storeu_pd(&b->delta[ch], delta[h]);
  }
}

// The law and the adding of loads over b's fours of pairs, two fours at a time; returns the
// pairs done.
template <bool kFriction, bool kKeep>
__attribute__((target("avx2"))) std::size_t LawAddQuads(const ContactLaw& law, const PairView& v,
                                                        TouchBlock* b, Load* load) {
  const LawConsts m{_mm256_set1_pd(-0.0),          _mm256_set1_pd(1.0),     _mm256_set1_pd(law.kn),
                    _mm256_set1_pd(law.eta_n),     _mm256_set1_pd(-law.kt), _mm256_set1_pd(law.kt),
                    _mm256_set1_pd(law.eta_t),     _mm256_set1_pd(law.mu),  _mm256_set1_pd(law.dt),
                    _mm256_set1_pd(law.arm_shrink)};
  std::size_t c = 0;
  for (; c + 8 <= b->n; c += 8) LawAdd<kFriction, kKeep, 2>(m, v, b, load, c);
  if (c + 4 <= b->n) {
    LawAdd<kFriction, kKeep, 1>(m, v, b, load, c);
    c += 4;
  }
  return c;
}

// IntegrateScalar for grain k, one register for vx vy om (rad kept); returns x y.
__attribute__((target("avx2"))) inline __m128d Kick(__m256d dt, const double* inv_mass,
                                                    const double* inv_inertia, Load* load,
                                                    Body* body, std::size_t k) {
  double* b = &body[k].x;
  const __m256d v = _mm256_loadu_pd(b + 2);  // vx vy om rad
  // tq fx pad fy to fx fy tq pad.
  const __m256d f = _mm256_permute4x64_pd(_mm256_loadu_pd(&load[k].tq), 0x8D);
  _mm256_storeu_pd(&load[k].tq, _mm256_setzero_pd());
  const __m256d inv =
      _mm256_blend_pd(_mm256_broadcast_sd(&inv_mass[k]), _mm256_broadcast_sd(&inv_inertia[k]), 0xC);
  const __m256d nv =
      _mm256_blend_pd(_mm256_add_pd(v, _mm256_mul_pd(_mm256_mul_pd(f, inv), dt)), v, 0x8);
  _mm256_storeu_pd(b + 2, nv);
  return _mm256_castpd256_pd128(nv);
}

// IntegrateScalar two grains at a time: x y of both in one register.
__attribute__((target("avx2"))) double IntegrateGrains(double dt, const double* inv_mass,
                                                       const double* inv_inertia,
                                                       const double* x_ref, const double* y_ref,
                                                       Load* load, Body* body, std::size_t n) {
  const __m256d vdt = _mm256_set1_pd(dt);
  // Lanes 0 and 2 hold the largest squared displacements of the even and the odd grains, the
  // others copies: _mm256_max_pd(d2, max) is max < d2 ? d2 : max, std::max(max, d2) with its
  // NaNs left out; the largest of non-NaN values does not depend on the order.
  __m256d max_d2 = _mm256_setzero_pd();
  std::size_t k = 0;
  for (; k + 2 <= n; k += 2) {
    const __m128d v0 = Kick(vdt, inv_mass, inv_inertia, load, body, k);
    const __m128d v1 = Kick(vdt, inv_mass, inv_inertia, load, body, k + 1);
    double* b0 = &body[k].x;
    double* b1 = &body[k + 1].x;
    const __m256d xy = _mm256_add_pd(
        _mm256_insertf128_pd(_mm256_castpd128_pd256(_mm_loadu_pd(b0)), _mm_loadu_pd(b1), 1),
        _mm256_mul_pd(_mm256_insertf128_pd(_mm256_castpd128_pd256(v0), v1, 1), vdt));
    _mm_storeu_pd(b0, _mm256_castpd256_pd128(xy));
    _mm_storeu_pd(b1, _mm256_extractf128_pd(xy, 1));
    const __m128d xr = _mm_loadu_pd(&x_ref[k]), yr = _mm_loadu_pd(&y_ref[k]);
    const __m256d ref = _mm256_insertf128_pd(_mm256_castpd128_pd256(_mm_unpacklo_pd(xr, yr)),
                                             _mm_unpackhi_pd(xr, yr), 1);
    const __m256d d = _mm256_sub_pd(xy, ref);
    const __m256d d2 = _mm256_mul_pd(d, d);
    // ddx * ddx + ddy * ddy of both grains.
    max_d2 = _mm256_max_pd(_mm256_hadd_pd(d2, d2), max_d2);
  }
  alignas(32) double lanes[4];
  _mm256_store_pd(lanes, max_d2);
  double out = std::max(lanes[0], lanes[2]);
  if (k < n) {
    const __m128d v = Kick(vdt, inv_mass, inv_inertia, load, body, k);
    Body& b = body[k];
    b.x = b.x + _mm_cvtsd_f64(v) * dt;
    b.y = b.y + _mm_cvtsd_f64(_mm_unpackhi_pd(v, v)) * dt;
    const double ddx = b.x - x_ref[k], ddy = b.y - y_ref[k];
    out = std::max(out, ddx * ddx + ddy * ddy);
  }
  return out;
}

}  // namespace

template <bool kFriction>
std::size_t TouchAvx2(const PairView& v, const std::int8_t* image_x, const std::int8_t* image_y,
                      double lx, double ly, std::size_t k0, std::size_t k1, TouchBlock* b) {
  return TouchQuads<kFriction>(v, image_x, image_y, lx, ly, k0, k1, b);
}

template <bool kFriction, bool kKeep>
std::size_t LawAddAvx2(const ContactLaw& law, const PairView& v, TouchBlock* b, Load* load) {
  return LawAddQuads<kFriction, kKeep>(law, v, b, load);
}

double IntegrateAvx2(double dt, const double* inv_mass, const double* inv_inertia,
                     const double* x_ref, const double* y_ref, Load* load, Body* body,
                     std::size_t n) {
  return IntegrateGrains(dt, inv_mass, inv_inertia, x_ref, y_ref, load, body, n);
}

template void LawAddScalar<false, false>(const ContactLaw&, const PairView&, TouchBlock*,
                                         std::size_t, Load*);
template void LawAddScalar<false, true>(const ContactLaw&, const PairView&, TouchBlock*,
                                        std::size_t, Load*);
template void LawAddScalar<true, false>(const ContactLaw&, const PairView&, TouchBlock*,
                                        std::size_t, Load*);
template void LawAddScalar<true, true>(const ContactLaw&, const PairView&, TouchBlock*, std::size_t,
                                       Load*);
template std::size_t TouchAvx2<false>(const PairView&, const std::int8_t*, const std::int8_t*,
                                      double, double, std::size_t, std::size_t, TouchBlock*);
template std::size_t TouchAvx2<true>(const PairView&, const std::int8_t*, const std::int8_t*,
                                     double, double, std::size_t, std::size_t, TouchBlock*);
template std::size_t LawAddAvx2<false, false>(const ContactLaw&, const PairView&, TouchBlock*,
                                              Load*);
template std::size_t LawAddAvx2<false, true>(const ContactLaw&, const PairView&, TouchBlock*,
                                             Load*);
template std::size_t LawAddAvx2<true, false>(const ContactLaw&, const PairView&, TouchBlock*,
                                             Load*);
template std::size_t LawAddAvx2<true, true>(const ContactLaw&, const PairView&, TouchBlock*, Load*);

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
