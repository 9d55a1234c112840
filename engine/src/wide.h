// Four doubles, one per lane, in two builds that do the same IEEE operation in every lane:
// wide::Scalar (plain C++, any CPU) and wide::Avx2 (one AVX2 register; its functions are compiled
// for the "avx2" target, so call them only from code compiled for it, where the CPU has AVX2).
// The force kernel (pair_kernel_text.h) and the contact law (contact_law.h) are written once over
// this type; plain double is a third, one-lane build (Sqrt, Abs, CopySign, Select below) for
// code that takes one contact at a time, such as the contact reports.
//
// Same bits in both builds: + - * / and sqrt are correctly rounded in every lane, no operation
// is contracted (no FMA: the engine builds with -ffp-contract=off and "avx2" does not imply
// "fma"), and Abs, CopySign, unary minus and Select move bits only (signed zeros and NaNs pass
// as they are). Comparisons are ordered: a NaN lane compares false.
//
// Besides the arithmetic: the layout operations the kernel needs to move four records in and
// out of lanes (rows of adjacent doubles transposed into lanes and back, a gather and a scatter
// by index, the compression of the lanes a mask selects to the front of an array).
#pragma once

#include <immintrin.h>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <utility>

namespace dem::wide {

constexpr int kLanes = 4;

// --- plain double: the one-lane build --------------------------------------------------------

inline double Sqrt(double a) {
  return std::sqrt(a);
}
inline double Abs(double a) {
  return std::abs(a);
}
// The magnitude of mag with the sign of sign.
inline double CopySign(double mag, double sign) {
  return std::copysign(mag, sign);
}
inline double Select(bool m, double if_set, double if_clear) {
  return m ? if_set : if_clear;
}

// --- Scalar -----------------------------------------------------------------------------------

struct ScalarMask {
  bool lane[kLanes];
};

struct Scalar {
  using Mask = ScalarMask;
  double lane[kLanes];

