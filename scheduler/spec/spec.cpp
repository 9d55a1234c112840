#include "spec/spec.h"

#include <array>
#include <cmath>
#include <cstddef>
#include <string_view>
#include <utility>

#include "spec/checks.h"
#include "spec/fields.h"
#include "spec/json_text.h"

namespace gs {
namespace {

using nlohmann::json;
using spec_internal::Checker;
using spec_internal::Element;
using spec_internal::FormatNumber;
using spec_internal::Member;
using spec_internal::Protocol;
using spec_internal::ProtocolField;

constexpr std::size_t kMaxNameLength = 200;

constexpr std::array<std::string_view, 7> kSweepKeys = {"name", "grid",    "system", "protocol",
                                                        "fit",  "contact", "refine"};
constexpr std::array<std::string_view, 1> kContactKeys = {"lever_arm"};
constexpr std::array<std::string_view, 2> kSystemKeys = {"N", "seeds"};
constexpr std::array<std::string_view, 1> kFitKeys = {"beta_range"};
constexpr std::array<std::string_view, 3> kRefineKeys = {"target_error", "max_jobs", "batch"};
constexpr std::array<std::string_view, 2> kRefineTargetKeys = {"beta_prime", "beta_double_prime"};
constexpr std::array<std::string_view, 2> kSpaceKinds = {"logspace", "linspace"};
constexpr std::array<std::string_view, 3> kSpaceKeys = {"from", "to", "num"};

// The job spec's own fields; "protocol" is read like a sweep spec's.
struct JobField {
  std::string_view key;
  NumberRange range;
  bool required;
  void (*set)(dem::JobParams&, double);
};

// clang-format off
const std::array<JobField, 6> kJobFields = {{
  {"N", spec_internal::kN, true,
   [](dem::JobParams& j, double v) { j.N = static_cast<int>(v); }},
  {"seed", spec_internal::kSeed, false,
   [](dem::JobParams& j, double v) { j.seed = static_cast<std::uint64_t>(v); }},
  {"mu", spec_internal::kMu, true, [](dem::JobParams& j, double v) { j.mu = v; }},
  {"pressure_hat", spec_internal::kPressureHat, true,
   [](dem::JobParams& j, double v) { j.pressure_hat = v; }},
  {"gamma0_eff", spec_internal::kGamma0, true,
   [](dem::JobParams& j, double v) { j.gamma0_eff = v; }},
  {"omega_hat_over_2pi", spec_internal::kOmega, true,
   [](dem::JobParams& j, double v) { j.omega_hat_over_2pi = v; }},
}};
// clang-format on

std::vector<std::string_view> JobKeys() {
  std::vector<std::string_view> keys;
  for (const JobField& f : kJobFields) keys.push_back(f.key);
  keys.push_back("protocol");
  keys.push_back("contact");
  return keys;
}

// "contact": {"lever_arm": "radius" | "contact_point"}, optional; absent means the seed's
// "radius".
dem::LeverArm ReadContact(Checker& c, const json& doc) {
  const auto it = doc.find("contact");
  if (it == doc.end()) return dem::LeverArm::kRadius;
  const json* contact = c.ReadObject(*it, "contact", kContactKeys);
  if (contact == nullptr) return dem::LeverArm::kRadius;
  const auto arm = contact->find("lever_arm");
  if (arm == contact->end()) return dem::LeverArm::kRadius;
  const auto text = c.ReadString(*arm, "contact.lever_arm");
  if (!text) return dem::LeverArm::kRadius;
  if (*text == "radius") return dem::LeverArm::kRadius;
  if (*text == "contact_point") return dem::LeverArm::kContactPoint;
  c.Add("contact.lever_arm",
        "must be \"radius\" or \"contact_point\", not " + spec_internal::Quote(*text));
  return dem::LeverArm::kRadius;
}

template <std::size_t n>
std::vector<std::string_view> KeysOf(const std::array<ProtocolField, n>& fields) {
  std::vector<std::string_view> keys;
  for (const ProtocolField& f : fields) keys.push_back(f.key);
  return keys;
}

std::vector<std::string_view> GridKeys() {
  std::vector<std::string_view> keys;
  for (const auto& axis : spec_internal::kAxes) keys.push_back(axis.key);
  return keys;
}

std::vector<std::string_view> ProtocolKeys() {
  std::vector<std::string_view> keys = KeysOf(spec_internal::kShearFields);
  keys.push_back(spec_internal::kCyclesDiscardMin);
  keys.push_back(spec_internal::kCyclesDiscardMax);
  keys.push_back("preparation");
  return keys;
}

// ---- protocol ----------------------------------------------------------------------------

void ReadProtocolField(Checker& c, const json& v, const std::string& path, const ProtocolField& f,
                       Protocol& p) {
  if (f.job_flag != nullptr && v.is_string()) {
    if (v.get<std::string>() == "job") {
      p.*f.job_flag = true;
    } else {
      c.Add(path, "must be a number " + spec_internal::DescribeRange(f.range) +
                      " or \"job\" (the job's mu), got string " + spec_internal::Shown(v));
    }
    return;
  }
  if (const auto x = c.ReadNumber(v, path, f.range)) {
    f.set(p, *x);
    if (f.job_flag != nullptr) p.*f.job_flag = false;
  }
}

template <std::size_t n>
void ReadProtocolFields(Checker& c, const json& obj, const std::string& path,
                        const std::array<ProtocolField, n>& fields, Protocol& p) {
  for (const ProtocolField& f : fields) {
    if (const auto it = obj.find(f.key); it != obj.end()) {
      ReadProtocolField(c, *it, Member(path, f.key), f, p);
    }
  }
}

void CheckCompressionCaps(Checker& c, const std::string& path, const dem::PreparationParams& prep) {
  if (prep.compress_step_cap < 2 * prep.compress_window) {
    c.Add(Member(path, "compress_step_cap"), "must allow at least two compress_window windows (" +
                                                 std::to_string(2 * prep.compress_window) +
                                                 " steps), got " +
                                                 std::to_string(prep.compress_step_cap));
  }
}

void ReadPreparation(Checker& c, const json& v, const std::string& path, Protocol& p) {
  const json* obj = c.ReadObject(v, path, KeysOf(spec_internal::kPreparationFields));
  if (obj == nullptr) return;
  const std::size_t before = c.count();
  ReadProtocolFields(c, *obj, path, spec_internal::kPreparationFields, p);
  if (c.count() == before) CheckCompressionCaps(c, path, p.prep);
}

// cycles_discard "auto" and its bounds (the number form is the table's); removes the string
// from obj so that the table does not read it as a number.
void ReadSteadyDiscard(Checker& c, json& obj, const std::string& path, Protocol& p) {
  dem::SteadyDiscard& sd = p.shear.steady;
  if (const auto it = obj.find("cycles_discard"); it != obj.end() && it->is_string()) {
    if (it->get<std::string>() == "auto") {
      sd.on = true;
    } else {
      const NumberRange& range = spec_internal::kShearFields[0].range;
      c.Add(Member(path, "cycles_discard"),
            "must be an integer " + spec_internal::DescribeRange(range) +
                " or \"auto\" (until G' and G'' are steady), got string " +
                spec_internal::Shown(*it));
    }
    obj.erase(it);
  }
  bool bounds_ok = true;
  for (const std::string_view key :
       {spec_internal::kCyclesDiscardMin, spec_internal::kCyclesDiscardMax}) {
    const auto it = obj.find(key);
    if (it == obj.end()) continue;
    const std::string field = Member(path, key);
    if (!sd.on) {
      c.Add(field, "only with \"cycles_discard\": \"auto\"");
      bounds_ok = false;
    } else if (const auto x = c.ReadNumber(*it, field, spec_internal::kSteadyBound)) {
      (key == spec_internal::kCyclesDiscardMin ? sd.min : sd.max) = static_cast<int>(*x);
    } else {
      bounds_ok = false;
    }
  }
  if (sd.on && bounds_ok && sd.max < sd.min) {
    c.Add(Member(path, spec_internal::kCyclesDiscardMax),
          "must be >= cycles_discard_min (" + std::to_string(sd.min) + "), got " +
              std::to_string(sd.max) +
              (obj.contains(spec_internal::kCyclesDiscardMax) ? std::string()
                                                              : std::string(" (the default)")));
  }
}

// Fields of "protocol" first, so that preparation.dt overrides what protocol.dt set.
Protocol ReadProtocol(Checker& c, const json* v, const std::string& path) {
  Protocol p;
  if (v == nullptr) return p;
  const json* read = c.ReadObject(*v, path, ProtocolKeys());
  if (read == nullptr) return p;
  json rest = *read;
  const json* obj = &rest;
  ReadSteadyDiscard(c, rest, path, p);
  ReadProtocolFields(c, *obj, path, spec_internal::kShearFields, p);
  if (const auto it = obj->find("preparation"); it != obj->end()) {
    ReadPreparation(c, *it, Member(path, "preparation"), p);
  }
  return p;
}

// ---- axes --------------------------------------------------------------------------------

// The values of one axis; count is known even when some values are bad (for the grid size).
struct AxisValues {
  std::optional<std::int64_t> count;
  std::vector<double> values;
  std::vector<std::string> paths;  // where each value came from, for later problems
};

std::vector<double> Space(double from, double to, std::int64_t num, bool logarithmic) {
  if (num == 1) return {from};
  // Exponents in base 10, multiplied before dividing, so that decades come out exact and a
  // logspace through 1e-4 and a list holding 1e-4 give the same job.
  const double a = logarithmic ? std::log10(from) : from;
  const double b = logarithmic ? std::log10(to) : to;
  std::vector<double> values(static_cast<std::size_t>(num));
  for (std::int64_t i = 0; i < num; ++i) {
    const double t = a + (b - a) * static_cast<double>(i) / static_cast<double>(num - 1);
    values[static_cast<std::size_t>(i)] = logarithmic ? std::pow(10.0, t) : t;
  }
  values.front() = from;
  values.back() = to;
  return values;
}

AxisValues ReadSpace(Checker& c, const json& v, const std::string& path, NumberRange range,
                     bool logarithmic, std::int64_t max_jobs) {
  AxisValues axis;
  const json* obj = c.ReadObject(v, path, kSpaceKeys);
  if (obj == nullptr) return axis;
  if (logarithmic) range = spec_internal::LogspaceRange(range);
  std::optional<double> ends[2];
  const char* end_keys[2] = {"from", "to"};
  for (int i = 0; i < 2; ++i) {
    if (const json* e = c.Require(*obj, path, end_keys[i])) {
      ends[i] = c.ReadNumber(*e, Member(path, end_keys[i]), range);
    }
  }
  std::optional<double> num;
  if (const json* n = c.Require(*obj, path, "num")) {
    num = c.ReadNumber(*n, Member(path, "num"), spec_internal::kSpaceNum);
  }
  if (num && *num > static_cast<double>(max_jobs)) {
    c.Add(Member(path, "num"), "gives more values than the limit of " + std::to_string(max_jobs) +
                                   " jobs for the whole grid, got " + FormatNumber(*num));
    num.reset();
  }
  if (!num) return axis;
  axis.count = static_cast<std::int64_t>(*num);
  if (ends[0] && ends[1]) {
    axis.values = Space(*ends[0], *ends[1], *axis.count, logarithmic);
    axis.paths.assign(axis.values.size(), path);
  }
  return axis;
}

AxisValues ReadList(Checker& c, const json& v, const std::string& path, const NumberRange& range) {
  AxisValues axis;
  if (v.empty()) {
    c.Add(path, "must not be empty");
    return axis;
  }
  axis.count = static_cast<std::int64_t>(v.size());
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (const auto x = c.ReadNumber(v[i], Element(path, i), range)) {
      axis.values.push_back(*x);
      axis.paths.push_back(Element(path, i));
    }
  }
  return axis;
}

AxisValues ReadAxis(Checker& c, const json& v, const std::string& path, const NumberRange& range,
                    std::int64_t max_jobs) {
  if (v.is_number()) {
    AxisValues axis;
    axis.count = 1;
    if (const auto x = c.ReadNumber(v, path, range)) {
      axis.values = {*x};
      axis.paths = {path};
    }
    return axis;
  }
  if (v.is_array()) return ReadList(c, v, path, range);
  if (!v.is_object()) {
    c.Add(path, std::string("must be a number, a list of numbers, {\"logspace\": {...}} or "
                            "{\"linspace\": {...}}, got ") +
                    v.type_name());
    return {};
  }
  if (c.ReadObject(v, path, kSpaceKinds) == nullptr) return {};
  const bool log = v.contains("logspace"), lin = v.contains("linspace");
  if (log == lin) {
    c.Add(path, "must hold exactly one of \"logspace\" and \"linspace\"");
    return {};
  }
  const char* kind = log ? "logspace" : "linspace";
  return ReadSpace(c, v.at(kind), Member(path, kind), range, log, max_jobs);
}

// ---- sweep spec --------------------------------------------------------------------------

struct GridCounts {
  std::vector<std::optional<std::int64_t>> factors;
  std::vector<std::string> names;
  void Add(std::string name, std::optional<std::int64_t> count) {
    names.push_back(std::move(name));
    factors.push_back(count);
  }
};

std::size_t CountCharacters(const std::string& utf8) {
  std::size_t n = 0;
  for (unsigned char ch : utf8) n += (ch & 0xC0) != 0x80 ? 1 : 0;
  return n;
}

void ReadName(Checker& c, const json& doc, SweepSpec& spec) {
  const json* v = c.Require(doc, "", "name");
  if (v == nullptr) return;
  const auto name = c.ReadString(*v, "name");
  if (!name) return;
  if (name->empty()) return c.Add("name", "must not be empty");
  // Text input is UTF-8 by then; a document built in code might not be, and could not be stored.
  if (!spec_internal::IsUtf8(*name)) return c.Add("name", "must be UTF-8 text");
  if (CountCharacters(*name) > kMaxNameLength) {
    return c.Add("name", "must be at most " + std::to_string(kMaxNameLength) + " characters, got " +
                             std::to_string(CountCharacters(*name)));
  }
  for (unsigned char ch : *name) {
    if (ch < 0x20 || ch == 0x7f) return c.Add("name", "must not contain control characters");
  }
  spec.name = *name;
}

void CheckGammaProducts(Checker& c, const AxisValues& ratios, const std::vector<double>& pressures,
                        std::int64_t max_jobs) {
  // A product beyond the job limit is a grid-size problem already; checking it would take
  // ratios x pressures steps, which a short document can make huge.
  std::int64_t pairs = 0;
  if (__builtin_mul_overflow(static_cast<std::int64_t>(ratios.values.size()),
                             static_cast<std::int64_t>(pressures.size()), &pairs) ||
      pairs > max_jobs) {
    return;
  }
  std::string last_reported;
  for (std::size_t i = 0; i < ratios.values.size(); ++i) {
    for (double p : pressures) {
      const double g = ratios.values[i] * p;
      const auto& r = spec_internal::kGamma0;
      const bool ok = g > r.min && g <= r.max && std::isfinite(g);
      if (ok || ratios.paths[i] == last_reported) continue;
      c.Add(ratios.paths[i], "gives gamma0_eff = " + FormatNumber(g) +
                                 " at pressure_hat = " + FormatNumber(p) + "; gamma0_eff must be " +
                                 spec_internal::DescribeRange(r));
      last_reported = ratios.paths[i];
      break;
    }
  }
}

void ReadGrid(Checker& c, const json& doc, SweepSpec& spec, GridCounts& counts,
              std::int64_t max_jobs) {
  const json* v = c.Require(doc, "", "grid");
  const json* grid = v != nullptr ? c.ReadObject(*v, "grid", GridKeys()) : nullptr;
  if (grid == nullptr) return counts.Add("grid", std::nullopt);
  const bool by_value = grid->contains("gamma0_eff");
  const bool by_ratio = grid->contains("gamma0_over_pressure");
  if (by_value && by_ratio) {
    c.Add("grid", "give exactly one of gamma0_eff and gamma0_over_pressure, not both");
    counts.Add("gamma0", std::nullopt);
  }
  AxisValues ratios;
  for (const auto& axis : spec_internal::kAxes) {
    const bool gamma = axis.key == "gamma0_eff" || axis.key == "gamma0_over_pressure";
    const auto it = grid->find(axis.key);
    if (it == grid->end()) {
      if (gamma) continue;
      counts.Add(std::string(axis.key), std::nullopt);
      c.Add(Member("grid", axis.key), "required");
      continue;
    }
    const std::string path = Member("grid", axis.key);
    AxisValues values = ReadAxis(c, *it, path, axis.range, max_jobs);
    c.RejectRepeats(values.values, values.paths);
    counts.Add(std::string(axis.key), values.count);
    spec.*axis.values = values.values;
    if (axis.key == "gamma0_over_pressure") ratios = std::move(values);
  }
  if (!by_value && !by_ratio) {
    c.Add("grid.gamma0_eff", "required (or gamma0_over_pressure instead)");
    counts.Add("gamma0", std::nullopt);
  }
  if (by_ratio) CheckGammaProducts(c, ratios, spec.pressure_hat, max_jobs);
}

// A list of integers, or (allow_single) one integer standing for a list of one.
template <class T>
std::vector<T> ReadIntegers(Checker& c, const json& v, const std::string& path,
                            const NumberRange& range, bool allow_single,
                            std::optional<std::int64_t>& count) {
  AxisValues values;
  if (v.is_array()) {
    values = ReadList(c, v, path, range);
  } else if (allow_single && v.is_number()) {
    values.count = 1;
    if (const auto x = c.ReadNumber(v, path, range)) values = {1, {*x}, {path}};
  } else {
    c.Add(path, std::string("must be ") + (allow_single ? "an integer or " : "") +
                    "a list of integers, got " + v.type_name());
  }
  c.RejectRepeats(values.values, values.paths);
  count = values.count;
  std::vector<T> out;
  for (double x : values.values) out.push_back(static_cast<T>(x));
  return out;
}

void ReadSystem(Checker& c, const json& doc, SweepSpec& spec, GridCounts& counts) {
  const json* v = c.Require(doc, "", "system");
  const json* system = v != nullptr ? c.ReadObject(*v, "system", kSystemKeys) : nullptr;
  std::optional<std::int64_t> n_count, seed_count = 1;
  spec.seeds = {1};
  if (system != nullptr) {
    if (const json* n = c.Require(*system, "system", "N")) {
      spec.N = ReadIntegers<int>(c, *n, "system.N", spec_internal::kN, true, n_count);
    }
    if (const auto it = system->find("seeds"); it != system->end()) {
      spec.seeds = ReadIntegers<std::uint64_t>(c, *it, "system.seeds", spec_internal::kSeed, false,
                                               seed_count);
    }
  }
  counts.Add("N", n_count);
  counts.Add("seeds", seed_count);
}

void ReadFit(Checker& c, const json& doc, SweepSpec& spec) {
  const auto fit_it = doc.find("fit");
  if (fit_it == doc.end()) return;
  const json* fit = c.ReadObject(*fit_it, "fit", kFitKeys);
  if (fit == nullptr || !fit->contains("beta_range")) return;
  const json& range = fit->at("beta_range");
  if (!range.is_array() || range.size() != 2) {
    return c.Add("fit.beta_range",
                 "must be a list of two numbers [lo, hi], got " + spec_internal::Shown(range));
  }
  const auto lo = c.ReadNumber(range[0], "fit.beta_range[0]", spec_internal::kBeta);
  const auto hi = c.ReadNumber(range[1], "fit.beta_range[1]", spec_internal::kBeta);
  if (!lo || !hi) return;
  if (*lo >= *hi) {
    return c.Add("fit.beta_range", "must be increasing (lo < hi), got [" + FormatNumber(*lo) +
                                       ", " + FormatNumber(*hi) + "]");
  }
  spec.beta_min = *lo;
  spec.beta_max = *hi;
}

// "target_error": one number for both exponents, or one each.
bool ReadRefineTarget(Checker& c, const json& v, RefineSpec& out) {
  if (!v.is_object()) {
    const auto x = c.ReadNumber(v, "refine.target_error", spec_internal::kRefineTarget);
    out.target_beta_prime = out.target_beta_double_prime = x.value_or(0);
    return x.has_value();
  }
  const json* target = c.ReadObject(v, "refine.target_error", kRefineTargetKeys);
  if (target == nullptr) return false;
  bool ok = true;
  for (const auto& [key, into] : {std::pair{"beta_prime", &out.target_beta_prime},
                                  {"beta_double_prime", &out.target_beta_double_prime}}) {
    const json* e = c.Require(*target, "refine.target_error", key);
    const auto x = e ? c.ReadNumber(*e, std::string("refine.target_error.") + key,
                                    spec_internal::kRefineTarget)
                     : std::nullopt;
    *into = x.value_or(0);
    ok = ok && x.has_value();
  }
  return ok;
}

std::optional<RefineSpec> ReadRefine(Checker& c, const json& doc) {
  const auto it = doc.find("refine");
  if (it == doc.end()) return std::nullopt;
  const json* refine = c.ReadObject(*it, "refine", kRefineKeys);
  if (refine == nullptr) return std::nullopt;
  RefineSpec out;
  bool ok = true;
  if (const json* v = c.Require(*refine, "refine", "target_error")) {
    ok = ReadRefineTarget(c, *v, out) && ok;
  } else {
    ok = false;
  }
  if (const json* v = c.Require(*refine, "refine", "max_jobs")) {
    const auto x = c.ReadNumber(*v, "refine.max_jobs", spec_internal::kRefineMaxJobs);
    ok = ok && x.has_value();
    out.max_jobs = static_cast<int>(x.value_or(0));
  } else {
    ok = false;
  }
  if (const auto b = refine->find("batch"); b != refine->end()) {
    const auto x = c.ReadNumber(*b, "refine.batch", spec_internal::kRefineBatch);
    ok = ok && x.has_value();
    out.batch = static_cast<int>(x.value_or(0));
  }
  if (!ok) return std::nullopt;
  return out;
}

std::int64_t SaturatingProduct(const std::vector<std::int64_t>& factors) {
  std::int64_t product = 1;
  for (std::int64_t f : factors) {
    if (__builtin_mul_overflow(product, f, &product)) return INT64_MAX;
  }
  return product;
}

void CheckGridSize(Checker& c, const GridCounts& counts, std::int64_t max_jobs) {
  std::vector<std::int64_t> factors;
  std::string breakdown;
  for (std::size_t i = 0; i < counts.factors.size(); ++i) {
    if (!counts.factors[i]) return;
    factors.push_back(*counts.factors[i]);
    breakdown += (i == 0 ? "" : " x ") + std::to_string(*counts.factors[i]) + " " + counts.names[i];
  }
  const std::int64_t jobs = SaturatingProduct(factors);
  if (jobs > max_jobs) {
    c.Add("grid", "expands to " + (jobs == INT64_MAX ? "more than 2^63" : std::to_string(jobs)) +
                      " jobs (" + breakdown + "), above the limit of " + std::to_string(max_jobs));
  }
}

void CapProblems(std::vector<Problem>& problems) {
  if (problems.size() <= kMaxProblems) return;
  const std::size_t more = problems.size() - kMaxProblems;
  problems.resize(kMaxProblems);
  problems.push_back({"", "and " + std::to_string(more) + " more problems not listed"});
}

// Text to a document to a value: text-level problems (syntax, UTF-8, depth, repeated keys,
// overflowing numbers) come first; a document that parsed despite repeated keys is still
// checked against the schema, so that one reply lists everything.
template <class T, class FromDoc>
Validated<T> FromText(std::string_view text, std::size_t max_bytes, const FromDoc& from_doc) {
  Validated<T> out;
  if (text.size() > max_bytes) {
    out.problems.push_back({"", "the document is " + std::to_string(text.size()) +
                                    " bytes, above the limit of " + std::to_string(max_bytes)});
    return out;
  }
  std::vector<Problem> text_problems;
  const auto doc = spec_internal::ParseJsonText(text, text_problems);
  if (doc) {
    out = from_doc(*doc);
    if (!text_problems.empty()) out.value = {};
  }
  out.problems.insert(out.problems.begin(), text_problems.begin(), text_problems.end());
  CapProblems(out.problems);
  return out;
}

}  // namespace

