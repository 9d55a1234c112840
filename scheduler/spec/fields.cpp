#include "spec/fields.h"

#include <cstddef>
#include <type_traits>

namespace gs::spec_internal {
namespace {

// The number of members of an aggregate, so that adding a field to dem::JobParams without
// adding it here (and so to the key) fails to compile.
struct AnyValue {
  template <class T>
  operator T() const;  // NOLINT: never defined, only used to count initialisers
};

template <class T, class... Init>
constexpr std::size_t CountMembers() {
  if constexpr (requires { T{Init{}..., AnyValue{}}; }) {
    return CountMembers<T, Init..., AnyValue>();
  } else {
    return sizeof...(Init);
  }
}

}  // namespace

// clang-format off
const std::array<ProtocolField, 6> kShearFields = {{
  {"cycles_discard", Integer(0, 100'000),
   [](const Protocol& p) { return nlohmann::json(p.shear.cycles_discard); },
   [](Protocol& p, double v) { p.shear.cycles_discard = static_cast<int>(v); }},
  {"cycles_average", Integer(1, 100'000),
   [](const Protocol& p) { return nlohmann::json(p.shear.cycles_average); },
   [](Protocol& p, double v) { p.shear.cycles_average = static_cast<int>(v); }},
  {"samples_per_cycle", Integer(8, 100'000, 4),
   [](const Protocol& p) { return nlohmann::json(p.shear.samples_per_cycle); },
   [](Protocol& p, double v) { p.shear.samples_per_cycle = static_cast<int>(v); }},
  {"dt", kDt,
   [](const Protocol& p) { return nlohmann::json(p.shear.dt); },
   [](Protocol& p, double v) { p.shear.dt = p.prep.dt = v; }},
  {"angular_bins", Integer(4, 3600),
   [](const Protocol& p) { return nlohmann::json(p.shear.angular_bins); },
   [](Protocol& p, double v) { p.shear.angular_bins = static_cast<int>(v); }},
  {"snapshots", Integer(0, 16),
   [](const Protocol& p) { return nlohmann::json(p.shear.snapshots); },
   [](Protocol& p, double v) { p.shear.snapshots = static_cast<int>(v); }},
}};

const std::array<ProtocolField, 11> kPreparationFields = {{
  {"phi_ini", Real(0, true, 0.7, true),
   [](const Protocol& p) { return nlohmann::json(p.prep.phi_ini); },
   [](Protocol& p, double v) { p.prep.phi_ini = v; }},
  {"growth_increment", Real(0, true, 0.1, false),
   [](const Protocol& p) { return nlohmann::json(p.prep.growth_increment); },
   [](Protocol& p, double v) { p.prep.growth_increment = v; }},
  {"growth_vn_tol", Real(0, true, 1e-2, false),
   [](const Protocol& p) { return nlohmann::json(p.prep.growth_vn_tol); },
   [](Protocol& p, double v) { p.prep.growth_vn_tol = v; }},
  {"growth_relax_cap", Integer(1, kMaxSteps),
   [](const Protocol& p) { return nlohmann::json(p.prep.growth_relax_cap); },
   [](Protocol& p, double v) { p.prep.growth_relax_cap = static_cast<std::int64_t>(v); }},
  {"compress_vn_rel_tol", Real(0, true, 1, false),
   [](const Protocol& p) { return nlohmann::json(p.prep.compress_vn_rel_tol); },
   [](Protocol& p, double v) { p.prep.compress_vn_rel_tol = v; }},
  {"compress_window", Integer(1, 1e9),
   [](const Protocol& p) { return nlohmann::json(p.prep.compress_window); },
   [](Protocol& p, double v) { p.prep.compress_window = static_cast<std::int64_t>(v); }},
  {"compress_wall_speed_tol", Real(0, true, 1, false),
   [](const Protocol& p) { return nlohmann::json(p.prep.compress_wall_speed_tol); },
   [](Protocol& p, double v) { p.prep.compress_wall_speed_tol = v; }},
  {"compress_step_cap", Integer(1, kMaxSteps),
   [](const Protocol& p) { return nlohmann::json(p.prep.compress_step_cap); },
   [](Protocol& p, double v) { p.prep.compress_step_cap = static_cast<std::int64_t>(v); }},
  {"mu_growth", kMu,
   [](const Protocol& p) { return nlohmann::json(p.prep.mu_growth); },
   [](Protocol& p, double v) { p.prep.mu_growth = v; }, &Protocol::mu_growth_from_job},
  {"mu_compression", kMu,
   [](const Protocol& p) { return nlohmann::json(p.prep.mu_compression); },
   [](Protocol& p, double v) { p.prep.mu_compression = v; }, &Protocol::mu_compression_from_job},
  {"dt", kDt,
   [](const Protocol& p) { return nlohmann::json(p.prep.dt); },
   [](Protocol& p, double v) { p.prep.dt = v; }},
}};

const std::array<Axis, 5> kAxes = {{
  {"pressure_hat", kPressureHat, &SweepSpec::pressure_hat},
  {"gamma0_eff", kGamma0, &SweepSpec::gamma0_eff},
  {"gamma0_over_pressure", kGamma0OverPressure, &SweepSpec::gamma0_over_pressure},
  {"omega_hat_over_2pi", kOmega, &SweepSpec::omega_hat_over_2pi},
  {"mu", kMu, &SweepSpec::mu},
}};
// clang-format on

// ShearParams::steady is not in the table: it is cycles_discard "auto" (ShearToJson).
static_assert(CountMembers<dem::ShearParams>() == std::tuple_size_v<decltype(kShearFields)> + 1,
              "a new ShearParams field must be added to kShearFields");
static_assert(CountMembers<dem::PreparationParams>() ==
                  std::tuple_size_v<decltype(kPreparationFields)>,
              "a new PreparationParams field must be added to kPreparationFields");
static_assert(CountMembers<dem::JobParams>() == 9,
              "a new JobParams field must be added to the job spec and the canonical form");

nlohmann::json ShearToJson(const Protocol& p, bool for_key) {
  nlohmann::json out = nlohmann::json::object();
  for (const ProtocolField& f : kShearFields) out[std::string(f.key)] = f.get(p);
  if (p.shear.steady.on) {
    out["cycles_discard"] = "auto";
    out[std::string(kCyclesDiscardMin)] = p.shear.steady.min;
    out[std::string(kCyclesDiscardMax)] = p.shear.steady.max;
    if (for_key) out["cycles_discard_test"] = dem::kSteadyTestName;
  }
  return out;
}

NumberRange LogspaceRange(NumberRange axis) {
  if (axis.min <= 0) {
    axis.min = 0;
    axis.min_exclusive = true;
  }
  return axis;
}

}  // namespace gs::spec_internal
