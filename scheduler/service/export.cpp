#include "service/export.h"

#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>

#include "hdf5_file.h"
#include "pool/pool.h"

namespace gs::service {
namespace {

using nlohmann::json;
using Type = ExportTable::Type;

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

bool HasNull(const ExportTable& t, std::size_t column) {
  for (const auto& row : t.rows) {
    if (row[column].is_null()) return true;
  }
  return false;
}

std::vector<ExportTable::Column> MakeColumns() {
  std::vector<ExportTable::Column> columns = {{"job_id", Type::kInteger},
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
    columns.push_back({name, std::string(name) == "dt" ? Type::kReal : Type::kInteger});
  }
  columns.push_back({kDiscardColumns[0], Type::kInteger});
  columns.push_back({kDiscardColumns[1], Type::kReal});
  columns.push_back({kDiscardColumns[2], Type::kReal});
  for (const char* q : kResultQuantities) {
    columns.push_back({q, Type::kReal});
    columns.push_back({std::string(q) + "_err", Type::kReal});
  }
  return columns;
}

// The cell of `doc[name]`: a finite number, else null.
json CellOf(const json* doc, const char* name) {
  if (doc == nullptr) return nullptr;
  auto it = doc->find(name);
  return it == doc->end() ? json() : Finite(*it);
}

// The result document of a row, null when it has none that a view would serve (not done, or
// failing its integrity check).
json ResultDoc(const store::ExportRow& r) {
  if (r.job.state != store::JobState::kDone || !r.result) return nullptr;
  if (!pool::ResultIsConsistent(*r.result)) return nullptr;
  json doc = json::parse(r.result->result_json, nullptr, false);
  return doc.is_object() ? doc : json();
}

// One row of the table, cells in ExportColumns' order: only the known keys of the result are
// read, so that nothing else it holds reaches a cell.
std::vector<json> MakeRow(const store::ExportRow& r) {
  const store::Job& j = r.job;
  const store::JobPoint& p = j.point;
  std::vector<json> row = {j.id,
                           j.key,
                           store::StateName(j.state),
                           p.N,
                           p.seed,
                           p.mu,
                           p.pressure_hat,
                           p.gamma0_eff,
                           p.gamma0_eff / p.pressure_hat,
                           p.omega_hat_over_2pi};
  row.reserve(ExportColumns().size());
  const json params = json::parse(j.params_json, nullptr, false);
  const json* protocol =
      params.is_object() && params.contains("protocol") && params["protocol"].is_object()
          ? &params["protocol"]
          : nullptr;
  for (const char* name : kProtocolColumns) row.push_back(CellOf(protocol, name));
  const json doc = ResultDoc(r);
  const json* result = doc.is_object() ? &doc : nullptr;
  row.push_back(CellOf(result, "cycles_discarded"));
  const json* steady =
      result && result->contains("steady_state") && (*result)["steady_state"].is_object()
          ? &(*result)["steady_state"]
          : nullptr;
  for (const char* name : {"t_storage", "t_loss"}) row.push_back(CellOf(steady, name));
  for (const char* q : kResultQuantities) {
    row.push_back(CellOf(result, q));
    row.push_back(CellOf(result, (std::string(q) + "_err").c_str()));
  }
  return row;
}

// The rows of campaign `id` in job-id order, a page of kExportPage at a time: `row` is called
// with each; the first error stops the walk.
base::Status ForEachRow(store::Store& store, std::int64_t id,
                        const std::function<base::Status(const std::vector<json>&)>& row) {
  for (std::int64_t after = 0;;) {
    auto page = store.CampaignExportPage(id, after, kExportPage);
    if (!page.ok()) return page.status();
    for (const store::ExportRow& r : *page) GS_RETURN_IF_ERROR(row(MakeRow(r)));
    if (static_cast<std::int64_t>(page->size()) < kExportPage) return base::Status::Ok();
    after = page->back().job.id;
  }
}

// Bytes to a file descriptor through a buffer; a full file system is kResourceExhausted.
class FdOutput {
 public:
  explicit FdOutput(int fd) : fd_(fd) { buffer_.reserve(kBuffer); }

  base::Status Write(std::string_view bytes) {
    buffer_.append(bytes);
    return buffer_.size() >= kBuffer ? Flush() : base::Status::Ok();
  }

  base::Status Flush() {
    std::size_t done = 0;
    while (done < buffer_.size()) {
      const ssize_t n = ::write(fd_, buffer_.data() + done, buffer_.size() - done);
      if (n < 0 && errno == EINTR) continue;
      if (n < 0) return WriteError(errno);
      done += static_cast<std::size_t>(n);
    }
    buffer_.clear();
    return base::Status::Ok();
  }

 private:
  static constexpr std::size_t kBuffer = 64 << 10;

  static base::Status WriteError(int error) {
    if (error == ENOSPC || error == EDQUOT) {
      return base::Status::ResourceExhausted("disk full: cannot write the export (" +
                                             std::string(std::strerror(error)) + ")");
    }
    return base::Status::IOError("cannot write the export: " + std::string(std::strerror(error)));
  }