namespace {

// Uncapped: the public functions cap the problems once, text problems included.
Validated<SweepSpec> ReadSweepSpec(const json& doc, const SpecLimits& limits) {
  Validated<SweepSpec> out;
  Checker c;
  if (c.ReadObject(doc, "", kSweepKeys) == nullptr) {
    out.problems = c.Take();
    return out;
  }
  SweepSpec spec;
  GridCounts counts;
  ReadName(c, doc, spec);
  ReadGrid(c, doc, spec, counts, limits.max_jobs);
  ReadSystem(c, doc, spec, counts);
  const auto protocol_it = doc.find("protocol");
  const Protocol protocol =
      ReadProtocol(c, protocol_it == doc.end() ? nullptr : &*protocol_it, "protocol");
  ReadFit(c, doc, spec);
  spec.lever_arm = ReadContact(c, doc);
  spec.refine = ReadRefine(c, doc);
  CheckGridSize(c, counts, limits.max_jobs);
  out.problems = c.Take();
  if (!out.problems.empty()) return out;
  spec.prep = protocol.prep;
  spec.shear = protocol.shear;
  spec.mu_growth_from_job = protocol.mu_growth_from_job;
  spec.mu_compression_from_job = protocol.mu_compression_from_job;
  spec.source = doc;
  out.value = std::move(spec);
  return out;
}

}  // namespace

