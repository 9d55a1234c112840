// The API's request handling (ApiServer::ServeInProcess: routes, guards, limits, handlers) on
// any request, against a real Store on a SQLite file in a temporary directory that holds a
// campaign with finished jobs. The input reads like an HTTP request:
//   METHOD TARGET            (TARGET: path[?query], percent-encoded, '+' a space in the query;
//                             a %00 becomes 0x7f, as the server's decoding makes it)
//   Name: value              (headers, up to an empty line; the first Content-Length is set to
//   ...                       the body's size, as the library guarantees; later ones, and any
//                             Transfer-Encoding, are kept as they are, for Admit to judge)
//
//   body
// The worker routes are served too (pool::RemoteWorkers over the world's data directory), with a
// job claimed by kWorker; in the input, @LEASE@, @JOB@ and @KEY@ stand for that claim's lease
// secret, job id and key (the job is claimed again whenever an input has ended its lease), so
// that reports reach the checks of the files. The data directory is hostile: the claimed job's
// result.json is a link to /etc/passwd, its job.h5 a FIFO, its manifest a link to /dev/zero, and
// the prepared packing a link out of the directory; a report that made the daemon open any of
// them blocking would hang the input (the fuzzer's timeout).
// Checks: the status is one of the documented ones (never a 500 or 503: nothing here is busy or
// broken, so either would be the input's fault made the server's); every error reply is a JSON
// object with a non-empty "error" string; every other JSON reply parses; a 405 has an Allow
// header; no crash, sanitizer report or escaped exception.
#include <sys/stat.h>
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "api/server.h"
#include "fuzz/fuzz_check.h"
#include "graph/graph.h"
#include "pool/pool.h"
#include "pool/remote.h"
#include "store/store.h"

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr const char* kToken = "fuzz-token";
constexpr const char* kWorker = "slurm:9:fuzz:1:1";
// A fresh database every so many inputs: campaigns submitted by the inputs pile up otherwise,
// and every listing gets slower.
constexpr int kInputsPerDatabase = 2000;

struct World {
  fs::path dir;
  std::unique_ptr<gs::store::Store> store;
  std::unique_ptr<gs::pool::RemoteWorkers> remote;
  std::unique_ptr<gs::api::ApiServer> api;
  std::optional<gs::pool::Lease> lease;  // kWorker's claim
  int inputs = 0;
};

void Die(const std::string& what) {
  std::fprintf(stderr, "http_request_fuzz: %s\n", what.c_str());
  std::abort();
}

// A campaign whose preparation and first shear jobs are done, so that results, fits and job
// pages have something to show.
void Populate(gs::store::Store& store) {
  const char* text =
      R"({"name": "seeded", "grid": {"pressure_hat": [1e-3, 2e-3], "gamma0_eff": [1e-5, 1e-4, 1e-3],)"
      R"( "omega_hat_over_2pi": [1e-3], "mu": 0.5}, "system": {"N": 64}})";
  auto spec = gs::ParseSweepSpecText(text);
  if (!spec.ok()) Die("seed spec: " + gs::FormatProblems(spec.problems));
  auto submitted = gs::graph::SubmitSpec(store, spec.value, 3);
  if (!submitted.ok()) Die("seed submit: " + submitted.status().message());
  for (int n = 0; n < 6; ++n) {
    auto job = store.ClaimNext("fuzz", 60);
    if (!job.ok() || !*job) Die("seed claim");
    const json params = json::parse((*job)->params_json);
    const double p = params.value("pressure_hat", 1e-3);
    const json result = {{"storage_modulus", 100 * p + n},
                         {"loss_modulus", 10 * p + 0.5 * n},
                         {"phi_mean", 0.845},
                         {"z_mean", 4.0}};
    auto columns = gs::pool::CheckResult(result);
    if (!columns.ok()) Die("seed result: " + columns.status().message());
    if (!store.CompleteJob((*job)->id, "fuzz", result.dump(), *columns).ok()) Die("complete");
  }
  (void)store.CancelCampaign(submitted->campaign_id, "seeded");
}

// Links, a FIFO and device links where the claimed job's files belong.
void MakeHostile(const fs::path& data, const gs::store::Job& job) {
  std::error_code ec;
  const fs::path dir = data / "jobs" / job.key;
  fs::create_directories(dir, ec);
  fs::create_directories(data / "prepared", ec);
  fs::create_symlink("/etc/passwd", dir / "result.json", ec);
  mkfifo((dir / "job.h5").c_str(), 0600);
  fs::create_symlink("/dev/zero", dir / "manifest", ec);
  fs::create_directory_symlink("/etc", data / "prepared" / "outside", ec);
  fs::create_symlink("/dev/zero", data / "prepared" / (job.key + ".state"), ec);
}