  Scalar() = default;
  explicit Scalar(double x) : lane{x, x, x, x} {}
  static Scalar Load(const double* p) { return {p[0], p[1], p[2], p[3]}; }
  // Four small integers as doubles.
  static Scalar FromInt8(const std::int8_t* p) { return Scalar(p[0], p[1], p[2], p[3]); }
  static Scalar Gather(const double* base, const std::uint32_t* idx) {
    return {base[idx[0]], base[idx[1]], base[idx[2]], base[idx[3]]};
  }
  Scalar(double a, double b, double c, double d) : lane{a, b, c, d} {}
  void Store(double* p) const {
    for (int q = 0; q < kLanes; ++q) p[q] = lane[q];
  }
  // As StoreCompressed below for four indices, and for first + q in lane q.
  static void StoreCompressed(const std::uint32_t* src, int bits, std::uint32_t* dst) {
    int o = 0;
    for (int q = 0; q < kLanes; ++q) {
      dst[o] = src[q];
      o += (bits >> q) & 1;
    }
  }
  static void StoreCompressedIndex(std::uint32_t first, int bits, std::uint32_t* dst) {
    int o = 0;
    for (int q = 0; q < kLanes; ++q) {
      dst[o] = first + static_cast<std::uint32_t>(q);
      o += (bits >> q) & 1;
    }
  }
};

template <class F>
inline Scalar Map(Scalar a, Scalar b, F f) {
  Scalar r;
  for (int q = 0; q < kLanes; ++q) r.lane[q] = f(a.lane[q], b.lane[q]);
  return r;
}
inline Scalar operator+(Scalar a, Scalar b) {
  return Map(a, b, [](double x, double y) { return x + y; });
}
inline Scalar operator-(Scalar a, Scalar b) {
  return Map(a, b, [](double x, double y) { return x - y; });
}
inline Scalar operator*(Scalar a, Scalar b) {
  return Map(a, b, [](double x, double y) { return x * y; });
}
inline Scalar operator/(Scalar a, Scalar b) {
  return Map(a, b, [](double x, double y) { return x / y; });
}
inline Scalar operator-(Scalar a) {
  return Map(a, a, [](double x, double) { return -x; });
}
inline Scalar Sqrt(Scalar a) {
  return Map(a, a, [](double x, double) { return std::sqrt(x); });
}
inline Scalar Abs(Scalar a) {
  return Map(a, a, [](double x, double) { return std::abs(x); });
}
inline Scalar CopySign(Scalar mag, Scalar sign) {
  return Map(mag, sign, [](double x, double y) { return std::copysign(x, y); });
}
inline ScalarMask operator<(Scalar a, Scalar b) {
  ScalarMask m;
  for (int q = 0; q < kLanes; ++q) m.lane[q] = a.lane[q] < b.lane[q];
  return m;
}
inline ScalarMask operator>(Scalar a, Scalar b) {
  return b < a;
}
inline Scalar Select(ScalarMask m, Scalar if_set, Scalar if_clear) {
  Scalar r;
  for (int q = 0; q < kLanes; ++q) r.lane[q] = m.lane[q] ? if_set.lane[q] : if_clear.lane[q];
  return r;
}
// Bit q set where lane q is.
inline int Bits(ScalarMask m) {
  int bits = 0;
  for (int q = 0; q < kLanes; ++q) bits |= m.lane[q] << q;
  return bits;
}
// Lanes 0 and 2 a - b, lanes 1 and 3 a + b.
inline Scalar SubAdd(Scalar a, Scalar b) {
  return {a.lane[0] - b.lane[0], a.lane[1] + b.lane[1], a.lane[2] - b.lane[2],
          a.lane[3] + b.lane[3]};
}
inline Scalar SwapLanes02(Scalar a) {
  return {a.lane[2], a.lane[1], a.lane[0], a.lane[3]};
}
// Four by four: lane q of row r becomes lane r of row q.
inline void Transpose(Scalar* r0, Scalar* r1, Scalar* r2, Scalar* r3) {
  Scalar* row[kLanes] = {r0, r1, r2, r3};
  for (int a = 0; a < kLanes; ++a) {
    for (int b = a + 1; b < kLanes; ++b) std::swap(row[a]->lane[b], row[b]->lane[a]);
  }
}
// c0 lane q = row[q][0], c1 lane q = row[q][1].
inline void LoadRows2(const double* const row[kLanes], Scalar* c0, Scalar* c1) {
  for (int q = 0; q < kLanes; ++q) {
    c0->lane[q] = row[q][0];
    c1->lane[q] = row[q][1];
  }
}
inline void StoreRows2(Scalar c0, Scalar c1, double* const row[kLanes]) {
  for (int q = 0; q < kLanes; ++q) {
    row[q][0] = c0.lane[q];
    row[q][1] = c1.lane[q];
  }
}
// Stores the lanes q < lanes at base[idx[q]].
inline void Scatter(Scalar a, double* base, const std::uint32_t* idx, int lanes) {
  for (int q = 0; q < lanes; ++q) base[idx[q]] = a.lane[q];
}
// Stores the lanes that bits selects, in order, from dst on; dst has room for four, as every
// lane is written (and overwritten by the next unless selected): no branch on the mask, which
// is as unpredictable as the contacts.
inline void StoreCompressed(Scalar a, int bits, double* dst) {
  int o = 0;
  for (int q = 0; q < kLanes; ++q) {
    dst[o] = a.lane[q];
    o += (bits >> q) & 1;
  }
}
// --- Avx2 -------------------------------------------------------------------------------------

#define DEM_AVX2 [[gnu::always_inline, gnu::target("avx2")]] inline

// For each 4-bit mask, the lanes it selects in order: as 32-bit lane numbers and as the pairs of
// 32-bit halves that move those doubles to the front.
struct Compression {
  std::int32_t lane[16][kLanes];
  std::int32_t half[16][2 * kLanes];
};
constexpr Compression MakeCompression() {
  Compression t{};
  for (int m = 0; m < 16; ++m) {
    int o = 0;
    for (int q = 0; q < kLanes; ++q) {
      if ((m >> q) & 1) {
        t.lane[m][o] = q;
        t.half[m][2 * o] = 2 * q;
        t.half[m][2 * o + 1] = 2 * q + 1;
        ++o;
      }
    }
  }
  return t;
}
inline constexpr Compression kCompression = MakeCompression();

struct Avx2Mask {
  __m256d v;  // every bit of a lane set or clear
};

struct Avx2 {
  using Mask = Avx2Mask;
  __m256d v;