Validated<SweepSpec> ParseSweepSpec(const json& doc, const SpecLimits& limits) {
  Validated<SweepSpec> out = ReadSweepSpec(doc, limits);
  CapProblems(out.problems);
  return out;
}

Validated<SweepSpec> ParseSweepSpecText(std::string_view text, const SpecLimits& limits) {
  return FromText<SweepSpec>(text, limits.max_text_bytes,
                             [&](const json& doc) { return ReadSweepSpec(doc, limits); });
}

Validated<SweepSpec> ParseSweepSpec(const std::string& text, const SpecLimits& limits) {
  return ParseSweepSpecText(text, limits);
}

Validated<SweepSpec> ParseSweepSpec(const char* text, const SpecLimits& limits) {
  return ParseSweepSpecText(text, limits);
}

// ---- job spec ----------------------------------------------------------------------------

namespace {

Validated<dem::JobParams> ReadJobSpec(const json& doc) {
  Validated<dem::JobParams> out;
  Checker c;
  if (c.ReadObject(doc, "", JobKeys()) == nullptr) {
    out.problems = c.Take();
    return out;
  }
  dem::JobParams job;
  for (const JobField& f : kJobFields) {
    if (!f.required && !doc.contains(f.key)) continue;
    if (const json* v = c.Require(doc, "", f.key)) {
      if (const auto x = c.ReadNumber(*v, std::string(f.key), f.range)) f.set(job, *x);
    }
  }
  const auto protocol_it = doc.find("protocol");
  const Protocol protocol =
      ReadProtocol(c, protocol_it == doc.end() ? nullptr : &*protocol_it, "protocol");
  job.lever_arm = ReadContact(c, doc);
  out.problems = c.Take();
  if (!out.problems.empty()) return out;
  job.prep = protocol.prep;
  job.shear = protocol.shear;
  if (protocol.mu_growth_from_job) job.prep.mu_growth = job.mu;
  if (protocol.mu_compression_from_job) job.prep.mu_compression = job.mu;
  out.value = job;
  return out;
}

}  // namespace

