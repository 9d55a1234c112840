// A campaign as one table: a row per shear job (not per data directory), in job-id order, with
// the job's id, key and state, its parameters, and every measured quantity of its result with
// its `_err` (empty while the job is not done, or when its stored result failed its integrity
// check). `grainsweep export` and GET /api/campaigns/ID/results?format=csv|json write it.
//
// Columns, in order: job_id, key, state, N, seed, mu, pressure_hat, gamma0_eff,
// gamma0_over_pressure, omega_hat_over_2pi, cycles_discard, cycles_average, samples_per_cycle,
// dt; cycles_discarded, steady_t_storage, steady_t_loss (what cycles_discard "auto" chose, from
// result.json); then q, q_err for each quantity of result.json (storage_modulus, loss_modulus, ...
// in the order of README "Files", then any others a result holds, sorted). The CSV has one header
// line, no quoted cells (keys and states are plain words), numbers in their shortest round-trip
// form and an empty cell for a missing value: pandas reads it as it is, and `grainsweep fit` reads
// it as a table of moduli (a table with a `state` column is an export: rows not done are skipped).
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "base/status.h"
#include "store/store.h"

namespace gs::service {

struct ExportTable {
  enum class Type { kInteger, kReal, kText };
  struct Column {
    std::string name;
    Type type = Type::kReal;
  };
  std::int64_t campaign_id = 0;
  std::string campaign_name;
  std::vector<Column> columns;
  // rows[i][c] is null (missing), a number, or a string, as columns[c].type says.
  std::vector<std::vector<nlohmann::json>> rows;
};

// The table of campaign `id` (kNotFound for an unknown id).
base::Result<ExportTable> CampaignExport(store::Store& store, std::int64_t id);

std::string ExportCsv(const ExportTable& table);
// {"campaign_id", "name", "columns": [names], "rows": [{column: value or null}]}:
// pandas.DataFrame(doc["rows"]) is the table.
nlohmann::json ExportJson(const ExportTable& table);
// The table back from ExportJson's document (an export fetched from a server); kInvalidArgument
// naming what is wrong when the document is not one.
base::Result<ExportTable> ExportFromJson(const nlohmann::json& doc);
// HDF5 at `path` (written atomically): one dataset per column at the root, of the column's
// length (int64; float64 with NaN for a missing value, also for an integer column with gaps;
// or variable-length UTF-8 strings), and
// the root attributes campaign_id, name and columns (the column names, comma-separated, in
// order).
base::Status WriteExportH5(const std::string& path, const ExportTable& table);

}  // namespace gs::service