  Avx2() = default;
  DEM_AVX2 explicit Avx2(double x) : v(_mm256_set1_pd(x)) {}
  DEM_AVX2 explicit Avx2(__m256d x) : v(x) {}
  DEM_AVX2 static Avx2 Load(const double* p) { return Avx2(_mm256_loadu_pd(p)); }
  DEM_AVX2 static Avx2 FromInt8(const std::int8_t* p) {
    std::int32_t four;
    std::memcpy(&four, p, sizeof four);
    return Avx2(_mm256_cvtepi32_pd(_mm_cvtepi8_epi32(_mm_cvtsi32_si128(four))));
  }
  DEM_AVX2 static Avx2 Gather(const double* base, const std::uint32_t* idx) {
    return Avx2(_mm256_set_pd(base[idx[3]], base[idx[2]], base[idx[1]], base[idx[0]]));
  }
  DEM_AVX2 void Store(double* p) const { _mm256_storeu_pd(p, v); }
  DEM_AVX2 static void StoreCompressed(const std::uint32_t* src, int bits, std::uint32_t* dst) {
    const __m128i lane = _mm_loadu_si128(reinterpret_cast<const __m128i*>(kCompression.lane[bits]));
    _mm_storeu_ps(reinterpret_cast<float*>(dst),
                  _mm_permutevar_ps(_mm_loadu_ps(reinterpret_cast<const float*>(src)), lane));
  }
  DEM_AVX2 static void StoreCompressedIndex(std::uint32_t first, int bits, std::uint32_t* dst) {
    const __m128i lane = _mm_loadu_si128(reinterpret_cast<const __m128i*>(kCompression.lane[bits]));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(dst),
                     _mm_add_epi32(_mm_set1_epi32(static_cast<std::int32_t>(first)), lane));
  }
};