Validated<dem::JobParams> ParseJobSpec(const json& doc) {
  Validated<dem::JobParams> out = ReadJobSpec(doc);
  CapProblems(out.problems);
  return out;
}

Validated<dem::JobParams> ParseJobSpecText(std::string_view text) {
  return FromText<dem::JobParams>(text, SpecLimits{}.max_text_bytes,
                                  [](const json& doc) { return ReadJobSpec(doc); });
}

Validated<dem::JobParams> ParseJobSpec(const std::string& text) {
  return ParseJobSpecText(text);
}

Validated<dem::JobParams> ParseJobSpec(const char* text) {
  return ParseJobSpecText(text);
}

// ---- expansion ---------------------------------------------------------------------------

int RefineShare(const SweepSpec& spec, double mu, double omega_hat_over_2pi, int n) {
  if (!spec.refine) return 0;
  const long groups =
      static_cast<long>(spec.N.size() * spec.mu.size() * spec.omega_hat_over_2pi.size());
  if (groups == 0) return 0;
  long index = 0;
  for (int gn : spec.N) {
    for (double gmu : spec.mu) {
      for (double gomega : spec.omega_hat_over_2pi) {
        if (gn == n && gmu == mu && gomega == omega_hat_over_2pi) {
          const long max_jobs = spec.refine->max_jobs;
          return static_cast<int>(max_jobs / groups + (index < max_jobs % groups ? 1 : 0));
        }
        ++index;
      }
    }
  }
  return 0;
}

