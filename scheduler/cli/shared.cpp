#include "cli/shared.h"

#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

#include "api/server.h"
#include "fit/fit.h"
#include "fit/refine.h"

namespace gs::cli {

void AddTargetOptionsTo(CLI::App* cmd, Target& t) {
  auto* server =
      cmd->add_option("--server", t.server, "URL of a grainsweep serve (http://host:port)");
  auto* db = cmd->add_option("--db", t.db, "the SQLite database (when no --server)")
                 ->capture_default_str();
  server->excludes(db);
  cmd->add_option("--token-file", t.token_file, "file holding the server's bearer token");
}

base::Result<std::unique_ptr<store::Store>> OpenExistingStore(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) {
    return base::Status::NotFound("no database at " + path +
                                  " (run, serve or submit create one; --db names another)");
  }
  return store::Store::Open(path);
}

base::Result<std::unique_ptr<api::ApiClient>> ClientOf(const Target& t) {
  if (t.server.rfind("http://", 0) != 0 && t.server.rfind("https://", 0) != 0) {
    return base::Status::InvalidArgument("--server " + t.server +
                                         ": the URL needs its scheme, e.g. http://" + t.server);
  }
  std::string token;
  if (!t.token_file.empty()) {
    auto read = api::ReadTokenFile(t.token_file);
    if (!read.ok()) return read.status();
    token = *read;
  }
  return std::make_unique<api::ApiClient>(t.server, token);
}

namespace {

nlohmann::json FitRows(const std::vector<store::ResultRow>& rows, const pool::FitRequest& request) {
  std::vector<fit::ModulusPoint> points;
  points.reserve(rows.size());
  for (const store::ResultRow& r : rows) {
    fit::ModulusPoint p;
    p.mu = r.point.mu;
    p.omega_hat_over_2pi = r.point.omega_hat_over_2pi;
    p.N = r.point.N;
    p.seed = static_cast<std::uint64_t>(r.point.seed);
    p.pressure_hat = r.point.pressure_hat;
    p.gamma0_eff = r.point.gamma0_eff;
    p.storage_modulus = r.columns.storage_modulus.value_or(fit::NaN);
    p.loss_modulus = r.columns.loss_modulus.value_or(fit::NaN);
    p.storage_modulus_err = r.columns.storage_modulus_err.value_or(fit::NaN);
    p.loss_modulus_err = r.columns.loss_modulus_err.value_or(fit::NaN);
    p.job_id = std::to_string(r.job_id);
    points.push_back(std::move(p));
  }
  fit::FitOptions options;
  options.beta_min = request.beta_min;
  options.beta_max = request.beta_max;
  options.provisional = request.provisional;
  if (request.quick) {
    options.bootstrap_replicas = 0;  // a provisional view: skip the bootstrap errors
    options.beta_scan_steps = 200;
  }
  nlohmann::json groups = fit::FitGroups(points, options);
  if (request.refine && groups.is_array()) {
    fit::RefineOptions refine;
    refine.target_beta_prime = request.refine->target_beta_prime;
    refine.target_beta_double_prime = request.refine->target_beta_double_prime;
    refine.batch = request.refine->batch;
    refine.jobs_per_amplitude = request.refine->jobs_per_amplitude;
    refine.min_relative_error = options.min_relative_error;
    for (nlohmann::json& group : groups) {
      const fit::RefinePlan plan =
          fit::ProposeAmplitudes(points, group, refine, request.refine->budget);
      nlohmann::json add = nlohmann::json::array();
      for (const fit::ProposedAmplitude& a : plan.add) {
        nlohmann::json one = {{"pressure_hat", a.pressure_hat},
                              {"gamma0_eff", a.gamma0_eff},
                              {"exponent", a.exponent},
                              {"reason", a.reason}};
        if (a.packing) one["seed"] = a.seed;
        add.push_back(std::move(one));
      }
      group["refine_plan"] = {{"done", plan.done}, {"why_done", plan.why_done}, {"add", add}};
    }
  }
  return groups;
}

}  // namespace

pool::Fitter CampaignFitter() {
  return FitRows;
}

CLI::Validator IntegerIn(long long lo, long long hi) {
  const std::string range = std::to_string(lo) + ".." + std::to_string(hi);
  return CLI::Validator(
      [lo, hi, range](std::string& text) -> std::string {
        long long v = 0;
        const char* end = text.data() + text.size();
        const auto [stop, ec] = std::from_chars(text.data(), end, v);
        if (ec != std::errc() || stop != end || text.empty() || v < lo || v > hi) {
          return "'" + text + "' is not an integer in " + range;
        }
        return {};
      },
      "INT in " + range);
}

CLI::Validator PositiveReal() {
  return CLI::Validator(
      [](std::string& text) -> std::string {
        double v = 0;
        const char* end = text.data() + text.size();
        const auto [stop, ec] = std::from_chars(text.data(), end, v);
        if (ec != std::errc() || stop != end || text.empty() || !(v > 0) || !std::isfinite(v)) {
          return "'" + text + "' is not a positive number";
        }
        return {};
      },
      "POSITIVE");
}

CLI::Validator RealIn(double lo, double hi) {
  auto shortest = [](double v) {
    char buf[32];
    const auto r = std::to_chars(buf, buf + sizeof buf, v);
    return std::string(buf, r.ptr);
  };
  const std::string range = shortest(lo) + ".." + shortest(hi);
  return CLI::Validator(
      [lo, hi, range](std::string& text) -> std::string {
        double v = 0;
        const char* end = text.data() + text.size();
        const auto [stop, ec] = std::from_chars(text.data(), end, v);
        if (ec != std::errc() || stop != end || text.empty() || !std::isfinite(v) || v < lo ||
            v > hi) {
          return "'" + text + "' is not a number in " + range;
        }
        return {};
      },
      range);
}

int ExitStatusOf(const base::Status& s) {
  if (s.ok()) return 0;
  if (s.code() == base::StatusCode::kInvalidArgument || s.code() == base::StatusCode::kNotFound) {
    return 2;
  }
  return 1;
}

int ExitStatusOfHttp(int status) {
  if (status >= 200 && status < 300) return 0;
  if (status == 400 || status == 404 || status == 413 || status == 422) return 2;
  return 1;
}

int Report(const std::string& cmd, const base::Status& s) {
  std::cerr << "grainsweep " << cmd << ": " << s.message() << "\n";
  return ExitStatusOf(s);
}

std::optional<std::string> ReadSpecText(const std::string& cmd, const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    std::cerr << "grainsweep " << cmd << ": cannot read " << path << "\n";
    return std::nullopt;
  }
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

std::optional<SweepSpec> LoadSpec(const std::string& cmd, const std::string& path,
                                  std::string* text_out) {
  std::optional<std::string> text = ReadSpecText(cmd, path);
  if (!text) return std::nullopt;
  auto spec = ParseSweepSpecText(*text);
  if (!spec.ok()) {
    std::cerr << "grainsweep " << cmd << ": invalid sweep spec " << path << ":\n";
    for (const Problem& p : spec.problems) {
      std::cerr << "  " << (p.field.empty() ? "(document)" : p.field) << ": " << p.reason << "\n";
    }
    return std::nullopt;
  }
  if (text_out) *text_out = std::move(*text);
  return std::move(spec.value);
}

}  // namespace gs::cli
