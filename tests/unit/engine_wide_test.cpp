// The four-lane type of the force kernel (engine/src/wide.h): its Scalar and AVX2 builds agree
// bit for bit with each other and with plain double arithmetic on edge values (signed zeros,
// infinities, subnormals, NaN), for the arithmetic, copysign and select as for the layout
// operations.
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "wide.h"

namespace dem::wide {
namespace {

constexpr int kOps = 18;

struct Results {
  double op[kOps][kLanes];
  int bits[2];
  double compressed[kLanes];
  std::uint32_t index[kLanes];
  std::uint32_t picked[kLanes];
  double scattered[2 * kLanes];
  double rows[kLanes][2];
};

// The text both builds run; compiled for "avx2" like the kernel's (pair_kernel_avx2.cpp), so
// it runs only where the CPU has AVX2.
#pragma GCC push_options
#pragma GCC target("avx2")
template <class W>
void Apply(const double* pa, const double* pb, Results* r) {
  const W a = W::Load(pa), b = W::Load(pb);
  int o = 0;
  (a + b).Store(r->op[o++]);
  (a - b).Store(r->op[o++]);
  (a * b).Store(r->op[o++]);
  (a / b).Store(r->op[o++]);
  (-a).Store(r->op[o++]);
  Sqrt(a).Store(r->op[o++]);
  Abs(a).Store(r->op[o++]);
  CopySign(a, b).Store(r->op[o++]);
  Select(a < b, a, b).Store(r->op[o++]);
  Select(a > b, a, b).Store(r->op[o++]);
  Select(a < b, a, W(0.0)).Store(r->op[o++]);
  SubAdd(a, b).Store(r->op[o++]);
  SwapLanes02(a).Store(r->op[o++]);
  W t0 = a, t1 = b, t2 = a * b, t3 = a - b;
  Transpose(&t0, &t1, &t2, &t3);
  for (W t : {t0, t1, t2, t3}) t.Store(r->op[o++]);
  const std::int8_t images[kLanes] = {-1, 0, 1, -128};
  W::FromInt8(images).Store(r->op[o++]);
  r->bits[0] = Bits(a < b);
  r->bits[1] = Bits(a > b);
  for (double& c : r->compressed) c = 0;
  StoreCompressed(a, r->bits[0], r->compressed);
  const std::uint32_t ids[kLanes] = {7, 3, 9, 1};
  W::StoreCompressed(ids, r->bits[0], r->picked);
  W::StoreCompressedIndex(100, r->bits[0], r->index);
  const std::uint32_t where[kLanes] = {6, 0, 3, 5};
  for (double& s : r->scattered) s = 0;
  const std::uint32_t slots[kLanes] = {7, 3, 5, 1};
  Scatter(W::Gather(pa, where), r->scattered, slots, 3);
  const double* from[kLanes] = {pa, pb + 1, pa + 2, pb};
  W c0, c1;
  LoadRows2(from, &c0, &c1);
  double* to[kLanes] = {r->rows[0], r->rows[1], r->rows[2], r->rows[3]};
  StoreRows2(c1, c0, to);
}
void ApplyAvx2(const double* a, const double* b, Results* r) {
  Apply<Avx2>(a, b, r);
}
void ApplyScalar(const double* a, const double* b, Results* r) {
  Apply<Scalar>(a, b, r);
}
#pragma GCC pop_options

std::uint64_t Bits64(double v) {
  return std::bit_cast<std::uint64_t>(v);
}

// What each lane of op[0..10] must be, from plain double arithmetic.
double Expected(int op, double a, double b) {
  switch (op) {
    case 0:
      return a + b;
    case 1:
      return a - b;
    case 2:
      return a * b;
    case 3:
      return a / b;
    case 4:
      return -a;
    case 5:
      return std::sqrt(a);
    case 6:
      return std::abs(a);
    case 7:
      return std::copysign(a, b);
    case 8:
      return a < b ? a : b;
    case 9:
      return a > b ? a : b;
    default:
      return a < b ? a : 0.0;
  }
}

// Equal bits; a NaN of an arithmetic result only as a NaN (which operand's payload survives is
// the compiler's choice of operand order, not the law's), every other result bit for bit.
void ExpectSame(double want, double got, int op, const char* build) {
  if (std::isnan(want) && op <= 5 && op != 4) {
    EXPECT_TRUE(std::isnan(got)) << build << " op " << op;
  } else {
    EXPECT_EQ(Bits64(want), Bits64(got)) << build << " op " << op << ": " << want << " " << got;
  }
}

TEST(Wide, ScalarAndAvx2AgreeWithDoublesOnEdgeValues) {
  if (!__builtin_cpu_supports("avx2")) GTEST_SKIP() << "this CPU has no AVX2";
  const double inf = std::numeric_limits<double>::infinity();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double tiny = std::numeric_limits<double>::denorm_min();
  const std::vector<double> edge = {0.0,  -0.0,  1.5,   -3.25,   inf, -inf, nan,
                                    tiny, -tiny, 1e308, -1e-300, 2.0, 0.1,  -7.0};
  int cases = 0;
  for (std::size_t s = 0; s < edge.size(); ++s) {
    for (std::size_t t = 0; t < edge.size(); ++t) {
      // Four lanes of different pairs, so that a lane mix-up shows.
      double a[2 * kLanes], b[2 * kLanes];
      for (std::size_t q = 0; q < 2 * kLanes; ++q) {
        a[q] = edge[(s + 3 * q) % edge.size()];
        b[q] = edge[(t + 5 * q) % edge.size()];
      }
      Results avx2, scalar;
      ApplyAvx2(a, b, &avx2);
      ApplyScalar(a, b, &scalar);
      for (int op = 0; op <= 10; ++op) {
        for (std::size_t q = 0; q < kLanes; ++q) {
          const double want = Expected(op, a[q], b[q]);
          ExpectSame(want, avx2.op[op][q], op, "avx2");
          ExpectSame(want, scalar.op[op][q], op, "scalar");
        }
      }
      for (int op = 11; op < kOps; ++op) {
        for (std::size_t q = 0; q < kLanes; ++q) {
          const bool nan_sum = op == 11 && std::isnan(scalar.op[op][q]);
          if (nan_sum) {
            EXPECT_TRUE(std::isnan(avx2.op[op][q])) << "op " << op;
          } else {
            EXPECT_EQ(Bits64(scalar.op[op][q]), Bits64(avx2.op[op][q])) << "op " << op << " " << q;
          }
        }
      }
      EXPECT_EQ(Bits64(scalar.op[12][0]), Bits64(a[2]));  // SwapLanes02
      EXPECT_EQ(Bits64(scalar.op[13][1]), Bits64(b[0]));  // Transpose: lane 1 of row 0
      EXPECT_EQ(scalar.op[17][3], -128.0);
      for (int m = 0; m < 2; ++m) EXPECT_EQ(scalar.bits[m], avx2.bits[m]);
      for (int q = 0, o = 0; q < static_cast<int>(kLanes); ++q) {
        if (!((scalar.bits[0] >> q) & 1)) continue;
        EXPECT_EQ(Bits64(scalar.compressed[o]), Bits64(a[q]));
        EXPECT_EQ(Bits64(avx2.compressed[o]), Bits64(a[q]));
        EXPECT_EQ(avx2.index[o], 100u + static_cast<std::uint32_t>(q));
        EXPECT_EQ(scalar.index[o], avx2.index[o]);
        EXPECT_EQ(scalar.picked[o], avx2.picked[o]);
        ++o;
      }
      for (std::size_t q = 0; q < 2 * kLanes; ++q) {
        EXPECT_EQ(Bits64(scalar.scattered[q]), Bits64(avx2.scattered[q])) << q;
      }
      EXPECT_EQ(Bits64(avx2.scattered[7]), Bits64(a[6]));
      for (std::size_t q = 0; q < kLanes; ++q) {
        for (int c = 0; c < 2; ++c) EXPECT_EQ(Bits64(scalar.rows[q][c]), Bits64(avx2.rows[q][c]));
      }
      EXPECT_EQ(Bits64(avx2.rows[1][1]), Bits64(b[1]));  // row 1 came from b + 1, swapped
      ++cases;
    }
  }
  EXPECT_EQ(cases, 196);
}

// The one-lane build: plain double, for the contact reports.
TEST(Wide, DoubleBuildMovesSignsAsTheFourLaneOnes) {
  EXPECT_EQ(Bits64(CopySign(0.0, -0.0)), Bits64(-0.0));
  EXPECT_EQ(Bits64(CopySign(-2.0, 0.0)), Bits64(2.0));
  EXPECT_EQ(Bits64(Abs(-0.0)), Bits64(0.0));
  EXPECT_EQ(Bits64(Select(true, -0.0, 0.0)), Bits64(-0.0));
  EXPECT_EQ(Bits64(Select(false, -0.0, 0.0)), Bits64(0.0));
  const Scalar s = Select(Scalar(1.0) < Scalar(2.0), Scalar(-0.0), Scalar(0.0));
  EXPECT_EQ(Bits64(s.lane[3]), Bits64(-0.0));
}

}  // namespace
}  // namespace dem::wide