std::int64_t JobCount(const SweepSpec& spec) {
  const auto& gammas = spec.gamma0_eff.empty() ? spec.gamma0_over_pressure : spec.gamma0_eff;
  const std::vector<std::int64_t> factors = {
      static_cast<std::int64_t>(spec.N.size()),
      static_cast<std::int64_t>(spec.seeds.size()),
      static_cast<std::int64_t>(spec.pressure_hat.size()),
      static_cast<std::int64_t>(spec.mu.size()),
      static_cast<std::int64_t>(spec.omega_hat_over_2pi.size()),
      static_cast<std::int64_t>(gammas.size())};
  return SaturatingProduct(factors);
}

dem::JobParams JobOf(const SweepSpec& spec, int n, std::uint64_t seed, double pressure_hat,
                     double mu, double omega_hat_over_2pi, double gamma0_eff) {
  dem::JobParams job;
  job.prep = spec.prep;
  job.shear = spec.shear;
  job.lever_arm = spec.lever_arm;
  job.N = n;
  job.seed = seed;
  job.pressure_hat = pressure_hat;
  job.mu = mu;
  if (spec.mu_growth_from_job) job.prep.mu_growth = mu;
  if (spec.mu_compression_from_job) job.prep.mu_compression = mu;
  job.omega_hat_over_2pi = omega_hat_over_2pi;
  job.gamma0_eff = gamma0_eff;
  return job;
}

