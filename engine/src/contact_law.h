// The contact law of one touching pair (seed paper Sec. II, DESIGN.md §1), written once over
// the value type W: plain double (one contact, for the contact reports) or one of the four-lane
// builds of wide.h (four contacts, for the force kernel, grain-grain and grain-wall alike).
//
// Templates only, and nothing here but the law: pair_kernel_avx2.cpp compiles this text for the
// "avx2" target (see there).
#pragma once

#include "dem/world.h"
#include "wide.h"

namespace dem {

template <class W>
struct ContactLaw {
  W kn, eta_n, kt, eta_t, mu, dt;
  // The lever arm is r - arm_shrink * delta: one constant per world instead of a branch, and
  // with the default 0 the arm is r exactly (r - 0 * delta == r), so its bits are the seed's.
  W arm_shrink;
  ContactLaw(const ContactParams& c, double step)
      : kn(c.kn),
        eta_n(c.eta_n),
        kt(c.kt),
        eta_t(c.eta_t),
        mu(c.mu),
        dt(step),
        arm_shrink(c.lever_arm == LeverArm::kContactPoint ? 0.5 : 0.0) {}

  // The torque lever arm of a grain of radius r in a contact of overlap delta.
  [[gnu::always_inline]] W Arm(W r, W delta) const { return r - arm_shrink * delta; }

  // Normal force along n, dashpot included, not clipped at 0. vn = (v_i - v_j) . n.
  [[gnu::always_inline]] W Normal(W delta, W vn) const { return kn * delta - eta_n * vn; }

  // Tangential force along t: the spring grows by ct dt, then the Coulomb cap mu |fn| applies
  // to spring plus dashpot together, and on slip the spring is reset to give exactly the cap.
  [[gnu::always_inline]] W Tangential(W fn, W ct, W* spring) const {
    const W ht = *spring + ct * dt;
    const W ft = -kt * ht - eta_t * ct;
    const W cap = mu * wide::Abs(fn);
    const auto slip = wide::Abs(ft) > cap;
    const W ft_cap = wide::CopySign(cap, ft);
    *spring = wide::Select(slip, -(ft_cap + eta_t * ct) / kt, ht);
    return wide::Select(slip, ft_cap, ft);
  }

  // LAMMPS's set-up pass (pair granular, linear_history: update->setupflag) on a contact
  // without history: the spring is not advanced, and where the dashpot alone exceeds the cap
  // the force is zeroed, not capped (its rescale needs a spring to rescale).
  double SetupTangential(double fn, double ct) const {
    const double ft = -eta_t * ct;
    return std::abs(ft) > mu * std::abs(fn) ? 0.0 : ft;
  }

  // The tangential force that a force pass produced, from the spring it left behind.
  [[gnu::always_inline]] W ReportedTangential(W fn, W ct, W spring) const {
    const W ft = -kt * spring - eta_t * ct;
    const W cap = mu * wide::Abs(fn);
    return wide::Select(wide::Abs(ft) > cap, wide::CopySign(cap, ft), ft);
  }
};

// One contact at a time unless said otherwise: ContactLaw law(contact, dt).
ContactLaw(const ContactParams&, double)->ContactLaw<double>;

}  // namespace dem
