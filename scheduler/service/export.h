// A campaign as one table: a row per shear job (not per data directory), in job-id order, with
// the job's id, key and state, its parameters, and every measured quantity of its result with
// its `_err` (empty while the job is not done, or when its stored result failed its integrity
// check). `grainsweep export` and GET /api/campaigns/ID/results?format=csv|json write it.
//
// Columns, in order, the same for every campaign (ExportColumns): job_id, key, state, N, seed,
// mu, pressure_hat, gamma0_eff, gamma0_over_pressure, omega_hat_over_2pi, cycles_discard,
// cycles_average, samples_per_cycle, dt; cycles_discarded, steady_t_storage, steady_t_loss (what
// cycles_discard "auto" chose, from result.json); then q, q_err for each quantity the engine
// writes to result.json, in the order of README "Files" (storage_modulus, loss_modulus, ...,
// zeta_t_c_strain_max). A key of a stored result that is none of these is never exported (no
// column, no cell), whatever it holds. The CSV has one header line, no quoted cells (keys and
// states are plain words), numbers in their shortest round-trip form and an empty cell for a
// missing value: pandas reads it as it is, and `grainsweep fit` reads it as a table of moduli (a
// table with a `state` column is an export: rows not done are skipped).
//
// Memory: WriteCampaignExport reads the store kExportPage rows at a time (keyset by job id, one
// short read transaction per page, never the writer) and writes each row as it comes, so an
// export of any size holds one page; CampaignExport holds the whole table (HDF5, and an export
// fetched from a server).
#pragma once

#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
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

// The quantities of result.json (runner/job_output.cpp), each with its `_err`, in the order
// README "Files" lists them: the export's measured columns.
inline constexpr const char* kResultQuantities[] = {"storage_modulus",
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

// Rows read from the store at once by WriteCampaignExport and CampaignExport.
inline constexpr std::int64_t kExportPage = 256;

// The columns of every campaign's export, in order (see above).
const std::vector<ExportTable::Column>& ExportColumns();

// csv; json: ExportJson's document as the API sends it (no whitespace); json_indented: the same
// indented by one space a level (`grainsweep export --format json`).
enum class ExportFormat { kCsv, kJson, kJsonIndented };

// An export written a row at a time, to `sink` (called with consecutive pieces of the bytes;
// its first error stops the writer and is returned). The bytes are those of ExportCsv, or of
// ExportJson(table).dump() / .dump(1), for the same rows.
class ExportWriter {
 public:
  using Sink = std::function<base::Status(std::string_view bytes)>;
  ExportWriter(ExportFormat format, Sink sink);

  base::Status Begin(std::int64_t campaign_id, const std::string& campaign_name,
                     const std::vector<ExportTable::Column>& columns);
  // A row of as many cells as Begin's columns.
  base::Status Row(const std::vector<nlohmann::json>& row);
  base::Status End();

 private:
  void Cell(std::string& out, const nlohmann::json& v) const;

  ExportFormat format_;
  Sink sink_;
  std::vector<std::string> names_;   // JSON: each column's name, quoted
  std::vector<std::size_t> sorted_;  // JSON: the columns by name (a document's key order)
  std::int64_t rows_ = 0;
};

struct ExportWritten {
  std::int64_t rows = 0;
  std::int64_t columns = 0;
};

// The export of campaign `id` written to the open file descriptor `fd` (from its current
// offset, through a buffer of 64 KiB), a page of rows at a time. kNotFound for an unknown id;
// kResourceExhausted, its message saying "disk full", when the file system is full; kIOError
// for another write error.
base::Result<ExportWritten> WriteCampaignExport(store::Store& store, std::int64_t id,
                                                ExportFormat format, int fd);

// The whole table of campaign `id` in memory (kNotFound for an unknown id).
base::Result<ExportTable> CampaignExport(store::Store& store, std::int64_t id);

std::string ExportCsv(const ExportTable& table);
// {"campaign_id", "name", "columns": [names], "rows": [{column: value or null}]}:
// pandas.DataFrame(doc["rows"]) is the table.
nlohmann::json ExportJson(const ExportTable& table);
// The table back from ExportJson's document (an export fetched from a server); kInvalidArgument
// naming what is wrong when the document is not one.
base::Result<ExportTable> ExportFromJson(const nlohmann::json& doc);
// `table` written by an ExportWriter to `sink`.
base::Status WriteExportTable(const ExportTable& table, ExportFormat format,
                              const ExportWriter::Sink& sink);
// HDF5 at `path` (written atomically): one dataset per column at the root, of the column's
// length (int64; float64 with NaN for a missing value, also for an integer column with gaps;
// or variable-length UTF-8 strings: h5py reads them as bytes, f['state'].asstr() as str), and
// the root attributes campaign_id, name (UTF-8) and columns (the column names in order, an
// array of UTF-8 strings: h5py's f.attrs['columns'] is a list of str).
base::Status WriteExportH5(const std::string& path, const ExportTable& table);

}  // namespace gs::service
