// The fields of the two spec documents and the values each accepts: one table that the
// parsers, JobToJson, the canonical form and SweepSpecFields() all read, so they cannot drift.
#pragma once

#include <array>
#include <limits>
#include <nlohmann/json.hpp>
#include <string_view>

#include "dem/protocol_params.h"
#include "dem/steady_state.h"
#include "spec/spec.h"

namespace gs::spec_internal {

inline constexpr double kInf = std::numeric_limits<double>::infinity();

constexpr NumberRange Real(double min, bool min_exclusive, double max, bool max_exclusive) {
  return {min, max, min_exclusive, max_exclusive, false, 1};
}
constexpr NumberRange Integer(double min, double max, std::int64_t multiple_of = 1) {
  return {min, max, false, false, true, multiple_of};
}

// pressure_hat = P / kn: above 0.1 typical overlaps reach a tenth of a diameter, beyond where a
// linear contact law stands for real grains.
inline constexpr NumberRange kPressureHat = Real(0, true, 0.1, false);
// Ten box lengths per quarter cycle is steady flow, far past the yielding the sweep is about.
inline constexpr NumberRange kGamma0 = Real(0, true, 10, false);
// Bounded through the product with each pressure, which must lie in kGamma0.
inline constexpr NumberRange kGamma0OverPressure = Real(0, true, kInf, false);
// A period of 10 time units is a few contact durations (pi / omega0 ~ 3): not slow shear.
inline constexpr NumberRange kOmega = Real(0, true, 0.1, false);
inline constexpr NumberRange kMu = Real(0, false, 100, false);
inline constexpr NumberRange kN = Integer(16, 1'000'000, 4);
// Up to 2^53 - 1, so that every JSON reader (JavaScript's too) reads a seed exactly.
inline constexpr NumberRange kSeed = Integer(0, 9'007'199'254'740'991.0);
inline constexpr NumberRange kSpaceNum = Integer(1, kInf);
inline constexpr NumberRange kBeta = Real(0, true, 5, false);
// refine: an exponent's error above 1 says nothing; a round of more than 1000 jobs is a grid.
inline constexpr NumberRange kRefineTarget = Real(0, true, 1, false);
inline constexpr NumberRange kRefineMaxJobs = Integer(1, 100'000);
inline constexpr NumberRange kRefineBatch = Integer(1, 1000);
// dt: twice the default; single contacts become unstable near omega0 dt = 2 (DESIGN §1).
inline constexpr NumberRange kDt = Real(0, true, 0.1, false);
// More steps than this would run for weeks even at the smallest N.
inline constexpr double kMaxSteps = 1e11;

// The protocol settings being read or written, with "job" kept apart until it is resolved.
struct Protocol {
  dem::PreparationParams prep;
  dem::ShearParams shear;
  bool mu_growth_from_job = false;
  bool mu_compression_from_job = false;
};

struct ProtocolField {
  std::string_view key;
  NumberRange range;
  nlohmann::json (*get)(const Protocol&);  // the value in its own type (int, int64, double)
  void (*set)(Protocol&, double);          // called with a value inside range
  bool Protocol::*job_flag = nullptr;      // set when "job" is accepted instead of a number
};

// "protocol.<key>" (dt sets the preparation's dt too) and "protocol.preparation.<key>".
extern const std::array<ProtocolField, 6> kShearFields;
extern const std::array<ProtocolField, 11> kPreparationFields;

// cycles_discard "auto" (ShearParams::steady): the bounds cycles_discard_min, _max.
inline constexpr NumberRange kSteadyBound = Integer(dem::kSteadyMinCycles, 100'000);
inline constexpr std::string_view kCyclesDiscardMin = "cycles_discard_min";
inline constexpr std::string_view kCyclesDiscardMax = "cycles_discard_max";
// The shear object of a job spec (for_key: of the canonical form, which also names the
// steady-state test): the table's fields, and with steady.on cycles_discard "auto" and its
// bounds.
nlohmann::json ShearToJson(const Protocol& p, bool for_key);

// The grid axes of a sweep spec.
struct Axis {
  std::string_view key;
  NumberRange range;
  std::vector<double> SweepSpec::*values;
};
extern const std::array<Axis, 5> kAxes;

// Logspace end points must be positive even where the axis allows 0.
NumberRange LogspaceRange(NumberRange axis);

}  // namespace gs::spec_internal
