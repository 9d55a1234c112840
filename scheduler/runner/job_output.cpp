#include "runner/job_output.h"

#include <cstdio>
#include <filesystem>
#include <vector>

#include "base/durable_file.h"
#include "dem/steady_state.h"
#include "dem/version.h"
#include "hdf5_file.h"
#include "spec/spec.h"

namespace gs {
namespace {

// Removes a half-written temporary file on every early return; cleared once it is renamed.
struct TempFileGuard {
  std::string path;
  ~TempFileGuard() {
    if (path.empty()) return;
    std::error_code ec;
    std::filesystem::remove(path, ec);
  }
};

using nlohmann::json;

template <class F>
std::vector<double> Column(const std::vector<dem::CycleModuli>& cycles, F f) {
  std::vector<double> v;
  for (const auto& c : cycles) v.push_back(f(c));
  return v;
}

void PutMeasure(json& j, const std::string& key, const std::vector<double>& per_cycle) {
  const dem::MeanError me = dem::MeanAndStandardError(per_cycle);
  j[key] = me.mean;
  j[key + "_err"] = me.error;
  j["per_cycle"][key] = per_cycle;
}

}  // namespace

json ResultJson(const dem::JobParams& job, const std::string& job_key, const PreparationInfo& prep,
                const dem::ShearResult& r) {
  json j;
  j["job_key"] = job_key;
  j["prep_key"] = prep.prep_key;
  j["engine_version"] = dem::EngineVersion();
  j["job"] = JobToJson(job);
  j.update(GridPointJson(job));
  const auto& c = r.cycles;
  PutMeasure(j, "storage_modulus", Column(c, [](auto& m) { return m.storage_modulus; }));
  PutMeasure(j, "loss_modulus", Column(c, [](auto& m) { return m.loss_modulus; }));
  PutMeasure(j, "storage_modulus_h1", Column(c, [](auto& m) { return m.storage_modulus_h1; }));
  PutMeasure(j, "loss_modulus_h1", Column(c, [](auto& m) { return m.loss_modulus_h1; }));
  PutMeasure(j, "storage_modulus_m", Column(c, [](auto& m) { return m.storage_modulus_m; }));
  PutMeasure(j, "storage_modulus_l", Column(c, [](auto& m) { return m.storage_modulus_l; }));
  PutMeasure(j, "viscosity_m", Column(c, [](auto& m) { return m.viscosity_m; }));
  PutMeasure(j, "viscosity_l", Column(c, [](auto& m) { return m.viscosity_l; }));
  PutMeasure(j, "stiffening_ratio", Column(c, [](auto& m) { return m.stiffening_ratio; }));
  PutMeasure(j, "thickening_ratio", Column(c, [](auto& m) { return m.thickening_ratio; }));
  PutMeasure(j, "mean_shear_stress", Column(c, [](auto& m) { return m.mean_stress; }));
  PutMeasure(j, "mu_macro", r.mu_macro);
  PutMeasure(j, "coupled_stress_ratio_max", r.coupled_stress_ratio_max);
  PutMeasure(j, "phi_mean", r.phi_mean);
  PutMeasure(j, "phi_amplitude", r.phi_amplitude);
  PutMeasure(j, "ly_mean", r.ly_mean);
  PutMeasure(j, "ly_amplitude", r.ly_amplitude);
  PutMeasure(j, "z_mean", r.z_mean);
  PutMeasure(j, "z_amplitude", r.z_amplitude);
  PutMeasure(j, "pressure_measured", r.minus_sigma_yy_mean);
  PutMeasure(j, "wall_shear_deviation", r.wall_shear_deviation);
  PutMeasure(j, "zeta_n_b_strain_zero", r.b_strain_zero);
  PutMeasure(j, "zeta_t_c_strain_zero", r.c_strain_zero);
  PutMeasure(j, "zeta_n_b_strain_max", r.b_strain_max);
  PutMeasure(j, "zeta_t_c_strain_max", r.c_strain_max);
  j.update(
      {{"steps_per_cycle", r.steps_per_cycle},
       {"dt", r.dt},
       {"box_length", r.box_length},
       {"amplitude", r.amplitude},
       {"growth_steps", prep.growth_steps},
       {"compression_steps", prep.compression_steps},
       {"cycles_averaged", c.size()},
       {"cycles_discarded", job.shear.steady.on ? r.cycles_discarded : job.shear.cycles_discard}});
  if (job.shear.steady.on) {
    j["steady_state"] = {{"test", dem::kSteadyTestName},        {"window", dem::kSteadyWindow},
                         {"t_critical", dem::kSteadyTCritical}, {"t_storage", r.steady_t_storage},
                         {"t_loss", r.steady_t_loss},           {"steady", r.steady_reached},
                         {"min", job.shear.steady.min},         {"max", job.shear.steady.max}};
  }
  j["units"] = {
      {"moduli", "kn (2D: force per length)"},
      {"stress", "kn"},
      {"viscosity", "sqrt(m0 kn)"},
      {"length", "d0"},
      {"time", "sqrt(m0/kn)"},
      {"pressure_measured", "kn; mean of -sigma_yy over the averaged cycles"},
      {"mu_macro", "1; amplitude of sigma_xy / P"},
      {"coupled_stress_ratio_max", "1; max |R~| / |sigma~(Omega t = pi/4)|"},
      {"wall_shear_deviation", "1; max |tau_w~ - sigma~| / amplitude of sigma~"},
      {"phi_mean", "1"},
      {"z_mean", "contacts per grain"},
      {"*_err", "standard error of the per-cycle values"},
  };
  return j;
}

base::Status WriteJobH5(const std::string& path, const dem::JobParams& job,
                        const std::string& job_key, const PreparationInfo& prep,
                        const dem::ShearResult& r, const json& result) {
  const std::string tmp = base::UniqueTempPath(path);
  TempFileGuard guard{tmp};
  auto file = dem::h5::File::Create(tmp);
  if (!file.ok()) return file.status();
  dem::h5::File& f = *file;
  const std::string canonical = CanonicalJob(job).dump();
  GS_RETURN_IF_ERROR(f.WriteAttribute("/", "job_key", job_key));
  GS_RETURN_IF_ERROR(f.WriteAttribute("/", "prep_key", prep.prep_key));
  GS_RETURN_IF_ERROR(f.WriteAttribute("/", "engine_version", dem::EngineVersion()));
  GS_RETURN_IF_ERROR(f.WriteAttribute("/", "engine_commit", dem::EngineCommit()));
  GS_RETURN_IF_ERROR(f.WriteAttribute("/", "job_json", canonical));
  GS_RETURN_IF_ERROR(f.WriteAttribute("/", "N", static_cast<std::int64_t>(job.N)));
  GS_RETURN_IF_ERROR(f.WriteAttribute("/", "seed", static_cast<std::int64_t>(job.seed)));
  GS_RETURN_IF_ERROR(f.WriteAttribute("/", "mu", job.mu));
  GS_RETURN_IF_ERROR(f.WriteAttribute("/", "pressure_hat", job.pressure_hat));
  GS_RETURN_IF_ERROR(f.WriteAttribute("/", "gamma0_eff", job.gamma0_eff));
  GS_RETURN_IF_ERROR(f.WriteAttribute("/", "omega_hat_over_2pi", job.omega_hat_over_2pi));
  // The cycles discarded: cycles_discard, or what the steady-state test chose.
  GS_RETURN_IF_ERROR(
      f.WriteAttribute("/", "cycles_discard",
                       static_cast<std::int64_t>(job.shear.steady.on ? r.cycles_discarded
                                                                     : job.shear.cycles_discard)));
  if (job.shear.steady.on) {
    GS_RETURN_IF_ERROR(f.WriteAttribute("/", "steady_state_test", dem::kSteadyTestName));
    GS_RETURN_IF_ERROR(f.WriteAttribute("/", "steady_t_storage", r.steady_t_storage));
    GS_RETURN_IF_ERROR(f.WriteAttribute("/", "steady_t_loss", r.steady_t_loss));
    GS_RETURN_IF_ERROR(
        f.WriteAttribute("/", "steady_reached", static_cast<std::int64_t>(r.steady_reached)));
  }
  GS_RETURN_IF_ERROR(
      f.WriteAttribute("/", "cycles_average", static_cast<std::int64_t>(job.shear.cycles_average)));
  GS_RETURN_IF_ERROR(f.WriteAttribute("/", "samples_per_cycle",
                                      static_cast<std::int64_t>(job.shear.samples_per_cycle)));
  GS_RETURN_IF_ERROR(f.WriteAttribute("/", "dt", r.dt));
  GS_RETURN_IF_ERROR(f.WriteAttribute("/", "dt_nominal", job.shear.dt));
  GS_RETURN_IF_ERROR(f.WriteAttribute("/", "box_length", r.box_length));
  GS_RETURN_IF_ERROR(f.WriteAttribute("/", "amplitude", r.amplitude));
  GS_RETURN_IF_ERROR(
      f.WriteAttribute("/", "steps_per_cycle", static_cast<std::int64_t>(r.steps_per_cycle)));

  std::vector<double> cols[14];
  for (const dem::ShearSample& s : r.samples) {
    const double v[14] = {
        s.t,   s.gamma, s.sigma_xy, s.sigma_xx, s.sigma_yy,  s.coupled_stress, s.ly,
        s.phi, s.z,     s.vn,       s.pw_top,   s.pw_bottom, s.wall_shear_top, s.wall_shear_bottom};
    for (int k = 0; k < 14; ++k) cols[k].push_back(v[k]);
  }
  static const char* kNames[14] = {
      "t",  "gamma",  "sigma_xy",  "sigma_xx",       "sigma_yy",         "R", "Ly", "phi", "z",
      "Vn", "Pw_top", "Pw_bottom", "wall_shear_top", "wall_shear_bottom"};
  for (int k = 0; k < 14; ++k) {
    GS_RETURN_IF_ERROR(f.WriteDataset(std::string("/series/") + kNames[k], cols[k]));
  }
  for (const char* key :
       {"storage_modulus", "loss_modulus", "storage_modulus_h1", "loss_modulus_h1",
        "storage_modulus_m", "storage_modulus_l", "viscosity_m", "viscosity_l", "stiffening_ratio",
        "thickening_ratio", "mu_macro", "coupled_stress_ratio_max", "phi_mean", "z_mean"}) {
    const std::vector<double> per = result["per_cycle"][key].get<std::vector<double>>();
    GS_RETURN_IF_ERROR(f.WriteDataset(std::string("/moduli/per_cycle/") + key, per));
    GS_RETURN_IF_ERROR(f.WriteAttribute("/moduli", key, result[key].get<double>()));
    GS_RETURN_IF_ERROR(f.WriteAttribute("/moduli", std::string(key) + "_err",
                                        result[std::string(key) + "_err"].get<double>()));
  }
  if (!r.cycles.empty()) {
    std::vector<double> hs, hl;
    const std::size_t nh = r.cycles.front().storage_harmonics.size();
    for (const auto& c : r.cycles) {
      for (std::size_t k = 0; k < nh; ++k) {
        hs.push_back(k < c.storage_harmonics.size() ? c.storage_harmonics[k] : 0.0);
        hl.push_back(k < c.loss_harmonics.size() ? c.loss_harmonics[k] : 0.0);
      }
    }
    GS_RETURN_IF_ERROR(f.WriteMatrix("/moduli/storage_harmonics", r.cycles.size(), nh, hs));
    GS_RETURN_IF_ERROR(f.WriteMatrix("/moduli/loss_harmonics", r.cycles.size(), nh, hl));
  }
  auto put_angular = [&](const std::string& g, const dem::AngularDistribution& a) -> base::Status {
    GS_RETURN_IF_ERROR(f.WriteDataset(g + "/theta", a.theta));
    GS_RETURN_IF_ERROR(f.WriteDataset(g + "/zeta_n", a.zeta_n));
    GS_RETURN_IF_ERROR(f.WriteDataset(g + "/zeta_t", a.zeta_t));
    GS_RETURN_IF_ERROR(f.WriteAttribute(g, "a0", a.a0));
    GS_RETURN_IF_ERROR(f.WriteAttribute(g, "b", a.b));
    return f.WriteAttribute(g, "c", a.c);
  };
  GS_RETURN_IF_ERROR(put_angular("/angular/strain_zero", r.angular_strain_zero));
  GS_RETURN_IF_ERROR(put_angular("/angular/strain_max", r.angular_strain_max));
  for (std::size_t k = 0; k < r.snapshots.size(); ++k) {
    const dem::SnapshotFrame& s = r.snapshots[k];
    const std::string g = "/snapshots/" + std::to_string(k);
    GS_RETURN_IF_ERROR(f.WriteDataset(g + "/x", s.x));
    GS_RETURN_IF_ERROR(f.WriteAttribute(g, "phase", s.phase));
    GS_RETURN_IF_ERROR(f.WriteDataset(g + "/y", s.y));
    GS_RETURN_IF_ERROR(f.WriteDataset(g + "/diameter", s.diameter));
    std::vector<std::int64_t> ij;
    std::vector<double> forces;
    for (const dem::ContactRecord& c : s.contacts) {
      ij.push_back(c.i);
      ij.push_back(c.j);
      forces.insert(forces.end(), {c.nx, c.ny, c.f_n, -c.f_t});
    }
    GS_RETURN_IF_ERROR(f.WriteDataset(g + "/contact_ij", ij));
    GS_RETURN_IF_ERROR(f.WriteMatrix(g + "/contact_nx_ny_fn_ft", s.contacts.size(), 4, forces));
  }
  GS_RETURN_IF_ERROR(f.Close());
  GS_RETURN_IF_ERROR(base::RenameDurably(tmp, path));
  guard.path.clear();
  return base::Status::Ok();
}

base::Status WritePreparedH5(const std::string& path, const dem::JobParams& job,
                             const std::string& prep_key, const dem::World& world,
                             double box_length, const PreparationInfo& prep) {
  const std::string tmp = base::UniqueTempPath(path);
  TempFileGuard guard{tmp};
  auto file = dem::h5::File::Create(tmp);
  if (!file.ok()) return file.status();
  dem::h5::File& f = *file;
  GS_RETURN_IF_ERROR(f.WriteAttribute("/", "prep_key", prep_key));
  GS_RETURN_IF_ERROR(f.WriteAttribute("/", "preparation_json", CanonicalPreparation(job).dump()));
  GS_RETURN_IF_ERROR(f.WriteAttribute("/", "engine_version", dem::EngineVersion()));
  GS_RETURN_IF_ERROR(f.WriteAttribute("/", "engine_commit", dem::EngineCommit()));
  GS_RETURN_IF_ERROR(f.WriteAttribute("/", "box_length", box_length));
  GS_RETURN_IF_ERROR(f.WriteAttribute("/", "growth_steps", prep.growth_steps));
  GS_RETURN_IF_ERROR(f.WriteAttribute("/", "compression_steps", prep.compression_steps));
  GS_RETURN_IF_ERROR(f.WriteAttribute("/", "wall_y_bottom", world.wall(0).y));
  GS_RETURN_IF_ERROR(f.WriteAttribute("/", "wall_y_top", world.wall(1).y));
  std::vector<double> x, y, d;
  for (const dem::Particle& p : world.ParticlesById()) {
    x.push_back(p.x);
    y.push_back(p.y);
    d.push_back(2 * p.radius);
  }
  GS_RETURN_IF_ERROR(f.WriteDataset("/x", x));
  GS_RETURN_IF_ERROR(f.WriteDataset("/y", y));
  GS_RETURN_IF_ERROR(f.WriteDataset("/diameter", d));
  GS_RETURN_IF_ERROR(f.Close());
  GS_RETURN_IF_ERROR(base::RenameDurably(tmp, path));
  guard.path.clear();
  return base::Status::Ok();
}

}  // namespace gs
