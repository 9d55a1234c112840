#include "service/export.h"

#include <charconv>
#include <cmath>
#include <map>
#include <set>
#include <unordered_map>

#include "hdf5_file.h"
#include "pool/pool.h"

namespace gs::service {
namespace {

using nlohmann::json;
using Type = ExportTable::Type;

// The quantities of result.json (runner/job_output.cpp), in the order README "Files" lists them.
constexpr const char* kQuantities[] = {"storage_modulus",
                                       "loss_modulus",
                                       "storage_modulus_h1",
                                       "loss_modulus_h1",
                                       "storage_modulus_m",
                                       "storage_modulus_l",
                                       "viscosity_m",
                                       "viscosity_l",
                                       "stiffening_ratio",
                                       "thickening_ratio",
                                       "mean_shear_stress",
                                       "mu_macro",
                                       "coupled_stress_ratio_max",
                                       "phi_mean",
                                       "phi_amplitude",
                                       "ly_mean",
                                       "ly_amplitude",
                                       "z_mean",
                                       "z_amplitude",
                                       "pressure_measured",
                                       "wall_shear_deviation",
                                       "zeta_n_b_strain_zero",
                                       "zeta_t_c_strain_zero",
                                       "zeta_n_b_strain_max",
                                       "zeta_t_c_strain_max"};

constexpr const char* kProtocolColumns[] = {"cycles_discard", "cycles_average", "samples_per_cycle",
                                            "dt"};

// What the steady-state test of cycles_discard "auto" decided, from result.json (integer, real,
// real): the cycles discarded and the test's statistics.
constexpr const char* kDiscardColumns[] = {"cycles_discarded", "steady_t_storage", "steady_t_loss"};

json Finite(const json& v) {
  if (!v.is_number()) return nullptr;
  if (v.is_number_float() && !std::isfinite(v.get<double>())) return nullptr;
  return v;
}

std::string FormatNumber(const json& v) {
  if (v.is_number_integer()) return v.dump();
  const double d = v.get<double>();
  char buf[64];
  const auto [end, ec] = std::to_chars(buf, buf + sizeof buf, d);
  if (ec != std::errc()) return "";
  return std::string(buf, end);
}

constexpr std::int64_t kPage = 1000;

bool HasNull(const ExportTable& t, std::size_t column) {
  for (const auto& row : t.rows) {
    if (row[column].is_null()) return true;
  }
  return false;
}

}  // namespace

base::Result<ExportTable> CampaignExport(store::Store& store, std::int64_t id) {
  auto campaign = store.GetCampaign(id);
  if (!campaign.ok()) return campaign.status();
  std::vector<store::Job> jobs;
  for (std::int64_t offset = 0;; offset += kPage) {
    auto page = store.ListCampaignJobs(id, std::nullopt, offset, kPage);
    if (!page.ok()) return page.status();
    for (store::Job& j : page->jobs) {
      if (j.kind == store::JobKind::kShear) jobs.push_back(std::move(j));
    }
    if (static_cast<std::int64_t>(page->jobs.size()) < kPage) break;
  }
  auto results = store.CampaignResults(id);
  if (!results.ok()) return results.status();
  std::unordered_map<std::int64_t, json> result_of;
  std::set<std::string> extra;
  const std::set<std::string> known(std::begin(kQuantities), std::end(kQuantities));
  for (const store::ResultRow& r : *results) {
    if (!pool::ResultIsConsistent(r)) continue;  // served by no view: its cells stay empty
    json doc = json::parse(r.result_json, nullptr, false);
    if (!doc.is_object()) continue;
    for (const auto& [key, value] : doc.items()) {
      if (value.is_number() && doc.contains(key + "_err") && !known.count(key)) extra.insert(key);
    }
    result_of.emplace(r.job_id, std::move(doc));
  }

  ExportTable t;
  t.campaign_id = id;
  t.campaign_name = campaign->name;
  t.columns = {{"job_id", Type::kInteger},
               {"key", Type::kText},
               {"state", Type::kText},
               {"N", Type::kInteger},
               {"seed", Type::kInteger},
               {"mu", Type::kReal},
               {"pressure_hat", Type::kReal},
               {"gamma0_eff", Type::kReal},
               {"gamma0_over_pressure", Type::kReal},
               {"omega_hat_over_2pi", Type::kReal}};
  for (const char* name : kProtocolColumns) {
    t.columns.push_back({name, std::string(name) == "dt" ? Type::kReal : Type::kInteger});
  }
  t.columns.push_back({kDiscardColumns[0], Type::kInteger});
  t.columns.push_back({kDiscardColumns[1], Type::kReal});
  t.columns.push_back({kDiscardColumns[2], Type::kReal});
  std::vector<std::string> quantities(std::begin(kQuantities), std::end(kQuantities));
  quantities.insert(quantities.end(), extra.begin(), extra.end());
  for (const std::string& q : quantities) {
    t.columns.push_back({q, Type::kReal});
    t.columns.push_back({q + "_err", Type::kReal});
  }

  t.rows.reserve(jobs.size());
  for (const store::Job& j : jobs) {
    std::vector<json> row;
    row.reserve(t.columns.size());
    const store::JobPoint& p = j.point;
    row.insert(row.end(),
               {j.id, j.key, store::StateName(j.state), p.N, p.seed, p.mu, p.pressure_hat,
                p.gamma0_eff, p.gamma0_eff / p.pressure_hat, p.omega_hat_over_2pi});
    const json params = json::parse(j.params_json, nullptr, false);
    const json* protocol =
        params.is_object() && params.contains("protocol") ? &params["protocol"] : nullptr;
    for (const char* name : kProtocolColumns) {
      row.push_back(protocol && protocol->contains(name) ? Finite((*protocol)[name]) : nullptr);
    }
    auto it = result_of.find(j.id);
    const bool done = j.state == store::JobState::kDone && it != result_of.end();
    const json* steady =
        done && it->second.contains("steady_state") && it->second["steady_state"].is_object()
            ? &it->second["steady_state"]
            : nullptr;
    row.push_back(done && it->second.contains("cycles_discarded")
                      ? Finite(it->second["cycles_discarded"])
                      : nullptr);
    for (const char* name : {"t_storage", "t_loss"}) {
      row.push_back(steady && steady->contains(name) ? Finite((*steady)[name]) : nullptr);
    }
    for (const std::string& q : quantities) {
      for (const std::string& name : {q, q + "_err"}) {
        row.push_back(done && it->second.contains(name) ? Finite(it->second[name]) : nullptr);
      }
    }
    t.rows.push_back(std::move(row));
  }
  return t;
}

std::string ExportCsv(const ExportTable& t) {
  std::string out;
  for (std::size_t c = 0; c < t.columns.size(); ++c) {
    if (c) out += ',';
    out += t.columns[c].name;
  }
  out += '\n';
  for (const auto& row : t.rows) {
    for (std::size_t c = 0; c < row.size(); ++c) {
      if (c) out += ',';
      const json& v = row[c];
      if (v.is_string()) {
        out += v.get<std::string>();
      } else if (v.is_number()) {
        out += FormatNumber(v);
      }
    }
    out += '\n';
  }
  return out;
}

json ExportJson(const ExportTable& t) {
  json names = json::array();
  for (const auto& c : t.columns) names.push_back(c.name);
  json rows = json::array();
  for (const auto& row : t.rows) {
    json r = json::object();
    for (std::size_t c = 0; c < row.size(); ++c) r[t.columns[c].name] = row[c];
    rows.push_back(std::move(r));
  }
  return {{"campaign_id", t.campaign_id},
          {"name", t.campaign_name},
          {"columns", names},
          {"rows", rows}};
}

base::Result<ExportTable> ExportFromJson(const json& doc) {
  auto bad = [](const std::string& what) {
    return base::Status::InvalidArgument("not a campaign export: " + what);
  };
  if (!doc.is_object() || !doc.contains("columns") || !doc["columns"].is_array() ||
      !doc.contains("rows") || !doc["rows"].is_array()) {
    return bad("expected an object with \"columns\" and \"rows\" lists");
  }
  ExportTable t;
  t.campaign_id = doc.value("campaign_id", std::int64_t{0});
  t.campaign_name = doc.value("name", std::string());
  for (const json& name : doc["columns"]) {
    if (!name.is_string()) return bad("a column name is not a string");
    t.columns.push_back({name.get<std::string>(), Type::kReal});
  }
  for (const json& r : doc["rows"]) {
    if (!r.is_object()) return bad("a row is not an object");
    std::vector<json> row;
    for (const auto& c : t.columns) row.push_back(r.contains(c.name) ? r[c.name] : json());
    t.rows.push_back(std::move(row));
  }
  // Column types from the values: text if any is a string, an integer if all are integers.
  for (std::size_t c = 0; c < t.columns.size(); ++c) {
    bool text = false, integer = true, any = false;
    for (const auto& row : t.rows) {
      const json& v = row[c];
      if (v.is_null()) {
        integer = false;
        continue;
      }
      any = true;
      if (v.is_string()) text = true;
      if (!v.is_number_integer()) integer = false;
      if (!v.is_string() && !v.is_number()) return bad("column " + t.columns[c].name);
    }
    t.columns[c].type = text ? Type::kText : (any && integer ? Type::kInteger : Type::kReal);
  }
  return t;
}

base::Status WriteExportH5(const std::string& path, const ExportTable& t) {
  auto file = dem::h5::File::Create(path);
  if (!file.ok()) return file.status();
  dem::h5::File& f = *file;
  std::string names;
  for (std::size_t c = 0; c < t.columns.size(); ++c) {
    const ExportTable::Column& col = t.columns[c];
    names += (c ? "," : "") + col.name;
    const std::string dataset = "/" + col.name;
    if (col.type == Type::kText) {
      std::vector<std::string> v;
      for (const auto& row : t.rows)
        v.push_back(row[c].is_string() ? row[c].get<std::string>() : "");
      GS_RETURN_IF_ERROR(f.WriteStringDataset(dataset, v));
    } else if (col.type == Type::kInteger && !HasNull(t, c)) {
      std::vector<std::int64_t> v;
      for (const auto& row : t.rows)
        v.push_back(row[c].is_number() ? row[c].get<std::int64_t>() : 0);
      GS_RETURN_IF_ERROR(f.WriteDataset(dataset, std::span<const std::int64_t>(v)));
    } else {
      std::vector<double> v;
      for (const auto& row : t.rows) {
        v.push_back(row[c].is_number() ? row[c].get<double>() : std::nan(""));
      }
      GS_RETURN_IF_ERROR(f.WriteDataset(dataset, std::span<const double>(v)));
    }
  }
  GS_RETURN_IF_ERROR(f.WriteAttribute("/", "campaign_id", t.campaign_id));
  GS_RETURN_IF_ERROR(f.WriteAttribute("/", "name", t.campaign_name));
  GS_RETURN_IF_ERROR(f.WriteAttribute("/", "columns", names));
  return f.Close();
}

}  // namespace gs::service
