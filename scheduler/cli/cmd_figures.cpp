// grainsweep figures ID [--out DIR] [--format pdf,svg,png] [--db F | --server URL]: the seed
// paper's figures of a campaign. The campaign's table (as `export` writes it) and its fits (as
// `fits --json` gives them) go to a temporary directory, and scripts/figures.py draws them into
// DIR (default figures/), printing each file's path.
//
// The script is the installed one (<prefix>/share/grainsweep/figures.py beside the binary's
// prefix, or at the prefix it was built for) or, for a binary in its build tree, the source
// tree's. It runs under $GS_PYTHON, else /usr/bin/python3: Debian's interpreter, whose
// python3-matplotlib the script needs; a python3 earlier on the PATH (pyenv, a venv) is not used.
#include <fcntl.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <csignal>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "base/durable_file.h"
#include "cli/commands.h"
#include "cli/shared.h"
#include "pool/fits.h"
#include "service/export.h"
#include "service/fits.h"

#ifndef GS_FIGURES_SOURCE_SCRIPT
#define GS_FIGURES_SOURCE_SCRIPT ""
#endif
#ifndef GS_FIGURES_INSTALLED_SCRIPT
#define GS_FIGURES_INSTALLED_SCRIPT ""
#endif

namespace gs::cli {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr const char* kMissing =
    "figures needs python3-matplotlib: apt-get install python3-matplotlib";
constexpr const char* kFormats[] = {"pdf", "svg", "png"};

struct FiguresOptions {
  std::int64_t id = 0;
  std::string out = "figures";
  std::string formats = "pdf,svg,png";
  Target target;
};

// A temporary directory removed with everything in it when this goes out of scope.
class ScratchDir {
 public:
  static base::Result<ScratchDir> Make() {
    const char* tmp = std::getenv("TMPDIR");
    std::string pattern = std::string(tmp && *tmp ? tmp : "/tmp") + "/grainsweep-figures-XXXXXX";
    if (mkdtemp(pattern.data()) == nullptr) {
      return base::Status::IOError("cannot make a temporary directory " + pattern + ": " +
                                   std::strerror(errno));
    }
    return ScratchDir(pattern);
  }
  ScratchDir(ScratchDir&& other) noexcept : path_(std::move(other.path_)) { other.path_.clear(); }
  ScratchDir(const ScratchDir&) = delete;
  ScratchDir& operator=(const ScratchDir&) = delete;
  ScratchDir& operator=(ScratchDir&&) = delete;
  ~ScratchDir() {
    std::error_code ec;
    if (!path_.empty()) fs::remove_all(path_, ec);
  }
  std::string File(const std::string& name) const { return path_ + "/" + name; }

