// The force kernel's one text, over a four-lane type W of wide.h: the touch test, the contact law
// over the touching pairs and the integrator (pair_kernel.h says what each does). Four pairs (or
// grains) per W, one field per W; the law interleaves w fours, as each is a long chain through a
// square root and two divisions.
//
// Every function that takes or returns a W is inlined: a W never crosses a call, where GCC may
// clear the upper lanes of an AVX2 register on return (vzeroupper).
//
// Templates only: pair_kernel.cpp instantiates them for wide::Scalar, and pair_kernel_avx2.cpp
// for wide::Avx2 with this text compiled for the "avx2" target (see there).
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>

#include "base/assert.h"
#include "contact_law.h"
#include "pair_kernel.h"
#include "wide.h"

namespace dem::kernel::text {

// The lanes a 4-bit mask selects: a table, as a CPU without POPCNT (the scalar build's) would
// call a library function for __builtin_popcount.
inline constexpr std::size_t kSetBits[16] = {0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4};

// The touch test of w fours of pairs from entry k of v, the first of them pair `first` of the
// list, appending the touching ones to b from entry *listed on; the lanes of the last four
// outside valid (a bit per lane) are not listed.
template <class W, bool kFriction, int w>
[[gnu::always_inline]] inline void TouchFours(const PairView& v, std::size_t k, std::uint32_t first,
                                              int valid, TouchBlock* b, std::size_t* listed) {
  const W lx(v.lx), ly(v.ly);
  W dx[w], dy[w], r2[w];
  typename W::Mask touch[w];
  for (int h = 0; h < w; ++h) {
    const std::size_t kh = k + kLanes * static_cast<std::size_t>(h);
    const double* xy_i[kLanes];
    const double* xy_j[kLanes];
    const double* om_i[kLanes];
    const double* om_j[kLanes];
    for (std::size_t q = 0; q < kLanes; ++q) {
      const Body& bi = v.body[v.i[kh + q]];
      const Body& bj = v.body[v.j[kh + q]];
      xy_i[q] = &bi.x;
      xy_j[q] = &bj.x;
      om_i[q] = &bi.om;
      om_j[q] = &bj.om;
    }
    W xi, yi, xj, yj, omega_i, rad_i, omega_j, rad_j;
    LoadRows2(xy_i, &xi, &yi);
    LoadRows2(xy_j, &xj, &yj);
    LoadRows2(om_i, &omega_i, &rad_i);
    LoadRows2(om_j, &omega_j, &rad_j);
    dx[h] = (xi - xj) + W::FromInt8(&v.image_x[kh]) * lx;
    dy[h] = (yi - yj) + W::FromInt8(&v.image_y[kh]) * ly;
    r2[h] = dx[h] * dx[h] + dy[h] * dy[h];
    const W sr = rad_i + rad_j;
    touch[h] = r2[h] < sr * sr;
  }
  for (int h = 0; h < w; ++h) {
    const std::size_t kh = k + kLanes * static_cast<std::size_t>(h);
    const int bits = Bits(touch[h]) & (h == w - 1 ? valid : 0xF);
    const std::size_t n = *listed;
    GS_ASSERT(n + kLanes <= kBlock, "a compressed store of a whole lane group fits the block");
    StoreCompressed(dx[h], bits, &b->dx[n]);
    StoreCompressed(dy[h], bits, &b->dy[n]);
    StoreCompressed(r2[h], bits, &b->r2[n]);
    W::StoreCompressedIndex(first + static_cast<std::uint32_t>(kLanes * h), bits, &b->k[n]);
    W::StoreCompressed(&v.i[kh], bits, &b->i[n]);
    W::StoreCompressed(&v.j[kh], bits, &b->j[n]);
    *listed = n + kSetBits[bits];
    if constexpr (kFriction) {
      Select(touch[h], W::Load(&v.spring[kh]), W(0.0)).Store(&v.spring[kh]);
    }
  }
}

// The last pairs [k, k1) of a list, fewer than four: a copy of them padded with the last one
// goes through the same test, and only their springs come back.
template <class W, bool kFriction>
[[gnu::always_inline]] inline void TouchTail(const PairView& v, std::size_t k, std::size_t k1,
                                             TouchBlock* b, std::size_t* listed) {
  std::uint32_t i[kLanes], j[kLanes];
  std::int8_t image_x[kLanes], image_y[kLanes];
  double spring[kLanes];
  for (std::size_t q = 0; q < kLanes; ++q) {
    const std::size_t from = std::min(k + q, k1 - 1);
    i[q] = v.i[from];
    j[q] = v.j[from];
    image_x[q] = v.image_x[from];
    image_y[q] = v.image_y[from];
    spring[q] = v.spring[from];
  }
  const PairView four{i, j, image_x, image_y, spring, v.body, v.lx, v.ly};
  const int valid = (1 << (k1 - k)) - 1;
  TouchFours<W, kFriction, 1>(four, 0, static_cast<std::uint32_t>(k), valid, b, listed);
  if constexpr (kFriction) {
    for (std::size_t q = 0; k + q < k1; ++q) v.spring[k + q] = spring[q];
  }
}

template <class W, bool kFriction>
void Touch(const PairView& view, std::size_t k0, std::size_t k1, TouchBlock* b) {
  GS_ASSERT(k1 - k0 <= kBlock, "a touch block covers at most kBlock listed pairs");
  // Local copies, which the compiler keeps in registers: the stores into b could alias them.
  const PairView v = view;
  std::size_t listed = 0;
  std::size_t k = k0;
  for (; k + 2 * kLanes <= k1; k += 2 * kLanes) {
    TouchFours<W, kFriction, 2>(v, k, static_cast<std::uint32_t>(k), 0xF, b, &listed);
  }
  if (k + kLanes <= k1) {
    TouchFours<W, kFriction, 1>(v, k, static_cast<std::uint32_t>(k), 0xF, b, &listed);
    k += kLanes;
  }
  if (k < k1) TouchTail<W, kFriction>(v, k, k1, b, &listed);
  b->n = listed;
  b->Pad();
}

// Adds the loads of four pairs (lanes < lanes of them) into v's loads, in order: a Load is
// tq fx pad fy and a PairLoad tq_i fx tq_j fy, so i's load gets a SubAdd (tq - tq_i, fx + fx,
// pad - tq_j, fy + fy) and j's the PairLoad with tq_i and tq_j swapped subtracted.
template <class W>
[[gnu::always_inline]] inline void AddLoads(W tq_i, W fx, W tq_j, W fy, const std::uint32_t* i,
                                            const std::uint32_t* j, const LawView& v, int lanes,
                                            PairLoad* keep) {
  Transpose(&tq_i, &fx, &tq_j, &fy);
  const W pair[kLanes] = {tq_i, fx, tq_j, fy};
  for (int q = 0; q < lanes; ++q) {
    double* li = &v.load_i[i[q]].tq;
    SubAdd(W::Load(li), pair[q]).Store(li);
    double* lj = &v.load_j[j[q]].tq;
    (W::Load(lj) - SwapLanes02(pair[q])).Store(lj);
  }
  if (keep != nullptr) {
    for (std::size_t q = 0; q < kLanes; ++q) pair[q].Store(&keep[q].tq_i);
  }
}

// vx vy om rad of four bodies, one field per W.
template <class W>
struct Motion {
  W vx, vy, om, rad;
};
template <class W>
[[gnu::always_inline]] inline Motion<W> LoadMotion(const Body* body, const std::uint32_t* idx) {
  Motion<W> m{W::Load(&body[idx[0]].vx), W::Load(&body[idx[1]].vx), W::Load(&body[idx[2]].vx),
              W::Load(&body[idx[3]].vx)};
  Transpose(&m.vx, &m.vy, &m.om, &m.rad);
  return m;
}

// The law for w fours of b's pairs from c, the last four with `lanes` pairs of its own (the
// rest stand-ins of the padding), their loads added after, in order.
template <class W, bool kFriction, bool kKeep, Normal kNormal, int w>
[[gnu::always_inline]] inline void LawFours(const ContactLaw<W>& law, const LawView& v,
                                            TouchBlock* b, std::size_t c, int lanes) {
  Motion<W> mi[w], mj[w];
  W dx[w], dy[w], r[w], spring[w];
  for (int h = 0; h < w; ++h) {
    const std::size_t ch = c + kLanes * static_cast<std::size_t>(h);
    mi[h] = LoadMotion<W>(v.body_i, &b->i[ch]);
    mj[h] = LoadMotion<W>(v.body_j, &b->j[ch]);
    dx[h] = W::Load(&b->dx[ch]);
    dy[h] = W::Load(&b->dy[ch]);
    r[h] = Sqrt(W::Load(&b->r2[ch]));
    if constexpr (kFriction) spring[h] = W::Gather(v.spring, &b->k[ch]);
  }
  W nx[w], ny[w], delta[w], dvx[w], dvy[w], fn[w];
  for (int h = 0; h < w; ++h) {
    if constexpr (kNormal == Normal::kTimesReciprocal) {
      const W inv_r = W(1.0) / r[h];
      nx[h] = dx[h] * inv_r;
      ny[h] = dy[h] * inv_r;
    } else {
      nx[h] = dx[h] / r[h];
      ny[h] = dy[h] / r[h];
    }
    delta[h] = (mi[h].rad + mj[h].rad) - r[h];
    dvx[h] = mi[h].vx - mj[h].vx;
    dvy[h] = mi[h].vy - mj[h].vy;
  }
  for (int h = 0; h < w; ++h) fn[h] = law.Normal(delta[h], dvx[h] * nx[h] + dvy[h] * ny[h]);
  W ft[w], tq_i[w], tq_j[w];
  for (int h = 0; h < w; ++h) ft[h] = tq_i[h] = tq_j[h] = W(0.0);
  if constexpr (kFriction) {
    for (int h = 0; h < w; ++h) {
      const W ct =
          (dvy[h] * nx[h] - dvx[h] * ny[h]) - (mi[h].rad * mi[h].om + mj[h].rad * mj[h].om);
      ft[h] = law.Tangential(fn[h], ct, &spring[h]);
    }
    for (int h = 0; h < w; ++h) {
      const std::size_t ch = c + kLanes * static_cast<std::size_t>(h);
      Scatter(spring[h], v.spring, &b->k[ch], h == w - 1 ? lanes : kLanes);
      tq_i[h] = law.Arm(mi[h].rad, delta[h]) * ft[h];
      tq_j[h] = law.Arm(mj[h].rad, delta[h]) * ft[h];
    }
  }
  for (int h = 0; h < w; ++h) {
    const std::size_t ch = c + kLanes * static_cast<std::size_t>(h);
    const W fx = fn[h] * nx[h] - ft[h] * ny[h];
    const W fy = fn[h] * ny[h] + ft[h] * nx[h];
    AddLoads(tq_i[h], fx, tq_j[h], fy, &b->i[ch], &b->j[ch], v, h == w - 1 ? lanes : kLanes,
             kKeep ? &b->load[ch] : nullptr);
    if constexpr (kKeep) delta[h].Store(&b->delta[ch]);
  }
}

template <class W, bool kFriction, bool kKeep, Normal kNormal>
void LawAdd(const ContactParams& contact, double dt, const LawView& v, TouchBlock* b) {
  GS_ASSERT(b->Padded() <= kBlock, "the padded block fits its arrays");
  const ContactLaw<W> law(contact, dt);
  std::size_t c = 0;
  for (; c + 2 * kLanes <= b->n; c += 2 * kLanes) {
    LawFours<W, kFriction, kKeep, kNormal, 2>(law, v, b, c, kLanes);
  }
  if (c + kLanes <= b->n) {
    LawFours<W, kFriction, kKeep, kNormal, 1>(law, v, b, c, kLanes);
    c += kLanes;
  }
  if (c < b->n) {
    LawFours<W, kFriction, kKeep, kNormal, 1>(law, v, b, c, static_cast<int>(b->n - c));
  }
}

// Four grains from k of g; returns the running largest squared displacement.
template <class W>
[[gnu::always_inline]] inline W IntegrateFour(W dt, const Grains& g, std::size_t k, W max_d2) {
  double* motion[kLanes];
  double* place[kLanes];
  double* load[kLanes];
  for (std::size_t q = 0; q < kLanes; ++q) {
    motion[q] = &g.body[k + q].vx;
    place[q] = &g.body[k + q].x;
    load[q] = &g.load[k + q].tq;
  }
  W vx = W::Load(motion[0]), vy = W::Load(motion[1]), om = W::Load(motion[2]),
    rad = W::Load(motion[3]);
  Transpose(&vx, &vy, &om, &rad);
  W tq = W::Load(load[0]), fx = W::Load(load[1]), pad = W::Load(load[2]), fy = W::Load(load[3]);
  Transpose(&tq, &fx, &pad, &fy);
  for (std::size_t q = 0; q < kLanes; ++q) W(0.0).Store(load[q]);
  W x, y;
  LoadRows2(place, &x, &y);
  const W inv_mass = W::Load(&g.inv_mass[k]), inv_inertia = W::Load(&g.inv_inertia[k]);
  vx = vx + fx * inv_mass * dt;
  vy = vy + fy * inv_mass * dt;
  om = om + tq * inv_inertia * dt;
  x = x + vx * dt;
  y = y + vy * dt;
  Transpose(&vx, &vy, &om, &rad);
  vx.Store(motion[0]);
  vy.Store(motion[1]);
  om.Store(motion[2]);
  rad.Store(motion[3]);
  StoreRows2(x, y, place);
  const W ddx = x - W::Load(&g.x_ref[k]), ddy = y - W::Load(&g.y_ref[k]);
  const W d2 = ddx * ddx + ddy * ddy;
  return Select(max_d2 < d2, d2, max_d2);  // std::max(max_d2, d2)
}

template <class W>
double Integrate(double dt, const Grains& g) {
  const W vdt(dt);
  W max_d2(0.0);
  std::size_t k = 0;
  for (; k + kLanes <= g.n; k += kLanes) max_d2 = IntegrateFour(vdt, g, k, max_d2);
  if (k < g.n) {
    // The last grains, fewer than four: a copy padded with the last one, and back.
    Body body[kLanes];
    Load load[kLanes];
    double inv_mass[kLanes], inv_inertia[kLanes], x_ref[kLanes], y_ref[kLanes];
    for (std::size_t q = 0; q < kLanes; ++q) {
      const std::size_t from = std::min(k + q, g.n - 1);
      body[q] = g.body[from];
      load[q] = g.load[from];
      inv_mass[q] = g.inv_mass[from];
      inv_inertia[q] = g.inv_inertia[from];
      x_ref[q] = g.x_ref[from];
      y_ref[q] = g.y_ref[from];
    }
    const Grains four{inv_mass, inv_inertia, x_ref, y_ref, load, body, kLanes};
    max_d2 = IntegrateFour(vdt, four, 0, max_d2);
    for (std::size_t q = 0; k + q < g.n; ++q) {
      g.body[k + q] = body[q];
      g.load[k + q] = load[q];
    }
  }
  // No lane holds a NaN, so the largest does not depend on the order.
  double lane[kLanes];
  max_d2.Store(lane);
  return std::max({lane[0], lane[1], lane[2], lane[3]});
}

}  // namespace dem::kernel::text
