// Sweep specs and job specs: parse, validate completely, expand, and key.
//
// Validation never stops at the first problem: every problem is listed with its field path
// (e.g. "grid.mu[0]", "grid.gamma0_eff.logspace.num", "system.N", "protocol.dt") and a
// reason. Nothing here touches a database or a file. The documents are described by
// schema/sweep-spec.schema.json and schema/job-spec.schema.json; SweepSpecFields() and
// JobSpecFields() list what the parsers know, so that a test keeps the schemas in step.
//
// Sweep spec (DESIGN.md §2):
//   {"name": "quick-mu1",                       required, 1..200 characters, no control chars
//    "grid": {"pressure_hat": [2e-4, 5e-4],      0 < P <= 0.1
//             "gamma0_eff": {"logspace": {"from": 1e-5, "to": 1.0, "num": 11}},  0 < g <= 10
//             "omega_hat_over_2pi": [1e-3],      0 < f <= 0.1
//             "mu": [1.0]},                      0 <= mu <= 100
//    "system": {"N": 512, "seeds": [1]},         N: multiple of 4 in 16..1e6; seeds >= 0
//    "protocol": {"cycles_discard": 2, "cycles_average": 3, "dt": 0.05},
//    "fit": {"beta_range": [0.5, 2.0]},          0 < lo < hi <= 5
//    "refine": {"target_error": 0.02,            optional; 0 < e <= 1, both exponents, or
//                                                {"beta_prime": 0.02, "beta_double_prime": 0.2}
//               "max_jobs": 40, "batch": 5}}     integers >= 1; batch optional (default: one
//                                                per pressure)
// An axis is a number, a non-empty list of numbers, or {"logspace": {"from", "to", "num"}} /
// {"linspace": {...}} (from and to are the end values themselves, both included; num >= 1;
// logspace needs from, to > 0). "gamma0_over_pressure" may stand instead of "gamma0_eff"
// (exactly one of the two): each value is multiplied by each pressure_hat. An axis must not
// repeat a value (the same job would run twice); system.N may be a number or a list, seeds
// a list (default [1]). Integers may be written 3.0, not 3.5.
//
// "protocol" (every field optional, defaults from dem/protocol_params.h): cycles_discard,
// cycles_average, samples_per_cycle, angular_bins, snapshots, dt (sets the shear's and the
// preparation's dt) and "preparation": {phi_ini, growth_increment, growth_vn_tol,
// growth_relax_cap, compress_vn_rel_tol, compress_window, compress_wall_speed_tol,
// compress_step_cap, mu_growth, mu_compression, dt}. mu_growth and mu_compression are a
// number or "job": the job's own mu, resolved by Expand / ParseJobSpec.
//
// "refine" makes the amplitudes adaptive (fit/refine.h): once a fit group is complete and fitted,
// the scheduler adds the amplitudes that fit/refine.h proposes, at most `batch` a round, and
// fits again, until beta' and beta'' both have an error <= their target_error, max_jobs shear jobs
// were added, or no gap is left to split. max_jobs is the campaign's: each of its fit groups gets
// an equal share (pool/refine.h). Without "refine" a spec's jobs and keys are what they were.
//
// Job spec of `grainsweep simulate`: {"N", "seed" (default 1), "mu", "pressure_hat",
// "gamma0_eff", "omega_hat_over_2pi", "protocol": {...as above...}}, one value each.
#pragma once

#include <cstddef>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "base/status.h"
#include "dem/protocol_params.h"