// kWorker's claim of the next job, unless the one it holds still runs under its lease.
void Claim(World& w) {
  if (w.lease) {
    auto job = w.store->GetJob(w.lease->job.id);
    if (job.ok() && job->state == gs::store::JobState::kRunning &&
        job->lease_owner == gs::pool::LeaseOwner(kWorker, w.lease->secret)) {
      return;
    }
  }
  w.lease.reset();
  auto claimed = w.remote->Claim(kWorker, std::nullopt);
  if (claimed.ok() && claimed->has_value()) {
    w.lease = std::move(**claimed);
    MakeHostile(w.dir / "data", w.lease->job);
  }
}

std::string Substituted(std::string text, const World& w) {
  if (!w.lease) return text;
  const std::pair<std::string, std::string> marks[] = {{"@LEASE@", w.lease->secret},
                                                       {"@JOB@", std::to_string(w.lease->job.id)},
                                                       {"@KEY@", w.lease->job.key}};
  for (const auto& [mark, value] : marks) {
    for (std::size_t at = text.find(mark); at != std::string::npos; at = text.find(mark, at)) {
      text.replace(at, mark.size(), value);
      at += value.size();
    }
  }
  return text;
}

void Open(World& w) {
  w.api.reset();
  w.remote.reset();
  w.lease.reset();
  w.store.reset();
  if (!w.dir.empty()) fs::remove_all(w.dir);
  const fs::path base = fs::exists("/dev/shm") ? fs::path("/dev/shm") : fs::temp_directory_path();
  w.dir = base / ("gs-http-fuzz-" + std::to_string(getpid()));
  fs::remove_all(w.dir);
  fs::create_directories(w.dir);
  auto store = gs::store::Store::Open((w.dir / "fuzz.db").string());
  if (!store.ok()) Die("open store: " + store.status().message());
  w.store = std::move(*store);
  Populate(*w.store);
  gs::api::ApiOptions options;
  options.port = 0;
  options.token = kToken;
  options.limits.max_body_bytes = 2048;  // inputs are up to 8 KiB: the 413s are reachable
  options.spec_limits.max_jobs = 200;    // a spec of 100 000 jobs takes seconds to store
  // A stand-in for the collapse fit (its own fuzzing is not the point here): one entry per group.
  options.fitter = [](const std::vector<gs::store::ResultRow>& rows,
                      const gs::pool::FitRequest& request) {
    return json::array({{{"mu", rows.front().point.mu},
                         {"omega_hat_over_2pi", rows.front().point.omega_hat_over_2pi},
                         {"N", rows.front().point.N},
                         {"status", request.provisional ? "provisional" : "final"},
                         {"points", rows.size()}}});
  };
  gs::pool::RemoteOptions remote;
  remote.data_dir = (w.dir / "data").string();
  remote.read_deadline_seconds = 1;
  fs::create_directories(remote.data_dir);
  w.remote = std::make_unique<gs::pool::RemoteWorkers>(
      *w.store, gs::pool::Fitter{}, remote, [] {}, [](const std::string&) {});
  options.remote = w.remote.get();
  w.api = std::make_unique<gs::api::ApiServer>(*w.store, nullptr, options);
  w.inputs = 0;
}

World& TheWorld() {
  static World* world = [] {
    auto* w = new World;
    Open(*w);
    std::atexit([] { fs::remove_all(TheWorld().dir); });
    return w;
  }();
  return *world;
}

// What a C string from the library can hold: up to the first NUL.
std::string CString(std::string_view text) {
  return std::string(text.substr(0, text.find('\0')));
}