std::vector<dem::JobParams> Expand(const SweepSpec& spec) {
  const bool by_ratio = spec.gamma0_eff.empty();
  const auto& gammas = by_ratio ? spec.gamma0_over_pressure : spec.gamma0_eff;
  std::vector<dem::JobParams> jobs;
  jobs.reserve(static_cast<std::size_t>(JobCount(spec)));
  for (int n : spec.N) {
    for (std::uint64_t seed : spec.seeds) {
      for (double p : spec.pressure_hat) {
        for (double mu : spec.mu) {
          for (double omega : spec.omega_hat_over_2pi) {
            for (double g : gammas) {
              jobs.push_back(JobOf(spec, n, seed, p, mu, omega, by_ratio ? g * p : g));
            }
          }
        }
      }
    }
  }
  return jobs;
}

// ---- the fields, for the schema check ----------------------------------------------------

namespace {

template <std::size_t n>
void AddProtocolRules(std::vector<FieldRule>& rules, const std::string& path,
                      const std::array<ProtocolField, n>& fields) {
  for (const ProtocolField& f : fields) {
    rules.push_back({Member(path, f.key), f.range, f.job_flag != nullptr});
  }
}

void AddProtocolRules(std::vector<FieldRule>& rules) {
  rules.push_back({"protocol", std::nullopt});
  AddProtocolRules(rules, "protocol", spec_internal::kShearFields);
  for (const std::string_view key :
       {spec_internal::kCyclesDiscardMin, spec_internal::kCyclesDiscardMax}) {
    rules.push_back({Member("protocol", key), spec_internal::kSteadyBound});
  }
  rules.push_back({"protocol.preparation", std::nullopt});
  AddProtocolRules(rules, "protocol.preparation", spec_internal::kPreparationFields);
}

}  // namespace

