// Small real stages of the protocol, for the tests of the state images and for the seed corpus
// of the state fuzzer (tests/fuzz/make_state_corpus.cpp): a job of 16 grains (seed 2, mu 0.5,
// one discarded and one averaged cycle of 16 samples), and its shear stage started on the packing
// prepared for it. Callers change what their test needs of the job.
#pragma once

#include <utility>

#include "dem/protocol.h"
#include "dem/scenes.h"

namespace dem::testing {

inline JobParams TinyJob() {
  JobParams j;
  j.N = 16;
  j.seed = 2;
  j.mu = 0.5;
  j.gamma0_eff = 0.02;
  j.omega_hat_over_2pi = 2e-2;
  j.shear.cycles_discard = 1;
  j.shear.cycles_average = 1;
  j.shear.samples_per_cycle = 16;
  return j;
}

// The shear stage of `job` at its start, on MakePreparedPacking's packing for it.
inline base::Result<Shear> StartShear(const JobParams& job) {
  double l0 = 0;
  auto prepared = MakePreparedPacking(job.N, job.pressure_hat, job.seed, &l0);
  if (!prepared.ok()) return prepared.status();
  return Shear::Start(job, std::move(*prepared), l0);
}

}  // namespace dem::testing