  int fd_;
  std::string buffer_;
};

std::string Quoted(const std::string& text) {
  return json(text).dump(-1, ' ', false, json::error_handler_t::replace);
}

}  // namespace

const std::vector<ExportTable::Column>& ExportColumns() {
  static const std::vector<ExportTable::Column> columns = MakeColumns();
  return columns;
}

ExportWriter::ExportWriter(ExportFormat format, Sink sink)
    : format_(format), sink_(std::move(sink)) {}

base::Status ExportWriter::Begin(std::int64_t campaign_id, const std::string& campaign_name,
                                 const std::vector<ExportTable::Column>& columns) {
  std::string out;
  if (format_ == ExportFormat::kCsv) {
    for (std::size_t c = 0; c < columns.size(); ++c) {
      if (c) out += ',';
      out += columns[c].name;
    }
    out += '\n';
    return sink_(out);
  }
  // The keys of a document in nlohmann's order (sorted), so that the bytes are ExportJson's.
  names_.clear();
  for (const auto& c : columns) names_.push_back(Quoted(c.name));
  sorted_.resize(columns.size());
  for (std::size_t c = 0; c < sorted_.size(); ++c) sorted_[c] = c;
  std::stable_sort(sorted_.begin(), sorted_.end(),
                   [&](std::size_t a, std::size_t b) { return columns[a].name < columns[b].name; });
  const bool indent = format_ == ExportFormat::kJsonIndented;
  const char* sep = indent ? ": " : ":";
  out += indent ? "{\n \"campaign_id\": " : "{\"campaign_id\":";
  out += std::to_string(campaign_id);
  out += indent ? ",\n \"columns\": [" : ",\"columns\":[";
  for (std::size_t c = 0; c < names_.size(); ++c) {
    if (c) out += ',';
    if (indent) out += "\n  ";
    out += names_[c];
  }
  if (indent && !names_.empty()) out += "\n ";
  out += indent ? "],\n \"name\"" : "],\"name\"";
  out += sep + Quoted(campaign_name);
  out += indent ? ",\n \"rows\": [" : ",\"rows\":[";
  rows_ = 0;
  return sink_(out);
}

void ExportWriter::Cell(std::string& out, const json& v) const {
  if (v.is_string()) {
    out += v.get<std::string>();
  } else if (v.is_number()) {
    out += FormatNumber(v);
  }
}

base::Status ExportWriter::Row(const std::vector<json>& row) {
  std::string out;
  if (format_ == ExportFormat::kCsv) {
    for (std::size_t c = 0; c < row.size(); ++c) {
      if (c) out += ',';
      Cell(out, row[c]);
    }
    out += '\n';
    return sink_(out);
  }
  const bool indent = format_ == ExportFormat::kJsonIndented;
  if (rows_++ > 0) out += ',';
  out += indent ? "\n  {" : "{";
  for (std::size_t i = 0; i < sorted_.size(); ++i) {
    const std::size_t c = sorted_[i];
    if (i) out += ',';
    if (indent) out += "\n   ";
    out += names_[c];
    out += indent ? ": " : ":";
    out += c < row.size() ? row[c].dump(-1, ' ', false, json::error_handler_t::replace) : "null";
  }
  if (indent) out += "\n  ";
  out += '}';
  return sink_(out);
}

base::Status ExportWriter::End() {
  if (format_ == ExportFormat::kCsv) return base::Status::Ok();
  if (format_ == ExportFormat::kJson) return sink_("]}");
  return sink_(rows_ > 0 ? "\n ]\n}" : "]\n}");
}

base::Result<ExportWritten> WriteCampaignExport(store::Store& store, std::int64_t id,
                                                ExportFormat format, int fd) {
  auto campaign = store.GetCampaign(id);
  if (!campaign.ok()) return campaign.status();
  FdOutput output(fd);
  ExportWriter writer(format, [&](std::string_view bytes) { return output.Write(bytes); });
  ExportWritten written;
  written.columns = static_cast<std::int64_t>(ExportColumns().size());
  GS_RETURN_IF_ERROR(writer.Begin(id, campaign->name, ExportColumns()));
  GS_RETURN_IF_ERROR(ForEachRow(store, id, [&](const std::vector<json>& row) {
    ++written.rows;
    return writer.Row(row);
  }));
  GS_RETURN_IF_ERROR(writer.End());
  GS_RETURN_IF_ERROR(output.Flush());
  return written;
}

base::Result<ExportTable> CampaignExport(store::Store& store, std::int64_t id) {
  auto campaign = store.GetCampaign(id);
  if (!campaign.ok()) return campaign.status();
  ExportTable t;
  t.campaign_id = id;
  t.campaign_name = campaign->name;
  t.columns = ExportColumns();
  GS_RETURN_IF_ERROR(ForEachRow(store, id, [&](const std::vector<json>& row) {
    t.rows.push_back(row);
    return base::Status::Ok();
  }));
  return t;
}

base::Status WriteExportTable(const ExportTable& t, ExportFormat format,
                              const ExportWriter::Sink& sink) {
  ExportWriter writer(format, sink);
  GS_RETURN_IF_ERROR(writer.Begin(t.campaign_id, t.campaign_name, t.columns));
  for (const auto& row : t.rows) GS_RETURN_IF_ERROR(writer.Row(row));
  return writer.End();
}

std::string ExportCsv(const ExportTable& t) {
  std::string out;
  (void)WriteExportTable(t, ExportFormat::kCsv, [&](std::string_view bytes) {
    out.append(bytes);
    return base::Status::Ok();
  });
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
  std::vector<std::string> names;
  for (std::size_t c = 0; c < t.columns.size(); ++c) {
    const ExportTable::Column& col = t.columns[c];
    names.push_back(col.name);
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
  GS_RETURN_IF_ERROR(f.WriteStringArrayAttribute("/", "columns", names));
  return f.Close();
}

}  // namespace gs::service