std::vector<FieldRule> SweepSpecFields() {
  std::vector<FieldRule> rules = {{"name", std::nullopt}, {"grid", std::nullopt}};
  for (const auto& axis : spec_internal::kAxes) {
    const std::string path = Member("grid", axis.key);
    rules.push_back({path, axis.range});
    for (std::string_view kind : kSpaceKinds) {
      const std::string space = Member(path, kind);
      const NumberRange ends =
          kind == "logspace" ? spec_internal::LogspaceRange(axis.range) : axis.range;
      rules.push_back({space, std::nullopt});
      rules.push_back({Member(space, "from"), ends});
      rules.push_back({Member(space, "to"), ends});
      rules.push_back({Member(space, "num"), spec_internal::kSpaceNum});
    }
  }
  rules.push_back({"system", std::nullopt});
  rules.push_back({"system.N", spec_internal::kN});
  rules.push_back({"system.seeds", spec_internal::kSeed});
  AddProtocolRules(rules);
  rules.push_back({"fit", std::nullopt});
  rules.push_back({"fit.beta_range", spec_internal::kBeta});
  rules.push_back({"contact", std::nullopt});
  rules.push_back({"contact.lever_arm", std::nullopt});
  rules.push_back({"refine", std::nullopt});
  rules.push_back({"refine.target_error", spec_internal::kRefineTarget});
  rules.push_back({"refine.target_error.beta_prime", spec_internal::kRefineTarget});
  rules.push_back({"refine.target_error.beta_double_prime", spec_internal::kRefineTarget});
  rules.push_back({"refine.max_jobs", spec_internal::kRefineMaxJobs});
  rules.push_back({"refine.batch", spec_internal::kRefineBatch});
  return rules;
}

std::vector<FieldRule> JobSpecFields() {
  std::vector<FieldRule> rules;
  for (const JobField& f : kJobFields) rules.push_back({std::string(f.key), f.range});
  AddProtocolRules(rules);
  rules.push_back({"contact", std::nullopt});
  rules.push_back({"contact.lever_arm", std::nullopt});
  return rules;
}

}  // namespace gs