namespace gs {

struct Problem {
  std::string field;  // JSON path of the offending field, "" for the document itself
  std::string reason;
};

// Either a value or the complete list of problems (never both).
template <class T>
struct Validated {
  T value{};
  std::vector<Problem> problems;
  bool ok() const { return problems.empty(); }
};

struct SpecLimits {
  std::int64_t max_jobs = 100'000;
  std::size_t max_text_bytes = 16 << 20;  // a spec is a few hundred bytes; 1e5 values ~ 1 MB
};

// A document with more problems lists the first kMaxProblems and then one more, field "",
// saying how many were left out.
inline constexpr std::size_t kMaxProblems = 100;

// The sweep spec's "refine" (see above).
struct RefineSpec {
  double target_beta_prime = 0;  // target_error of beta'
  double target_beta_double_prime = 0;
  int max_jobs = 0;
  int batch = 0;  // 0: one per pressure
};

struct SweepSpec {
  std::string name;
  std::vector<double> pressure_hat;
  std::vector<double> gamma0_eff;            // empty when gamma0_over_pressure is used
  std::vector<double> gamma0_over_pressure;  // empty when gamma0_eff is used
  std::vector<double> omega_hat_over_2pi;
  std::vector<double> mu;
  std::vector<int> N;  // system.N: a number or a list
  std::vector<std::uint64_t> seeds;
  dem::PreparationParams prep;  // from "protocol"/"preparation" fields
  dem::ShearParams shear;
  bool mu_growth_from_job = false;                   // preparation.mu_growth was "job"
  bool mu_compression_from_job = false;              // preparation.mu_compression was "job"
  double beta_min = 0.5, beta_max = 2.0;             // fit.beta_range
  dem::LeverArm lever_arm = dem::LeverArm::kRadius;  // contact.lever_arm
  std::optional<RefineSpec> refine;                  // "refine", when given
  nlohmann::json source;                             // the spec as submitted
};

// THE reader of sweep-spec text, for every path that takes one (CLI files, HTTP bodies).
// Returns Validated<SweepSpec>: either ok() with the parsed, validated spec in .value, or the
// problem list in .problems (and a default .value). Never throws (short of std::bad_alloc);
// every Problem's field and reason are valid UTF-8 of bounded length (user values are quoted
// cut to 80 characters), so they can be printed or dumped as JSON as they are. The problems,
// each with its field path:
//   - bad JSON: syntax errors, trailing text ("invalid JSON at byte N: ...");
//   - invalid UTF-8 in a string or key ("invalid UTF-8 at byte N: ...");
//   - nesting deeper than 64 arrays/objects (at the path where it starts);
//   - a repeated key (at its path; JSON parsers usually keep one value silently);
//   - a number that overflows a double, e.g. 1e999 (at its path, with the byte);
//   - a text longer than limits.max_text_bytes;
//   - schema problems: unknown fields, wrong types, empty axes, repeated axis values,
//     non-finite or out-of-range values, a grid larger than limits.max_jobs.
// At most kMaxProblems are listed (see there).
Validated<SweepSpec> ParseSweepSpecText(std::string_view text, const SpecLimits& limits = {});
// The same for a document already parsed (no text-level checks; values quoted in reasons are
// cut short and never recursed into deeply, so any document is safe here too).
Validated<SweepSpec> ParseSweepSpec(const nlohmann::json& doc, const SpecLimits& limits = {});
// Shorthands for ParseSweepSpecText. (A string literal is text: the const char* overload
// keeps it from becoming a JSON string.)
Validated<SweepSpec> ParseSweepSpec(const std::string& text, const SpecLimits& limits = {});
Validated<SweepSpec> ParseSweepSpec(const char* text, const SpecLimits& limits = {});

// The flat job spec of `grainsweep simulate` (DESIGN.md §2): the same text-level problems and
// guarantees as ParseSweepSpecText (limit: SpecLimits{}.max_text_bytes), then its own schema.
Validated<dem::JobParams> ParseJobSpecText(std::string_view text);
Validated<dem::JobParams> ParseJobSpec(const nlohmann::json& doc);
Validated<dem::JobParams> ParseJobSpec(const std::string& text);  // ParseJobSpecText
Validated<dem::JobParams> ParseJobSpec(const char* text);         // ParseJobSpecText

// The Cartesian product of the axes. Order, outermost first: N, seed, pressure_hat, mu,
// omega_hat_over_2pi, gamma0 (so consecutive jobs share a prepared packing). "job" in
// mu_growth / mu_compression becomes the job's mu.
std::vector<dem::JobParams> Expand(const SweepSpec& spec);
// One job of the spec's protocol at the given point (as Expand makes each; the point need not be
// on the grid: a refine round's amplitudes are not).
dem::JobParams JobOf(const SweepSpec& spec, int n, std::uint64_t seed, double pressure_hat,
                     double mu, double omega_hat_over_2pi, double gamma0_eff);
// The shear jobs that refinement of fit group (mu, omega, n) may add: the spec's max_jobs shared
// out equally among its groups (N x mu x omega, in the spec's order), the first ones one more when
// it does not divide (pool/refine.h); 0 without "refine" or when the group is not the spec's.
int RefineShare(const SweepSpec& spec, double mu, double omega_hat_over_2pi, int n);
std::int64_t JobCount(const SweepSpec& spec);  // Expand(spec).size(), without expanding

// Canonical JSON of everything that changes a result, keys sorted, plus "engine":
// dem::kEngineVersion. CanonicalJob holds every field of JobParams ("preparation" and
// "shear" nested). CanonicalPreparation holds N, seed, pressure_hat and "preparation" only:
// mu enters it only through the resolved mu_growth / mu_compression, so with a frictionless
// preparation one packing serves every mu, gamma0 and omega at a pressure.
nlohmann::json CanonicalJob(const dem::JobParams& job);
nlohmann::json CanonicalPreparation(const dem::JobParams& job);

// The text that is hashed: no whitespace, keys sorted, integers as integers and doubles in
// their shortest round-trip form (so 1, 1.0 and 1e0 read into a double agree, as do 2e-3
// and 0.002; -0.0 is written as 0). Independent of the JSON library's number formatting.
std::string CanonicalDump(const nlohmann::json& canonical);

// Lowercase hex SHA-256 of CanonicalDump(CanonicalJob(job)) / (CanonicalPreparation(job)).
std::string JobKey(const dem::JobParams& job);
std::string PrepKey(const dem::JobParams& job);

// The canonical text of a job's "preparation" and "shear" objects: the same for every job of
// one protocol, so a large grid computes it once and its keys cost a hash each.
struct CanonicalProtocolText {
  std::string preparation, shear;
};
CanonicalProtocolText CanonicalProtocolOf(const dem::JobParams& job);
// CanonicalDump(CanonicalJob(job)), given CanonicalProtocolOf(job); and its key.
std::string CanonicalJobText(const dem::JobParams& job, const CanonicalProtocolText& protocol);
std::string JobKey(const dem::JobParams& job, const CanonicalProtocolText& protocol);

// The job as the flat JSON job spec, every protocol field written out (round-trips through
// ParseJobSpec).
nlohmann::json JobToJson(const dem::JobParams& job);
// The job's point of the grid: N, seed, mu, pressure_hat, gamma0_eff and omega_hat_over_2pi, as
// the top level of the job spec, of CanonicalJob and of a job's result.json hold them.
nlohmann::json GridPointJson(const dem::JobParams& job);

// Any JSON text (a worker's report, say) read with the spec reader's guarantees: syntax
// errors, invalid UTF-8, overflowing numbers, repeated keys and nesting deeper than 64 levels
// are problems, never exceptions or deep recursion.
std::optional<nlohmann::json> ReadJsonText(std::string_view text, std::vector<Problem>& problems);

// "field: reason; field: reason" for messages on stderr (a problem of the whole document
// shows its reason alone).
std::string FormatProblems(const std::vector<Problem>& problems);

// The values a numeric field accepts, as the parsers check them.
struct NumberRange {
  double min = 0, max = 0;  // +-infinity: unbounded
  bool min_exclusive = false, max_exclusive = false;
  bool integer = false;  // 3.0 is an integer, 3.5 is not
  std::int64_t multiple_of = 1;
};

// A field the parser knows, as a dotted path ("grid.mu", "grid.mu.logspace.num",
// "protocol.preparation.dt"); range is set for numbers (for lists and axes: each value).
struct FieldRule {
  std::string path;
  std::optional<NumberRange> range;
  bool job_allowed = false;  // the string "job" is accepted too
};
std::vector<FieldRule> SweepSpecFields();
std::vector<FieldRule> JobSpecFields();

}  // namespace gs
