// The contact law of one touching pair (seed paper Sec. II, DESIGN.md §1) as small inline
// evaluators, shared by grain-grain and grain-wall contacts and by the contact reports, so that
// the one law is written once.
#pragma once

#include <cmath>

#include "dem/world.h"

namespace dem {

struct ContactLaw {
  double kn, eta_n, kt, eta_t, mu, dt;
  ContactLaw(const ContactParams& c, double step)
      : kn(c.kn), eta_n(c.eta_n), kt(c.kt), eta_t(c.eta_t), mu(c.mu), dt(step) {}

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

  // The tangential force that a force pass produced, from the spring it left behind.
  double ReportedTangential(double fn, double ct, double spring) const {
    const double ft = -kt * spring - eta_t * ct;
    const double cap = mu * std::abs(fn);
    return std::abs(ft) > cap ? std::copysign(cap, ft) : ft;
  }
};

}  // namespace dem