 private:
  explicit ScratchDir(std::string path) : path_(std::move(path)) {}
  std::string path_;
};

// "pdf,svg" -> checked; a word that is none of pdf, svg, png is a usage error.
CLI::Validator FormatList() {
  return CLI::Validator(
      [](std::string& text) -> std::string {
        std::stringstream words(text);
        int count = 0;
        for (std::string word; std::getline(words, word, ',');) {
          bool known = false;
          for (const char* f : kFormats) known = known || word == f;
          if (!known) return "'" + word + "' is not one of pdf, svg, png (comma-separated)";
          ++count;
        }
        return count > 0 ? "" : "no format given (pdf, svg, png, comma-separated)";
      },
      "FORMAT[,FORMAT...]");
}

// The campaign's export as CSV in `path`: streamed from the database, or fetched whole.
base::Status WriteTable(const FiguresOptions& o, const std::string& path) {
  if (o.target.server.empty()) {
    auto opened = OpenExistingStore(o.target.db);
    if (!opened.ok()) return opened.status();
    const int fd = open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
    if (fd < 0) return base::Status::IOError("cannot create " + path + ": " + std::strerror(errno));
    auto written = service::WriteCampaignExport(**opened, o.id, service::ExportFormat::kCsv, fd);
    const bool closed = close(fd) == 0;
    if (!written.ok()) return written.status();
    return closed ? base::Status::Ok()
                  : base::Status::IOError("cannot write " + path + ": " + std::strerror(errno));
  }
  auto client = ClientOf(o.target);
  if (!client.ok()) return client.status();
  auto reply = (*client)->Get("/api/campaigns/" + std::to_string(o.id) + "/results?format=json");
  if (!reply.ok()) return reply.status();
  if (reply->status != 200) {
    const std::string message = api::ReplyError(*reply);
    return reply->status == 404 ? base::Status::NotFound(message) : base::Status::IOError(message);
  }
  auto table = service::ExportFromJson(reply->json);
  if (!table.ok()) return table.status();
  return base::WriteFileAtomically(path, service::ExportCsv(*table));
}

// The campaign's fits as `fits --json` prints them.
base::Result<json> Fits(const FiguresOptions& o) {
  if (o.target.server.empty()) {
    auto opened = OpenExistingStore(o.target.db);
    if (!opened.ok()) return opened.status();
    // As `fits`: a complete group whose final fit was never stored gets it now, once.
    auto fitted = pool::FitCompleteGroups(**opened, CampaignFitter(), o.id);
    if (!fitted.ok()) return fitted.status();
    return service::CampaignFitsJson(**opened, o.id, CampaignFitter());
  }
  auto client = ClientOf(o.target);
  if (!client.ok()) return client.status();
  auto reply = (*client)->Get("/api/campaigns/" + std::to_string(o.id) + "/fits");
  if (!reply.ok()) return reply.status();
  if (reply->status != 200) {
    const std::string message = api::ReplyError(*reply);
    return reply->status == 404 ? base::Status::NotFound(message) : base::Status::IOError(message);
  }
  return reply->json;
}

std::string ExecutableDir() {
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  return ec ? std::string() : self.parent_path().string();
}

// The first of: the installed script beside this binary's prefix, the source tree's (a binary
// in its build tree), the installed one at the prefix it was built for.
base::Result<std::string> ScriptPath() {
  std::vector<std::string> places;
  if (const std::string dir = ExecutableDir(); !dir.empty()) {
    places.push_back(dir + "/../share/grainsweep/figures.py");
  }
  places.push_back(GS_FIGURES_SOURCE_SCRIPT);
  places.push_back(GS_FIGURES_INSTALLED_SCRIPT);
  std::string looked;
  for (const std::string& p : places) {
    if (p.empty()) continue;
    std::error_code ec;
    if (fs::is_regular_file(p, ec)) return fs::weakly_canonical(p, ec).string();
    looked += (looked.empty() ? "" : ", ") + p;
  }
  return base::Status::NotFound("cannot find figures.py (looked at " + looked +
                                "); reinstall grainsweep or run scripts/figures.py on an export");
}

std::string Python() {
  const char* chosen = std::getenv("GS_PYTHON");
  return chosen && *chosen ? chosen : "/usr/bin/python3";
}

// Runs argv with this process's standard streams and waits for it; Ctrl-C reaches the child
// (its process group is ours) while this process waits, so that the scratch files are removed.
base::Result<int> RunAndWait(const std::vector<std::string>& argv) {
  std::vector<char*> args;
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  struct sigaction ignore {
  }, old_int{}, old_quit{};
  ignore.sa_handler = SIG_IGN;
  sigemptyset(&ignore.sa_mask);
  sigaction(SIGINT, &ignore, &old_int);
  sigaction(SIGQUIT, &ignore, &old_quit);
  std::cout.flush();
  const pid_t pid = fork();
  if (pid == 0) {
    sigaction(SIGINT, &old_int, nullptr);
    sigaction(SIGQUIT, &old_quit, nullptr);
    setenv("GS_FIGURES_NO_REEXEC", "1", 1);  // the interpreter was chosen here
    execv(args[0], args.data());
    _exit(127);
  }
  int status = 0;
  pid_t waited = pid;
  if (pid > 0) {
    while ((waited = waitpid(pid, &status, 0)) < 0 && errno == EINTR) {
    }
  }
  const int saved = errno;
  sigaction(SIGINT, &old_int, nullptr);
  sigaction(SIGQUIT, &old_quit, nullptr);
  if (pid < 0 || waited < 0) {
    return base::Status::IOError(std::string("cannot run ") + argv[0] + ": " +
                                 std::strerror(saved));
  }
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  return 128 + (WIFSIGNALED(status) ? WTERMSIG(status) : 0);
}

int Figures(const FiguresOptions& o) {
  const std::string python = Python();
  if (access(python.c_str(), X_OK) != 0) {
    std::cerr << "grainsweep figures: no Python at " << python
              << (std::getenv("GS_PYTHON") ? " (GS_PYTHON)" : " (GS_PYTHON names another)") << "; "
              << kMissing << "\n";
    return 1;
  }
  auto script = ScriptPath();
  if (!script.ok()) return Report("figures", script.status());
  auto scratch = ScratchDir::Make();
  if (!scratch.ok()) return Report("figures", scratch.status());
  const std::string table = scratch->File("campaign-" + std::to_string(o.id) + ".csv");
  const std::string fits_file = scratch->File("fits-" + std::to_string(o.id) + ".json");
  if (base::Status written = WriteTable(o, table); !written.ok()) {
    return Report("figures", written);
  }
  auto fits = Fits(o);
  if (!fits.ok()) return Report("figures", fits.status());
  if (base::Status s = base::WriteFileAtomically(fits_file, fits->dump(1) + "\n"); !s.ok()) {
    return Report("figures", s);
  }
  auto ran = RunAndWait({python, *script, table, "--fits", fits_file, "--out", o.out, "--format",
                         o.formats, "--source", "campaign " + std::to_string(o.id)});
  if (!ran.ok()) return Report("figures", ran.status());
  if (*ran == 127) {
    std::cerr << "grainsweep figures: cannot run " << python << " " << *script << "; " << kMissing
              << "\n";
  }
  return *ran == 0 ? 0 : 1;
}

}  // namespace

void AddFiguresCommand(CLI::App& app, int& exit_code) {
  auto [cmd, o] = AddCommand<FiguresOptions>(
      app, "figures",
      "the seed paper's figures of a campaign (G', G'' against gamma0, their collapses, G'_res) "
      "as PDF, SVG and PNG, drawn by figures.py with python3-matplotlib",
      exit_code, Figures);
  cmd->add_option("ID", o->id, "the campaign id")->required();
  cmd->add_option("--out", o->out, "the directory to write the figures into")
      ->capture_default_str();
  cmd->add_option("--format", o->formats, "comma-separated: pdf, svg, png")
      ->capture_default_str()
      ->check(FormatList());
  AddTargetOptionsTo(cmd, o->target);
}

}  // namespace gs::cli
