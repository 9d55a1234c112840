// Real jobs of the seed's protocol, small enough for CI: preparation at the extreme pressures,
// the linear response at small strain, the plastic drop at large strain, and agreement with the
// seed's G'_res = 0.26 + 1.49 sqrt(P) at P = 2e-3.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "dem/protocol.h"
#include "runner/runner.h"

namespace gs {
namespace {

namespace fs = std::filesystem;

dem::JobParams Job(int n, double p, double gamma0_over_p, int discard, int average) {
  dem::JobParams j;
  j.N = n;
  j.seed = 1;
  j.mu = 1.0;
  j.pressure_hat = p;
  j.gamma0_eff = gamma0_over_p * p;
  j.omega_hat_over_2pi = 1e-3;
  j.shear.cycles_discard = discard;
  j.shear.cycles_average = average;
  return j;
}

nlohmann::json RunInTemp(const dem::JobParams& j) {
  const fs::path data = fs::temp_directory_path() / ("gs_jobphys_" + std::to_string(::getpid()));
  const std::string key = std::to_string(j.N) + "_" + std::to_string(j.pressure_hat) + "_" +
                          std::to_string(j.gamma0_eff);
  auto r = RunJob(j, {(data / key).string(), (data / "prepared").string()}, {}, {});
  EXPECT_TRUE(r.ok()) << r.status().ToString();
  return r.ok() ? r->result : nlohmann::json::object();
}

TEST(Preparation, ExtremePressuresPrepareWithinTheCaps) {
  for (double p : {2e-5, 6e-3}) {
    dem::JobParams j = Job(256, p, 1, 1, 1);
    auto prep = dem::Preparation::Start(j);
    ASSERT_TRUE(prep.ok());
    bool done = false;
    while (!done) {
      const base::Status s = prep->Advance(100000, &done);
      ASSERT_TRUE(s.ok()) << "P = " << p << ": " << s.ToString();
    }
    const dem::Observables o = prep->world().Measure();
    EXPECT_NEAR(0.5 * (o.pw_top + o.pw_bottom) / p, 1.0, 1e-2) << "P = " << p;
    EXPECT_GT(o.phi, 0.82);
  }
}

TEST(Shear, LinearResponseAtSmallStrain) {
  const double p = 2e-3;
  const nlohmann::json r = RunInTemp(Job(256, p, 0.01, 1, 2));
  const double g1 = r["storage_modulus"], g2 = r["loss_modulus"];
  EXPECT_GT(g1, 0);
  EXPECT_LT(g2, g1 / 10);
  EXPECT_NEAR(g1 / r["storage_modulus_h1"].get<double>(), 1.0, 0.02);
  EXPECT_NEAR(r["pressure_measured"].get<double>() / p, 1.0, 0.01);
  EXPECT_LT(r["wall_shear_deviation"].get<double>(), 0.10);
}

TEST(Shear, PlasticRegimeSoftensByAnOrderOfMagnitude) {
  const double p = 2e-3;
  const nlohmann::json small = RunInTemp(Job(256, p, 0.01, 1, 2));
  const nlohmann::json large = RunInTemp(Job(256, p, 100, 1, 2));
  EXPECT_GT(small["storage_modulus"].get<double>(), 10 * large["storage_modulus"].get<double>());
}

TEST(Shear, AgreesWithTheSeedResidualModulus) {
  const double p = 2e-3;
  const double seed = 0.26 + 1.49 * std::sqrt(p);  // 0.327
  const nlohmann::json r = RunInTemp(Job(512, p, 0.01, 3, 3));
  const double g1 = r["storage_modulus"];
  std::printf("N=512 P=2e-3 gamma0/P=0.01: G' = %.4f (seed %.4f), z = %.3f, phi = %.4f\n", g1, seed,
              r["z_mean"].get<double>(), r["phi_mean"].get<double>());
  EXPECT_NEAR(g1 / seed, 1.0, 0.25);
}

}  // namespace
}  // namespace gs