int HexDigit(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

// As the server decodes (http_server.cpp): a decoded NUL is 0x7f, so that it survives the
// library's C strings and Admit refuses it with the other control bytes.
std::string Unescape(std::string_view text, bool plus_is_space) {
  std::string out;
  for (std::size_t i = 0; i < text.size(); ++i) {
    if (text[i] == '%' && i + 2 < text.size() && HexDigit(text[i + 1]) >= 0 &&
        HexDigit(text[i + 2]) >= 0) {
      const char byte = static_cast<char>(HexDigit(text[i + 1]) * 16 + HexDigit(text[i + 2]));
      out += byte == '\0' ? '\x7f' : byte;
      i += 2;
    } else if (plus_is_space && text[i] == '+') {
      out += ' ';
    } else {
      out += text[i];
    }
  }
  return CString(out);
}

bool IsContentLength(const std::string& name) {
  gs::http::Request probe;
  probe.headers.emplace_back(name, "");
  return probe.Header("Content-Length") != nullptr;  // the server's case-insensitive lookup
}

std::string_view NextLine(std::string_view& text) {
  const std::size_t end = text.find('\n');
  std::string_view line = text.substr(0, end);
  text.remove_prefix(end == std::string_view::npos ? text.size() : end + 1);
  if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
  return line;
}

std::string_view Trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

gs::http::Request ParseRequest(std::string_view text) {
  gs::http::Request req;
  std::string_view line = NextLine(text);
  const std::size_t space = line.find(' ');
  req.method = CString(line.substr(0, space));
  std::string_view target =
      space == std::string_view::npos ? std::string_view() : Trim(line.substr(space + 1));
  if (const std::size_t version = target.find(' '); version != std::string_view::npos) {
    target = target.substr(0, version);  // " HTTP/1.1"
  }
  const std::size_t question = target.find('?');
  req.path = Unescape(target.substr(0, question), false);
  if (question != std::string_view::npos) {
    std::string_view query = target.substr(question + 1);
    while (!query.empty()) {
      const std::size_t amp = query.find('&');
      const std::string_view pair = query.substr(0, amp);
      const std::size_t eq = pair.find('=');
      req.query.emplace_back(
          Unescape(pair.substr(0, eq), true),
          eq == std::string_view::npos ? std::string() : Unescape(pair.substr(eq + 1), true));
      query.remove_prefix(amp == std::string_view::npos ? query.size() : amp + 1);
    }
  }
  std::optional<std::size_t> length_at;
  while (!text.empty()) {
    line = NextLine(text);
    if (line.empty()) break;
    const std::size_t colon = line.find(':');
    if (colon == std::string_view::npos || colon == 0) continue;  // the library refuses these
    std::string name = CString(Trim(line.substr(0, colon)));
    std::string value = CString(Trim(line.substr(colon + 1)));
    if (IsContentLength(name) && !length_at) length_at = req.headers.size();
    req.headers.emplace_back(std::move(name), std::move(value));
  }
  req.body = std::string(text);
  // The library reads the body by the first Content-Length.
  if (length_at) req.headers[*length_at].second = std::to_string(req.body.size());
  return req;
}

void CheckResponse(const gs::http::Request& req, const gs::http::Response& r) {
  static const std::set<int> kDocumented = {200, 201, 400, 401, 404, 405, 409, 411, 413, 422, 501};
  if (!kDocumented.count(r.status)) {
    std::fprintf(stderr, "%s %s -> %d: %s\n", req.method.c_str(), req.path.c_str(), r.status,
                 r.body.c_str());
  }
  GS_FUZZ_CHECK(kDocumented.count(r.status) == 1);
  const bool json_reply = r.content_type == "application/json";
  if (r.status >= 400) GS_FUZZ_CHECK(json_reply);
  if (!json_reply) {
    GS_FUZZ_CHECK(r.status == 200);
    return;
  }
  // An export's body is the file it was written to.
  const auto text = gs::http::BodyText(r);
  GS_FUZZ_CHECK(text.ok());
  const json body = json::parse(*text, nullptr, false);
  GS_FUZZ_CHECK(!body.is_discarded());
  GS_FUZZ_CHECK(body.is_object() || body.is_array());  // the fits are a list
  if (r.status >= 400) {
    GS_FUZZ_CHECK(body.is_object() && body.contains("error") && body["error"].is_string());
    GS_FUZZ_CHECK(!body["error"].get<std::string>().empty());
  }
  if (r.status == 405) {
    bool allow = false;
    for (const auto& [name, value] : r.headers)
      allow = allow || (name == "Allow" && !value.empty());
    GS_FUZZ_CHECK(allow);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  World& w = TheWorld();
  if (++w.inputs > kInputsPerDatabase) Open(w);
  Claim(w);
  const std::string text = Substituted(std::string(reinterpret_cast<const char*>(data), size), w);
  const gs::http::Request req = ParseRequest(text);
  const gs::http::Response r = w.api->ServeInProcess(req);
  CheckResponse(req, r);
  return 0;
}