DEM_AVX2 Avx2 operator+(Avx2 a, Avx2 b) {
  return Avx2(_mm256_add_pd(a.v, b.v));
}
DEM_AVX2 Avx2 operator-(Avx2 a, Avx2 b) {
  return Avx2(_mm256_sub_pd(a.v, b.v));
}
DEM_AVX2 Avx2 operator*(Avx2 a, Avx2 b) {
  return Avx2(_mm256_mul_pd(a.v, b.v));
}
DEM_AVX2 Avx2 operator/(Avx2 a, Avx2 b) {
  return Avx2(_mm256_div_pd(a.v, b.v));
}
DEM_AVX2 Avx2 operator-(Avx2 a) {
  return Avx2(_mm256_xor_pd(_mm256_set1_pd(-0.0), a.v));
}
DEM_AVX2 Avx2 Sqrt(Avx2 a) {
  return Avx2(_mm256_sqrt_pd(a.v));
}
DEM_AVX2 Avx2 Abs(Avx2 a) {
  return Avx2(_mm256_andnot_pd(_mm256_set1_pd(-0.0), a.v));
}
DEM_AVX2 Avx2 CopySign(Avx2 mag, Avx2 sign) {
  const __m256d s = _mm256_set1_pd(-0.0);
  return Avx2(_mm256_or_pd(_mm256_andnot_pd(s, mag.v), _mm256_and_pd(s, sign.v)));
}
DEM_AVX2 Avx2Mask operator<(Avx2 a, Avx2 b) {
  return {_mm256_cmp_pd(a.v, b.v, _CMP_LT_OQ)};
}
DEM_AVX2 Avx2Mask operator>(Avx2 a, Avx2 b) {
  return {_mm256_cmp_pd(a.v, b.v, _CMP_GT_OQ)};
}
DEM_AVX2 Avx2 Select(Avx2Mask m, Avx2 if_set, Avx2 if_clear) {
  return Avx2(_mm256_blendv_pd(if_clear.v, if_set.v, m.v));
}
DEM_AVX2 int Bits(Avx2Mask m) {
  return _mm256_movemask_pd(m.v);
}
DEM_AVX2 Avx2 SubAdd(Avx2 a, Avx2 b) {
  return Avx2(_mm256_addsub_pd(a.v, b.v));
}
DEM_AVX2 Avx2 SwapLanes02(Avx2 a) {
  return Avx2(_mm256_permute4x64_pd(a.v, 0xC6));
}
DEM_AVX2 void Transpose(Avx2* r0, Avx2* r1, Avx2* r2, Avx2* r3) {
  const __m256d a = _mm256_unpacklo_pd(r0->v, r1->v);  // 00 10 02 12
  const __m256d b = _mm256_unpackhi_pd(r0->v, r1->v);  // 01 11 03 13
  const __m256d c = _mm256_unpacklo_pd(r2->v, r3->v);  // 20 30 22 32
  const __m256d d = _mm256_unpackhi_pd(r2->v, r3->v);  // 21 31 23 33
  r0->v = _mm256_permute2f128_pd(a, c, 0x20);
  r1->v = _mm256_permute2f128_pd(b, d, 0x20);
  r2->v = _mm256_permute2f128_pd(a, c, 0x31);
  r3->v = _mm256_permute2f128_pd(b, d, 0x31);
}
DEM_AVX2 void LoadRows2(const double* const row[kLanes], Avx2* c0, Avx2* c1) {
  // Rows 0 and 2 in one register, 1 and 3 in another: unpacking gives column 0 and column 1.
  const __m256d r02 =
      _mm256_insertf128_pd(_mm256_castpd128_pd256(_mm_loadu_pd(row[0])), _mm_loadu_pd(row[2]), 1);
  const __m256d r13 =
      _mm256_insertf128_pd(_mm256_castpd128_pd256(_mm_loadu_pd(row[1])), _mm_loadu_pd(row[3]), 1);
  c0->v = _mm256_unpacklo_pd(r02, r13);
  c1->v = _mm256_unpackhi_pd(r02, r13);
}
DEM_AVX2 void StoreRows2(Avx2 c0, Avx2 c1, double* const row[kLanes]) {
  const __m256d r02 = _mm256_unpacklo_pd(c0.v, c1.v);
  const __m256d r13 = _mm256_unpackhi_pd(c0.v, c1.v);
  _mm_storeu_pd(row[0], _mm256_castpd256_pd128(r02));
  _mm_storeu_pd(row[1], _mm256_castpd256_pd128(r13));
  _mm_storeu_pd(row[2], _mm256_extractf128_pd(r02, 1));
  _mm_storeu_pd(row[3], _mm256_extractf128_pd(r13, 1));
}
DEM_AVX2 void Scatter(Avx2 a, double* base, const std::uint32_t* idx, int lanes) {
  alignas(32) double lane[kLanes];
  _mm256_store_pd(lane, a.v);
  for (int q = 0; q < lanes; ++q) base[idx[q]] = lane[q];
}

// These write all four lanes at dst, the selected ones first.
DEM_AVX2 void StoreCompressed(Avx2 a, int bits, double* dst) {
  const __m256i half =
      _mm256_loadu_si256(reinterpret_cast<const __m256i*>(kCompression.half[bits]));
  _mm256_storeu_pd(dst, _mm256_castps_pd(_mm256_permutevar8x32_ps(_mm256_castpd_ps(a.v), half)));
}
#undef DEM_AVX2

}  // namespace dem::wide
