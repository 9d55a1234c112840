// grainsweep export ID [--format csv|json|hdf5] [--out FILE] [--db F | --server URL]: a
// campaign as one table, a row per shear job (service/export.h). From a database, CSV and JSON
// are written a page of rows at a time (bounded memory); HDF5, and an export fetched from a
// server, are built whole first.
#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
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

// The file's JSON is indented, one space a level, and ends with a newline.
service::ExportFormat StreamFormatOf(const std::string& format) {
  return format == "json" ? service::ExportFormat::kJsonIndented : service::ExportFormat::kCsv;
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

base::Status WriteAll(int fd, const std::string& bytes) {
  for (std::size_t done = 0; done < bytes.size();) {
    const ssize_t n = write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) return base::Status::IOError(std::string("write: ") + std::strerror(errno));
    done += static_cast<std::size_t>(n);
  }
  return base::Status::Ok();
}

// The export of the database's campaign streamed to `fd`.
base::Result<service::ExportWritten> StreamTo(store::Store& store, const ExportOptions& o,
                                              const std::string& format, int fd) {
  auto written = service::WriteCampaignExport(store, o.id, StreamFormatOf(format), fd);
  if (!written.ok()) return written.status();
  if (format == "json") GS_RETURN_IF_ERROR(WriteAll(fd, "\n"));
  return written;
}

// The same to --out: a temporary file beside it, renamed over it once whole.
base::Result<service::ExportWritten> StreamToFile(store::Store& store, const ExportOptions& o,
                                                  const std::string& format) {
  const std::string temp = base::UniqueTempPath(o.out);
  const int fd = open(temp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) return base::Status::IOError("cannot create " + temp + ": " + std::strerror(errno));
  auto written = StreamTo(store, o, format, fd);
  if (close(fd) != 0 && written.ok()) {
    written = base::Status::IOError("cannot write " + temp + ": " + std::strerror(errno));
  }
  if (written.ok()) {
    if (base::Status renamed = base::RenameDurably(temp, o.out); !renamed.ok()) written = renamed;
  }
  if (!written.ok()) std::remove(temp.c_str());
  return written;
}

// csv or json from the database, a page of rows at a time.
base::Result<service::ExportWritten> Stream(const ExportOptions& o, const std::string& format) {
  auto opened = OpenExistingStore(o.target.db);
  if (!opened.ok()) return opened.status();
  if (o.out.empty()) return StreamTo(**opened, o, format, STDOUT_FILENO);
  return StreamToFile(**opened, o, format);
}

// hdf5, or an export fetched from a server: the whole table, then the file.
base::Result<service::ExportWritten> WriteWhole(const ExportOptions& o, const std::string& format) {
  auto table = Fetch(o);
  if (!table.ok()) return table.status();
  if (format == "hdf5") {
    GS_RETURN_IF_ERROR(service::WriteExportH5(o.out, *table));
  } else {
    const std::string text =
        format == "json" ? service::ExportJson(*table).dump(1) + "\n" : service::ExportCsv(*table);
    if (o.out.empty()) {
      std::cout << text << std::flush;
    } else {
      GS_RETURN_IF_ERROR(base::WriteFileAtomically(o.out, text));
    }
  }
  return service::ExportWritten{static_cast<std::int64_t>(table->rows.size()),
                                static_cast<std::int64_t>(table->columns.size())};
}

int Export(const ExportOptions& o) {
  const std::string format = FormatOf(o);
  if (format == "hdf5" && o.out.empty()) {
    std::cerr << "grainsweep export: --format hdf5 needs --out FILE\n";
    return 2;
  }
  auto written =
      format != "hdf5" && o.target.server.empty() ? Stream(o, format) : WriteWhole(o, format);
  if (!written.ok()) return Report("export", written.status());
  if (!o.out.empty()) {
    std::cerr << "campaign " << o.id << ": " << written->rows << " jobs, " << written->columns
              << " columns written to " << o.out << " (" << format << ")\n";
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
