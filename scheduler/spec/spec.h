// Sweep specs and job specs: parse, validate completely, expand, and key.
//
// Validation never stops at the first problem: every problem is listed with its field path
// (e.g. "grid.mu[0]", "system.N") and a reason. Nothing here touches a database or a file.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "dem/protocol_params.h"
#include "dem/status.h"

namespace gs {

struct Problem {
  std::string field;   // JSON path of the offending field, "" for the document itself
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
};

struct SweepSpec {
  std::string name;
  std::vector<double> pressure_hat;
  std::vector<double> gamma0_eff;              // empty when gamma0_over_pressure is used
  std::vector<double> gamma0_over_pressure;    // empty when gamma0_eff is used
  std::vector<double> omega_hat_over_2pi;
  std::vector<double> mu;
  std::vector<int> N;                          // system.N: a number or a list
  std::vector<std::uint64_t> seeds;
  dem::PreparationParams prep;                 // from "protocol"/"preparation" fields
  dem::ShearParams shear;
  double beta_min = 0.5, beta_max = 2.0;       // fit.beta_range
  nlohmann::json source;                       // the spec as submitted
};

// text: the JSON document. Syntax errors, numbers that overflow a double (1e999), unknown
// fields, wrong types, empty axes, non-finite or out-of-range values and a grid larger than
// limits.max_jobs are all reported as problems.
Validated<SweepSpec> ParseSweepSpec(const std::string& text, const SpecLimits& limits = {});
Validated<SweepSpec> ParseSweepSpec(const nlohmann::json& doc, const SpecLimits& limits = {});

// The flat job spec of `grainsweep simulate` (DESIGN.md §2).
Validated<dem::JobParams> ParseJobSpec(const std::string& text);
Validated<dem::JobParams> ParseJobSpec(const nlohmann::json& doc);

// The Cartesian product of the axes, in a fixed documented order.
std::vector<dem::JobParams> Expand(const SweepSpec& spec);

// Canonical JSON of everything that changes a result (numbers normalised so 1 and 1.0 agree,
// keys sorted) and the engine version; JobKey/PrepKey are hex content hashes of it.
nlohmann::json CanonicalJob(const dem::JobParams& job);
nlohmann::json CanonicalPreparation(const dem::JobParams& job);  // mu only if prep is frictional
std::string JobKey(const dem::JobParams& job);
std::string PrepKey(const dem::JobParams& job);

// The job as the flat JSON job spec (round-trips through ParseJobSpec).
nlohmann::json JobToJson(const dem::JobParams& job);

// "field: reason; field: reason" for messages on stderr.
std::string FormatProblems(const std::vector<Problem>& problems);

}  // namespace gs
