#include "dem/scenes.h"

#include <cmath>
#include <numbers>
#include <vector>

#include "base/rng.h"
#include "dem/protocol.h"

namespace dem {

base::Result<World> MakePeriodicPacking(int n, double phi, std::uint64_t seed,
                                        const ContactParams& contact, double dt) {
  double area = 0;
  for (int k = 0; k < n; ++k) {
    const double d = FullDiameter(static_cast<std::uint32_t>(k));
    area += std::numbers::pi * d * d / 4;
  }
  const double l = std::sqrt(area / phi);
  base::Rng rng(seed);
  std::vector<Particle> ps(n);
  for (int k = 0; k < n; ++k) {
    const double d = FullDiameter(static_cast<std::uint32_t>(k));
    ps[k].x = rng.Uniform(0, l);
    ps[k].y = rng.Uniform(0, l);
    ps[k].radius = d / 2;
    ps[k].mass = d * d;
  }
  WorldParams wp;
  wp.contact = contact;
  wp.contact.mu = 0;
  wp.contact.eta_n = 1.0;  // relax with damping, whatever the caller's
  wp.dt = dt;
  wp.lx = wp.ly = l;
  wp.periodic_x = wp.periodic_y = true;
  auto w = World::Create(wp, ps);
  if (!w.ok()) return w;
  // Soft start: random placement overlaps strongly; a few thousand damped steps spread it.
  for (int k = 0; k < 200; ++k) {
    w->Step(50);
    w->SetVelocitiesToZero();
  }
  w->Step(2000);
  w->SetVelocitiesToZero();
  // Rebuild with the caller's contact law on the relaxed positions.
  std::vector<Particle> relaxed = w->ParticlesById();
  wp.contact = contact;
  auto out = World::Create(wp, relaxed);
  return out;
}

base::Result<World> MakePreparedPacking(int n, double pressure_hat, std::uint64_t seed,
                                        double* box_length, const PreparationParams& prep) {
  JobParams job;
  job.N = n;
  job.seed = seed;
  job.pressure_hat = pressure_hat;
  job.prep = prep;
  auto p = Preparation::Start(job);
  if (!p.ok()) return p.status();
  bool done = false;
  while (!done) {
    base::Status s = p->Advance(100000, &done);
    if (!s.ok()) return s;
  }
  if (box_length) *box_length = p->box_length();
  return std::move(p->world());
}

}  // namespace dem
