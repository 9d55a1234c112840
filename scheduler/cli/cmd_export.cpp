// grainsweep export ID [--format csv|json|hdf5] [--out FILE] [--db F | --server URL]: a
// campaign as one table, a row per shear job (service/export.h).
#include <iostream>
#include <memory>
#include <optional>
#include <string>

#include "base/durable_file.h"
#include "cli/commands.h"
#include "cli/shared.h"
#include "service/export.h"

namespace gs::cli {
namespace {

struct ExportOptions {
  std::int64_t id = 0;
  std::string format;  // "" : from --out's extension, else csv
  std::string out;     // "" : stdout
  Target target;
};

bool EndsWith(const std::string& s, const std::string& tail) {
  return s.size() >= tail.size() && s.compare(s.size() - tail.size(), tail.size(), tail) == 0;
}

std::string FormatOf(const ExportOptions& o) {
  if (!o.format.empty()) return o.format;
  if (EndsWith(o.out, ".h5") || EndsWith(o.out, ".hdf5")) return "hdf5";
  if (EndsWith(o.out, ".json")) return "json";
  return "csv";
}

base::Result<service::ExportTable> Fetch(const ExportOptions& o) {
  if (o.target.server.empty()) {
    auto opened = OpenExistingStore(o.target.db);
    if (!opened.ok()) return opened.status();
    return service::CampaignExport(**opened, o.id);
  }
  auto client = ClientOf(o.target);
  if (!client.ok()) return client.status();
  auto reply = (*client)->Get("/api/campaigns/" + std::to_string(o.id) + "/results?format=json");
  if (!reply.ok()) return reply.status();
  if (reply->status != 200) {
    const std::string message = api::ReplyError(*reply);
    return reply->status == 404 ? base::Status::NotFound(message) : base::Status::IOError(message);
  }
  return service::ExportFromJson(reply->json);
}

int Export(const ExportOptions& o) {
  const std::string format = FormatOf(o);
  if (format == "hdf5" && o.out.empty()) {
    std::cerr << "grainsweep export: --format hdf5 needs --out FILE\n";
    return 2;
  }
  auto table = Fetch(o);
  if (!table.ok()) return Report("export", table.status());
  if (format == "hdf5") {
    base::Status written = service::WriteExportH5(o.out, *table);
    if (!written.ok()) return Report("export", written);
  } else {
    const std::string text =
        format == "json" ? service::ExportJson(*table).dump(1) + "\n" : service::ExportCsv(*table);
    if (o.out.empty()) {
      std::cout << text << std::flush;
    } else if (base::Status written = base::WriteFileAtomically(o.out, text); !written.ok()) {
      return Report("export", written);
    }
  }
  if (!o.out.empty()) {
    std::cerr << "campaign " << o.id << ": " << table->rows.size() << " jobs, "
              << table->columns.size() << " columns written to " << o.out << " (" << format
              << ")\n";
  }
  return 0;
}

}  // namespace

void AddExportCommand(CLI::App& app, int& exit_code) {
  auto [cmd, o] = AddCommand<ExportOptions>(
      app, "export", "a campaign as one table: a row per job, its parameters and results",
      exit_code, Export);
  cmd->add_option("ID", o->id, "the campaign id")->required();
  cmd->add_option("--format", o->format, "csv, json or hdf5 (default: from --out, else csv)")
      ->check(CLI::IsMember({"csv", "json", "hdf5"}));
  cmd->add_option("--out", o->out, "the file to write (default: standard output)");
  AddTargetOptionsTo(cmd, o->target);
}

}  // namespace gs::cli
