// The contact law of one touching pair (seed paper Sec. II, DESIGN.md §1) as small inline
// evaluators, shared by grain-grain and grain-wall contacts and by the contact reports, so that
// the one law is written once.
#pragma once

#include <cmath>

#include "dem/world.h"

namespace dem {

struct ContactLaw {
  double kn, eta_n, kt, eta_t, mu, dt;
  // The lever arm is r - arm_shrink * delta: one constant per world instead of a branch, and
  // with the default 0 the arm is r exactly (r - 0 * delta == r), so its bits are the seed's.
  double arm_shrink;
  ContactLaw(const ContactParams& c, double step)
      : kn(c.kn),
        eta_n(c.eta_n),
        kt(c.kt),
        eta_t(c.eta_t),
        mu(c.mu),
        dt(step),
        arm_shrink(c.lever_arm == LeverArm::kContactPoint ? 0.5 : 0.0) {}

  // The torque lever arm of a grain of radius r in a contact of overlap delta.
  double Arm(double r, double delta) const { return r - arm_shrink * delta; }

  // Normal force along n, dashpot included, not clipped at 0. vn = (v_i - v_j) . n.
  double Normal(double delta, double vn) const { return kn * delta - eta_n * vn; }

  // Tangential force along t: the spring grows by ct dt, then the Coulomb cap mu |fn| applies
  // to spring plus dashpot together, and on slip the spring is reset to give exactly the cap.
  double Tangential(double fn, double ct, double* spring) const {
    double ht = *spring + ct * dt;
    double ft = -kt * ht - eta_t * ct;
    const double cap = mu * std::abs(fn);
    if (std::abs(ft) > cap) {
      ft = std::copysign(cap, ft);
      ht = -(ft + eta_t * ct) / kt;
    }
    *spring = ht;
    return ft;
  }

  // LAMMPS's set-up pass (pair granular, linear_history: update->setupflag) on a contact
  // without history: the spring is not advanced, and where the dashpot alone exceeds the cap
  // the force is zeroed, not capped (its rescale needs a spring to rescale).
  double SetupTangential(double fn, double ct) const {
    const double ft = -eta_t * ct;
    return std::abs(ft) > mu * std::abs(fn) ? 0.0 : ft;
  }

  // The tangential force that a force pass produced, from the spring it left behind.
  double ReportedTangential(double fn, double ct, double spring) const {
    const double ft = -kt * spring - eta_t * ct;
    const double cap = mu * std::abs(fn);
    return std::abs(ft) > cap ? std::copysign(cap, ft) : ft;
  }
};

}  // namespace dem
