// A sweep spec whose cost is computed by hand, for plan_test and the `plan` command's e2e test.
//
// 2 seeds x 2 pressures x 2 mu x 3 amplitudes = 24 shear jobs at N = 64; the preparation is
// frictionless, so mu does not enter it: 2 seeds x 2 pressures = 4 packings. Omega/2pi = 0.01,
// dt = 0.05, 16 samples: a period of 100 time units = 125 blocks of 16 steps = 2000 steps; one
// discarded and two averaged cycles.
#pragma once

namespace gs::testing {

inline constexpr const char* kHandPlanSpec = R"({"name": "hand",
  "grid": {"pressure_hat": [1e-3, 2e-3], "gamma0_eff": [1e-3, 2e-3, 3e-3],
           "omega_hat_over_2pi": [0.01], "mu": [1.0, 0.5]},
  "system": {"N": 64, "seeds": [1, 2]},
  "protocol": {"cycles_discard": 1, "cycles_average": 2, "samples_per_cycle": 16, "dt": 0.05}})";

}  // namespace gs::testing
