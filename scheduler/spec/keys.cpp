// The canonical form of a job, its content keys, and the job as a job spec.
#include <charconv>
#include <cmath>

#include "base/sha256.h"
#include "dem/version.h"
#include "spec/fields.h"
#include "spec/spec.h"

namespace gs {
namespace {

using nlohmann::json;
using spec_internal::Protocol;
using spec_internal::ProtocolField;

template <std::size_t n>
json FieldsToJson(const std::array<ProtocolField, n>& fields, const Protocol& p) {
  json out = json::object();
  for (const ProtocolField& f : fields) out[std::string(f.key)] = f.get(p);
  return out;
}

Protocol ProtocolOf(const dem::JobParams& job) {
  return {job.prep, job.shear, false, false};
}

void DumpNumber(double v, std::string& out) {
  if (!std::isfinite(v)) {
    out += "null";
    return;
  }
  if (v == 0) v = 0;  // -0.0 and 0.0 are the same setting
  char buffer[64];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, v);
  out.append(buffer, result.ptr);
}

void Dump(const json& v, std::string& out) {
  switch (v.type()) {
    case json::value_t::object: {
      out += '{';
      bool first = true;
      for (const auto& [key, value] : v.items()) {  // nlohmann::json keeps keys sorted
        if (!first) out += ',';
        first = false;
        out += json(key).dump();
        out += ':';
        Dump(value, out);
      }
      out += '}';
      return;
    }
    case json::value_t::array: {
      out += '[';
      for (std::size_t i = 0; i < v.size(); ++i) {
        if (i > 0) out += ',';
        Dump(v[i], out);
      }
      out += ']';
      return;
    }
    case json::value_t::number_float:
      return DumpNumber(v.get<double>(), out);
    case json::value_t::number_integer:
      out += std::to_string(v.get<std::int64_t>());
      return;
    case json::value_t::number_unsigned:
      out += std::to_string(v.get<std::uint64_t>());
      return;
    default:
      out += v.dump();  // strings, booleans, null
  }
}

// "contact" joins the canonical form only when it is not the seed's default, so that every
// key computed before the field existed stays what it was.
bool HasDefaultContact(const dem::JobParams& job) {
  return job.lever_arm == dem::LeverArm::kRadius;
}
json ContactJson(const dem::JobParams& job) {
  return {
      {"lever_arm", job.lever_arm == dem::LeverArm::kContactPoint ? "contact_point" : "radius"}};
}

json CanonicalJobWithoutContact(const dem::JobParams& job) {
  const Protocol p = ProtocolOf(job);
  json out = GridPointJson(job);
  out["engine"] = dem::kEngineVersion;
  out["preparation"] = FieldsToJson(spec_internal::kPreparationFields, p);
  out["shear"] = spec_internal::ShearToJson(p, true);
  return out;
}

}  // namespace

json CanonicalJob(const dem::JobParams& job) {
  json out = CanonicalJobWithoutContact(job);
  if (!HasDefaultContact(job)) out["contact"] = ContactJson(job);
  return out;
}

json CanonicalPreparation(const dem::JobParams& job) {
  json out = {{"engine", dem::kEngineVersion},
              {"N", job.N},
              {"seed", job.seed},
              {"pressure_hat", job.pressure_hat},
              {"preparation", FieldsToJson(spec_internal::kPreparationFields, ProtocolOf(job))}};
  // Without friction the lever arm moves nothing, and one packing serves both arms.
  if (!HasDefaultContact(job) && dem::PreparationHasFriction(job.prep)) {
    out["contact"] = ContactJson(job);
  }
  return out;
}

std::string CanonicalDump(const json& canonical) {
  std::string out;
  Dump(canonical, out);
  return out;
}

CanonicalProtocolText CanonicalProtocolOf(const dem::JobParams& job) {
  const Protocol p = ProtocolOf(job);
  return {CanonicalDump(FieldsToJson(spec_internal::kPreparationFields, p)),
          CanonicalDump(spec_internal::ShearToJson(p, true))};
}

std::string CanonicalJobText(const dem::JobParams& job, const CanonicalProtocolText& protocol) {
  // CanonicalDump(CanonicalJob(job)) written out: its keys in sorted order, the point's numbers
  // as Dump writes them, the protocol's objects as given.
  static const std::string engine = json(dem::kEngineVersion).dump();
  std::string out;
  out.reserve(96 + protocol.preparation.size() + protocol.shear.size());
  out += "{\"N\":";
  out += std::to_string(job.N);
  if (!HasDefaultContact(job)) {
    out += ",\"contact\":";
    out += ContactJson(job).dump();
  }
  out += ",\"engine\":";
  out += engine;
  out += ",\"gamma0_eff\":";
  DumpNumber(job.gamma0_eff, out);
  out += ",\"mu\":";
  DumpNumber(job.mu, out);
  out += ",\"omega_hat_over_2pi\":";
  DumpNumber(job.omega_hat_over_2pi, out);
  out += ",\"preparation\":";
  out += protocol.preparation;
  out += ",\"pressure_hat\":";
  DumpNumber(job.pressure_hat, out);
  out += ",\"seed\":";
  out += std::to_string(job.seed);
  out += ",\"shear\":";
  out += protocol.shear;
  out += '}';
  return out;
}

std::string JobKey(const dem::JobParams& job, const CanonicalProtocolText& protocol) {
  return base::Sha256Hex(CanonicalJobText(job, protocol));
}

std::string JobKey(const dem::JobParams& job) {
  return JobKey(job, CanonicalProtocolOf(job));
}

std::string PrepKey(const dem::JobParams& job) {
  return base::Sha256Hex(CanonicalDump(CanonicalPreparation(job)));
}

json JobToJson(const dem::JobParams& job) {
  const Protocol p = ProtocolOf(job);
  json protocol = spec_internal::ShearToJson(p, false);
  protocol["preparation"] = FieldsToJson(spec_internal::kPreparationFields, p);
  json out = GridPointJson(job);
  out["protocol"] = std::move(protocol);
  if (!HasDefaultContact(job)) out["contact"] = ContactJson(job);
  return out;
}

json GridPointJson(const dem::JobParams& job) {
  return {{"N", job.N},
          {"seed", job.seed},
          {"mu", job.mu},
          {"pressure_hat", job.pressure_hat},
          {"gamma0_eff", job.gamma0_eff},
          {"omega_hat_over_2pi", job.omega_hat_over_2pi}};
}

std::string FormatProblems(const std::vector<Problem>& problems) {
  std::string out;
  for (const Problem& p : problems) {
    if (!out.empty()) out += "; ";
    out += p.field.empty() ? p.reason : p.field + ": " + p.reason;
  }
  return out;
}

}  // namespace gs
