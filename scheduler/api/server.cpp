#include "api/server.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>
#include <string_view>

#include "api/web_assets.h"
#include "plan/estimates.h"
#include "service/export.h"
#include "service/fits.h"
#include "service/service.h"
#include "service/views.h"
#include "spec/spec.h"

namespace gs::api {
namespace {

using http::Request;
using http::Response;
using nlohmann::json;

constexpr const char* kJson = "application/json";

// Error bodies carry bytes of the request (a parser's "last read" excerpt, a field name); any
// that are not UTF-8 are replaced rather than making the dump throw.
Response JsonReply(int status, const json& body) {
  return {status, kJson, body.dump(-1, ' ', false, json::error_handler_t::replace), {}};
}

Response ErrorReply(int status, const std::string& message) {
  return JsonReply(status, {{"error", message}});
}

// What a route's kInvalidArgument means: a bad request (400), or a well-formed body whose
// content cannot be taken (422: a spec that cannot extend the campaign, a worker's report
// that does not match).
enum class Invalid { kRequest, kContent };

// The one place where a Status becomes an HTTP status code.
int HttpStatusOf(const base::Status& s, Invalid invalid = Invalid::kRequest) {
  switch (s.code()) {
    case base::StatusCode::kOk:
      return 200;
    case base::StatusCode::kInvalidArgument:
      return invalid == Invalid::kContent ? 422 : 400;
    case base::StatusCode::kNotFound:
      return 404;
    case base::StatusCode::kAlreadyExists:
    case base::StatusCode::kFailedPrecondition:
      return 409;
    case base::StatusCode::kResourceExhausted:
      return 503;
    default:
      return 500;
  }
}

Response StatusReply(const base::Status& s, Invalid invalid = Invalid::kRequest) {
  return ErrorReply(HttpStatusOf(s, invalid), s.message());
}

// 200 with the document, or the status's error reply.
Response JsonOrError(const base::Result<json>& doc) {
  if (!doc.ok()) return StatusReply(doc.status());
  return JsonReply(200, *doc);
}

bool ParseId(const std::string& text, std::int64_t& id) {
  if (text.empty() || text.size() > 18) return false;
  id = 0;
  for (char c : text) {
    if (c < '0' || c > '9') return false;
    id = id * 10 + (c - '0');
  }
  return true;
}

// The id in the route's first "*" segment.
bool CapturedId(const Request& req, std::int64_t& id) {
  return !req.captures.empty() && ParseId(req.captures[0], id);
}

// A non-negative integer query parameter; `fallback` when absent.
bool QueryInt(const Request& req, const char* name, std::int64_t fallback, std::int64_t& out) {
  const std::string* value = req.Query(name);
  if (value == nullptr) {
    out = fallback;
    return true;
  }
  return ParseId(*value, out);
}

bool TokensEqual(const std::string& a, const std::string& b) {
  if (a.size() != b.size()) return false;
  unsigned char diff = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    diff = static_cast<unsigned char>(diff | (a[i] ^ b[i]));
  }
  return diff == 0;
}

// An unlinked temporary file in `dir` (else $TMPDIR, else /tmp), open for reading and writing:
// it goes with its last descriptor, whatever happens to the process.
base::Result<int> OpenExportFile(const std::string& dir) {
  std::string where = dir;
  if (where.empty()) {
    const char* tmp = std::getenv("TMPDIR");
    where = tmp != nullptr && *tmp != '\0' ? tmp : "/tmp";
  }
  int fd = open(where.c_str(), O_TMPFILE | O_RDWR | O_CLOEXEC, 0600);
  if (fd >= 0) return fd;
  // A file system without O_TMPFILE: a named file, unlinked at once.
  std::string path = where + "/.grainsweep-export-XXXXXX";
  fd = mkostemp(path.data(), O_CLOEXEC);
  if (fd < 0) {
    const int error = errno;
    return error == ENOSPC || error == EDQUOT
               ? base::Status::ResourceExhausted("disk full: cannot create an export in " + where)
               : base::Status::IOError("cannot create an export file in " + where + ": " +
                                       std::strerror(error));
  }
  unlink(path.c_str());
  return fd;
}

// A place among `limit` exports written at once, held while it lives; none when all are taken.
class ExportSlot {
 public:
  ExportSlot(std::atomic<int>& running, int limit) : running_(running) {
    int now = running_.load();
    while (now < limit) {
      if (running_.compare_exchange_weak(now, now + 1)) {
        taken_ = true;
        return;
      }
    }
  }
  ~ExportSlot() {
    if (taken_) running_.fetch_sub(1);
  }
  ExportSlot(const ExportSlot&) = delete;
  ExportSlot& operator=(const ExportSlot&) = delete;
  bool taken() const { return taken_; }

 private:
  std::atomic<int>& running_;
  bool taken_ = false;
};

std::string WebFile(const std::string& name) {
  for (const base::EmbeddedFile& file : kWebFiles) {
    if (name == file.name) return file.text;
  }
  return {};
}

// The content type of an embedded web file, by its extension.
std::string WebContentType(const std::string& name) {
  const std::string ext = std::filesystem::path(name).extension().string();
  if (ext == ".js") return "text/javascript; charset=utf-8";
  if (ext == ".css") return "text/css; charset=utf-8";
  return "text/html; charset=utf-8";
}

json ProblemsJson(const std::vector<Problem>& problems) {
  json out = json::array();
  for (const Problem& p : problems) out.push_back({{"field", p.field}, {"reason", p.reason}});
  return out;
}

}  // namespace

struct ApiServer::Impl {
  store::Store& store;
  pool::WorkerPool* pool;
  ApiOptions options;
  service::FitCache fit_cache;
  std::unique_ptr<http::Server> server;
  int port = 0;
  std::optional<http::Router> in_process;  // the routes of ServeInProcess, made once
  plan::EstimateCache estimates;
  std::atomic<int> exports_running{0};

  Impl(store::Store& s, pool::WorkerPool* p, ApiOptions o)
      : store(s),
        pool(p),
        options(std::move(o)),
        estimates(options.engine_speed, options.estimate_workers) {}

  void Notify() {
    if (pool) pool->Notify();
    if (options.notify) options.notify();
  }

  // Where the jobs' recorded files are: the option, else the pool's.
  std::string DataDir() const {
    return options.data_dir.empty() && pool ? pool->data_dir() : options.data_dir;
  }

  // The guard of every mutating route: runs on the headers, before the body is read.
  std::optional<Response> RequireToken(const Request& req) const {
    if (options.token.empty()) return std::nullopt;
    const std::string* header = req.Header("Authorization");
    const std::string prefix = "Bearer ";
    if (header != nullptr && header->size() > prefix.size() &&
        header->compare(0, prefix.size(), prefix) == 0 &&
        TokensEqual(header->substr(prefix.size()), options.token)) {
      return std::nullopt;
    }
    Response r = ErrorReply(
        401, header == nullptr ? "this server requires a bearer token (Authorization: Bearer ...)"
                               : "wrong bearer token");
    r.headers.emplace_back("WWW-Authenticate", "Bearer");
    return r;
  }

  http::Router Routes();
  http::ServerOptions HttpOptions() const;

  // The one place a body becomes a spec (submit and extend): the text goes as it came to the
  // parser that `submit --db` uses (repeated keys, overflowing numbers, nesting depth, every
  // field checked).
  Validated<SweepSpec> SpecOfBody(const Request& req) const {
    return ParseSweepSpecText(req.body, options.spec_limits);
  }
  // 400 for a body that is not JSON, 422 for JSON that is no valid spec, with every problem.
  static Response SpecRefusal(const Request& req, const Validated<SweepSpec>& spec) {
    // The parser lists syntax errors and invalid content alike; well-formed JSON decides which.
    // json::accept is a non-recursive scan, safe on any nesting depth.
    if (!json::accept(req.body)) {
      return JsonReply(400, {{"error", "the body is not valid JSON"},
                             {"problems", ProblemsJson(spec.problems)}});
    }
    return JsonReply(422, {{"error", "invalid sweep spec: " + FormatProblems(spec.problems)},
                           {"problems", ProblemsJson(spec.problems)}});
  }
  Response ExportReply(std::int64_t id, const std::string& format);
  // Cancel, resume, archive and unarchive: the change, then the campaign's status afterwards.
  using ChangeOp = base::Status (*)(store::Store&, std::int64_t, const std::string&);
  Response CampaignChange(const Request& req, ChangeOp change, const char* reason);

  // One handler per route (the table kRoutes below), each a call into the service layer.
  Response Submit(const Request& req);
  Response ListCampaigns(const Request& req);
  Response GetCampaign(const Request& req);
  Response ListJobs(const Request& req);
  Response GetJob(const Request& req);
  Response Results(const Request& req);
  Response Fits(const Request& req);
  Response Cancel(const Request& req);
  Response Resume(const Request& req);
  Response Archive(const Request& req);
  Response Unarchive(const Request& req);
  Response Extend(const Request& req);
  Response Health(const Request& req);
  // options.executor_state's answer, null without one (service: threads).
  nlohmann::json ExecutorState() const {
    return options.executor_state ? options.executor_state() : nullptr;
  }
  Response WorkerClaim(const Request& req);
  Response WorkerBeat(const Request& req);
  Response WorkerFinish(const Request& req);
  Response WorkerNotice(const Request& req);
  Response Metrics(const Request& req);
  Response Page(const Request& req);
  Response WebAsset(const Request& req);
  // The status page's job view: the files recorded with a job, and what it draws from job.h5.
  Response JobFiles(const Request& req);
  Response JobLoop(const Request& req);
  Response JobSnapshot(const Request& req);
};

Response ApiServer::Impl::Submit(const Request& req) {
  auto spec = SpecOfBody(req);
  if (!spec.ok()) return SpecRefusal(req, spec);
  auto submitted = service::Submit(store, spec.value, options.max_attempts);
  if (!submitted.ok()) return StatusReply(submitted.status());
  Notify();
  json out = service::SubmittedJson(*submitted);
  out["estimate"] = estimates.Of(submitted->campaign_id, req.body);
  return JsonReply(submitted->created ? 201 : 200, out);
}

Response ApiServer::Impl::ListCampaigns(const Request& req) {
  std::int64_t archived = 0;
  if (!QueryInt(req, "archived", 0, archived) || archived > 1) {
    return ErrorReply(400, "archived must be 0 or 1");
  }
  return JsonOrError(service::CampaignList(store, archived == 1));
}

Response ApiServer::Impl::GetCampaign(const Request& req) {
  std::int64_t id = 0;
  if (!CapturedId(req, id)) return ErrorReply(404, "no such campaign");
  auto out = service::CampaignStatus(store, id);
  if (!out.ok()) return StatusReply(out.status());
  auto campaign = store.GetCampaign(id);
  if (campaign.ok()) (*out)["estimate"] = estimates.Of(id, campaign->spec_json);
  return JsonReply(200, *out);
}

Response ApiServer::Impl::ListJobs(const Request& req) {
  std::int64_t id = 0;
  service::JobsQuery query;
  if (!CapturedId(req, id)) return ErrorReply(404, "no such campaign");
  if (!QueryInt(req, "offset", 0, query.offset)) {
    return ErrorReply(400, "offset must be a non-negative integer");
  }
  // The service refuses such a limit too; checked here first, as the query is read in order.
  if (!QueryInt(req, "limit", 100, query.limit) || query.limit < 1 || query.limit > 1000) {
    return ErrorReply(400, "limit must be an integer in 1..1000");
  }
  if (const std::string* text = req.Query("state"); text != nullptr && !text->empty()) {
    query.state = store::ParseState(*text);
    if (!query.state) {
      return ErrorReply(400, "state must be one of pending, running, done, failed, cancelled");
    }
  }
  return JsonOrError(service::CampaignJobs(store, id, query));
}

Response ApiServer::Impl::GetJob(const Request& req) {
  std::int64_t id = 0;
  if (!CapturedId(req, id)) return ErrorReply(404, "no such job");
  auto out = service::JobStatus(store, id);
  if (!out.ok()) return StatusReply(out.status());
  // A finished shear job: what cycles_discard "auto" chose, from its verified result.json.
  out->update(service::JobDiscard(store, DataDir(), id));
  return JsonReply(200, *out);
}

Response ApiServer::Impl::Results(const Request& req) {
  std::int64_t id = 0;
  if (!CapturedId(req, id)) return ErrorReply(404, "no such campaign");
  if (const std::string* format = req.Query("format")) return ExportReply(id, *format);
  return JsonOrError(service::CampaignResults(store, id));
}

// ?format=csv|json: the campaign as one table, a row per shear job (service/export.h), written
// to a file a page of rows at a time and sent from it.
Response ApiServer::Impl::ExportReply(std::int64_t id, const std::string& format) {
  if (format != "csv" && format != "json") return ErrorReply(400, "format must be csv or json");
  ExportSlot slot(exports_running, options.max_exports);
  if (!slot.taken()) {
    Response r =
        ErrorReply(503, std::to_string(options.max_exports) + " exports are running; try again");
    r.headers.emplace_back("Retry-After", "1");
    return r;
  }
  auto fd = options.export_file ? options.export_file() : OpenExportFile(DataDir());
  if (!fd.ok()) return StatusReply(fd.status());
  auto file = std::make_shared<const http::BodyFile>(*fd);
  auto written = service::WriteCampaignExport(
      store, id, format == "json" ? service::ExportFormat::kJson : service::ExportFormat::kCsv,
      file->fd());
  if (!written.ok()) return StatusReply(written.status());
  Response r{200, format == "json" ? kJson : "text/csv; charset=utf-8", {}, {}, file};
  return r;
}

Response ApiServer::Impl::Fits(const Request& req) {
  std::int64_t id = 0;
  if (!CapturedId(req, id)) return ErrorReply(404, "no such campaign");
  return JsonOrError(service::CampaignFitsJson(store, id, options.fitter, &fit_cache));
}

Response ApiServer::Impl::Cancel(const Request& req) {
  return CampaignChange(req, service::Cancel, "cancelled through the API");
}

Response ApiServer::Impl::Resume(const Request& req) {
  return CampaignChange(req, service::Resume, "resumed through the API");
}

Response ApiServer::Impl::Archive(const Request& req) {
  return CampaignChange(req, service::Archive, "archived through the API");
}

Response ApiServer::Impl::Unarchive(const Request& req) {
  return CampaignChange(req, service::Unarchive, "unarchived through the API");
}

Response ApiServer::Impl::CampaignChange(const Request& req, ChangeOp change, const char* reason) {
  std::int64_t id = 0;
  if (!CapturedId(req, id)) return ErrorReply(404, "no such campaign");
  base::Status s = change(store, id, reason);
  if (!s.ok()) return StatusReply(s);
  Notify();
  return JsonOrError(service::CampaignStatus(store, id));
}

// POST /api/campaigns/ID/extend with a sweep spec: the campaign grown to its grid
// (service::Extend). 422 for a spec that is invalid or cannot extend this campaign (the
// message names the field that differs).
Response ApiServer::Impl::Extend(const Request& req) {
  std::int64_t id = 0;
  if (!CapturedId(req, id)) return ErrorReply(404, "no such campaign");
  auto spec = SpecOfBody(req);
  if (!spec.ok()) return SpecRefusal(req, spec);
  auto extended = service::Extend(store, id, spec.value, options.max_attempts);
  if (!extended.ok()) return StatusReply(extended.status(), Invalid::kContent);
  Notify();  // the new jobs, and the fits of groups complete at once
  return JsonReply(200, service::ExtendResultJson(*extended));
}

namespace {

// The JSON object of a worker route's body with its "worker" id, or the reply refusing it.
struct WorkerBody {
  json doc;
  std::string worker;
  std::optional<Response> refused;
};

WorkerBody ReadWorkerBody(const Request& req, const pool::RemoteWorkers* remote) {
  WorkerBody b;
  if (remote == nullptr) {
    b.refused = ErrorReply(404, "this server takes no worker processes");
    return b;
  }
  std::vector<Problem> problems;
  auto doc = ReadJsonText(req.body, problems);
  if (!doc || !doc->is_object()) {
    b.refused = ErrorReply(400, doc ? std::string("the body is not a JSON object")
                                    : "the body is not valid JSON: " + FormatProblems(problems));
    return b;
  }
  b.doc = std::move(*doc);
  auto w = b.doc.find("worker");
  if (w == b.doc.end() || !w->is_string()) {
    b.refused = ErrorReply(422, "worker: a string is required");
    return b;
  }
  b.worker = w->get<std::string>();
  base::Status ok = pool::CheckWorkerId(b.worker);
  if (!ok.ok()) b.refused = ErrorReply(422, ok.message());
  return b;
}

bool JsonId(const json& doc, const char* key, std::int64_t& id) {
  auto it = doc.find(key);
  if (it == doc.end() || !it->is_number_integer()) return false;
  id = it->get<std::int64_t>();
  return id > 0;
}

std::string StringOr(const json& doc, const char* key, std::string fallback = {}) {
  auto it = doc.find(key);
  return it != doc.end() && it->is_string() ? it->get<std::string>() : fallback;
}

double NumberOr(const json& doc, const char* key, double fallback) {
  auto it = doc.find(key);
  return it != doc.end() && it->is_number() ? it->get<double>() : fallback;
}

}  // namespace

Response ApiServer::Impl::WorkerClaim(const Request& req) {
  WorkerBody b = ReadWorkerBody(req, options.remote);
  if (b.refused) return *b.refused;
  std::optional<std::int64_t> campaign;
  if (b.doc.contains("campaign") && !b.doc["campaign"].is_null()) {
    std::int64_t id = 0;
    if (!JsonId(b.doc, "campaign", id)) return ErrorReply(422, "campaign: a positive integer");
    campaign = id;
  }
  auto claimed = options.remote->Claim(b.worker, campaign);
  if (!claimed.ok()) return StatusReply(claimed.status());
  json job = nullptr;
  if (claimed->has_value()) {
    const store::Job& j = (*claimed)->job;
    job = {{"id", j.id},
           {"kind", store::KindName(j.kind)},
           {"key", j.key},
           {"params_json", j.params_json},
           {"attempts", j.attempts},
           {"lease", (*claimed)->secret}};
  }
  return JsonReply(200, {{"job", job}, {"lease_seconds", options.remote->lease_seconds()}});
}

Response ApiServer::Impl::WorkerBeat(const Request& req) {
  WorkerBody b = ReadWorkerBody(req, options.remote);
  if (b.refused) return *b.refused;
  auto jobs = b.doc.find("jobs");
  if (jobs == b.doc.end() || !jobs->is_array() || jobs->size() > 256) {
    return ErrorReply(422, "jobs: an array of at most 256 heartbeats is required");
  }
  std::vector<pool::LeasedBeat> beats;
  for (const json& j : *jobs) {
    pool::LeasedBeat leased;
    store::Heartbeat& beat = leased.beat;
    if (!j.is_object() || !JsonId(j, "id", beat.job_id)) {
      return ErrorReply(422, "jobs: each heartbeat needs a positive integer \"id\"");
    }
    leased.secret = StringOr(j, "lease");
    if (!pool::IsLeaseSecret(leased.secret)) {
      return ErrorReply(422, "jobs: each heartbeat needs its job's \"lease\" (from the claim)");
    }
    beat.progress = std::clamp(NumberOr(j, "progress", 0), 0.0, 1.0);
    beat.stage = StringOr(j, "stage").substr(0, 64);
    beat.steps_per_s = std::max(0.0, NumberOr(j, "steps_per_s", 0));
    const double eta = NumberOr(j, "eta_s", -1);
    if (eta >= 0) beat.eta_s = eta;
    beat.checkpoint = StringOr(j, "checkpoint").substr(0, 4096);
    beats.push_back(std::move(leased));
  }
  auto renewal = options.remote->Beat(b.worker, beats);
  if (!renewal.ok()) return StatusReply(renewal.status());
  return JsonReply(200, {{"cancel", renewal->cancel_requested}, {"lost", renewal->lost}});
}

Response ApiServer::Impl::WorkerFinish(const Request& req) {
  WorkerBody b = ReadWorkerBody(req, options.remote);
  if (b.refused) return *b.refused;
  std::int64_t job = 0;
  if (!JsonId(b.doc, "job", job)) return ErrorReply(422, "job: a positive integer is required");
  auto kind = pool::ParseReportKind(StringOr(b.doc, "outcome"));
  if (!kind) return ErrorReply(422, "outcome: one of done, failed, released, cancelled");
  pool::RemoteReport report;
  report.kind = *kind;
  report.reason = StringOr(b.doc, "reason").substr(0, 4096);
  if (auto code = base::StatusCodeFromName(StringOr(b.doc, "code", "internal"))) {
    report.code = *code;
  }
  if (auto r = b.doc.find("result"); r != b.doc.end()) report.result = *r;
  if (auto files = b.doc.find("files"); files != b.doc.end()) {
    if (!files->is_array() || files->size() > 16) {
      return ErrorReply(422, "files: an array of at most 16 files");
    }
    for (const json& f : *files) {
      if (!f.is_object() || !f.contains("bytes") || !f["bytes"].is_number_integer()) {
        return ErrorReply(422, "files: each needs name, path, sha256 and an integer bytes");
      }
      report.files.push_back({StringOr(f, "name"), StringOr(f, "path"), StringOr(f, "sha256"),
                              f["bytes"].get<std::int64_t>()});
    }
  }
  auto recorded = options.remote->Finish(b.worker, StringOr(b.doc, "lease"), job, report);
  if (!recorded.ok()) return StatusReply(recorded.status(), Invalid::kContent);
  static constexpr const char* kNames[] = {"done",   "released", "cancelled",   "retried",
                                           "failed", "dropped",  "not_recorded"};
  return JsonReply(200, {{"recorded", kNames[static_cast<int>(*recorded)]}});
}

Response ApiServer::Impl::WorkerNotice(const Request& req) {
  WorkerBody b = ReadWorkerBody(req, options.remote);
  if (b.refused) return *b.refused;
  std::int64_t job = 0;
  if (!JsonId(b.doc, "job", job)) return ErrorReply(422, "job: a positive integer is required");
  const std::string text = StringOr(b.doc, "text");
  if (text.empty()) return ErrorReply(422, "text: a non-empty string is required");
  bool dropped = false;
  base::Status s = options.remote->Notice(b.worker, StringOr(b.doc, "lease"), job, text, &dropped);
  if (!s.ok()) return StatusReply(s, Invalid::kContent);
  return JsonReply(200, {{"recorded", dropped ? "dropped" : "notice"}});
}

Response ApiServer::Impl::Health(const Request&) {
  return JsonOrError(service::Health(store, pool, ExecutorState()));
}

Response ApiServer::Impl::Metrics(const Request&) {
  auto text = service::Metrics(store, pool, ExecutorState());
  if (!text.ok()) return StatusReply(text.status());
  return {200, "text/plain; version=0.0.4", *text, {}};
}

Response ApiServer::Impl::Page(const Request&) {
  return {200, "text/html; charset=utf-8", WebFile("index.html"), {}};
}

Response ApiServer::Impl::WebAsset(const Request& req) {
  const std::string name = req.captures.empty() ? "" : req.captures[0];
  const std::string text = name == "index.html" ? "" : WebFile(name);
  if (text.empty()) return ErrorReply(404, "no such file");
  Response r{200, WebContentType(name), text, {}};
  r.headers.emplace_back("Cache-Control", "max-age=3600");
  return r;
}

Response ApiServer::Impl::JobFiles(const Request& req) {
  std::int64_t id = 0;
  if (!CapturedId(req, id)) return ErrorReply(404, "no such job");
  return JsonOrError(service::JobFiles(store, id));
}

Response ApiServer::Impl::JobLoop(const Request& req) {
  std::int64_t id = 0;
  if (!CapturedId(req, id)) return ErrorReply(404, "no such job");
  return JsonOrError(service::JobLoop(store, DataDir(), id));
}

Response ApiServer::Impl::JobSnapshot(const Request& req) {
  std::int64_t id = 0, index = 0;
  if (!CapturedId(req, id)) return ErrorReply(404, "no such job");
  if (!QueryInt(req, "index", 0, index) || index > 1000) {
    return ErrorReply(400, "index must be a non-negative integer (a snapshot of job.h5)");
  }
  return JsonOrError(service::JobSnapshot(store, DataDir(), id, static_cast<int>(index)));
}

namespace {

// Every route: its method and pattern, its handler, whether it needs the bearer token (every
// mutating route does, when one is set; the others too with reads_need_token, see NeedsToken)
// and what it takes of a body (a GET none, whatever this says).
struct Route {
  const char* method;
  const char* pattern;
  Response (ApiServer::Impl::*handler)(const Request&);
  bool needs_token;
  http::Body body = http::Body::kFull;
};

using I = ApiServer::Impl;
constexpr Route kRoutes[] = {
    {"POST", "/api/campaigns", &I::Submit, true},
    {"GET", "/api/campaigns", &I::ListCampaigns, false},
    {"GET", "/api/campaigns/*", &I::GetCampaign, false},
    {"GET", "/api/campaigns/*/jobs", &I::ListJobs, false},
    {"GET", "/api/campaigns/*/results", &I::Results, false},
    {"GET", "/api/campaigns/*/fits", &I::Fits, false},
    {"GET", "/api/jobs/*", &I::GetJob, false},
    {"GET", "/api/jobs/*/files", &I::JobFiles, false},
    {"GET", "/api/jobs/*/loop", &I::JobLoop, false},
    {"GET", "/api/jobs/*/snapshot", &I::JobSnapshot, false},
    {"POST", "/api/campaigns/*/cancel", &I::Cancel, true, http::Body::kSmall},
    {"POST", "/api/campaigns/*/resume", &I::Resume, true, http::Body::kSmall},
    {"POST", "/api/campaigns/*/archive", &I::Archive, true, http::Body::kSmall},
    {"POST", "/api/campaigns/*/unarchive", &I::Unarchive, true, http::Body::kSmall},
    {"POST", "/api/campaigns/*/extend", &I::Extend, true},
    {"POST", "/api/workers/claim", &I::WorkerClaim, true},
    {"POST", "/api/workers/heartbeat", &I::WorkerBeat, true},
    {"POST", "/api/workers/finish", &I::WorkerFinish, true},
    {"POST", "/api/workers/notice", &I::WorkerNotice, true},
    {"GET", "/api/health", &I::Health, false},
    {"GET", "/metrics", &I::Metrics, false},
    {"GET", "/", &I::Page, false},
    {"GET", "/index.html", &I::Page, false},
    {"GET", "/web/*", &I::WebAsset, false},
};

// Open to anyone even when reads need the token: the health check, and the status page and its
// files (they hold no data; the page asks for the token).
bool AlwaysOpen(const Route& route) {
  static constexpr const char* kOpen[] = {"/api/health", "/", "/index.html", "/web/*"};
  return std::string_view(route.method) == "GET" &&
         std::any_of(std::begin(kOpen), std::end(kOpen),
                     [&](const char* p) { return std::string_view(route.pattern) == p; });
}

bool NeedsToken(const Route& route, const ApiOptions& options) {
  return route.needs_token || (options.reads_need_token && !AlwaysOpen(route));
}

}  // namespace

http::Router ApiServer::Impl::Routes() {
  http::Router r;
  const http::Guard token = [this](const Request& req) { return RequireToken(req); };
  for (const Route& route : kRoutes) {
    auto handler = route.handler;
    r.Add(
        route.method, route.pattern,
        [this, handler](const Request& req) { return (this->*handler)(req); },
        NeedsToken(route, options) ? token : http::Guard{}, route.body);
  }
  return r;
}

http::ServerOptions ApiServer::Impl::HttpOptions() const {
  http::ServerOptions so;
  so.bind = options.bind;
  so.port = options.port;
  so.listen_fd = options.listen_fd;
  so.limits = options.limits;
  so.error = ErrorReply;
  return so;
}

ApiServer::ApiServer(store::Store& store, pool::WorkerPool* pool, ApiOptions options)
    : impl_(std::make_unique<Impl>(store, pool, std::move(options))) {}

ApiServer::~ApiServer() {
  Stop();
}

base::Status ApiServer::Start() {
  Impl& i = *impl_;
  if (i.server) return base::Status::FailedPrecondition("the server is running already");
  auto server = std::make_unique<http::Server>(i.Routes(), i.HttpOptions());
  GS_RETURN_IF_ERROR(server->Start());
  i.port = server->port();
  i.server = std::move(server);
  return base::Status::Ok();
}

int ApiServer::port() const {
  return impl_->port;
}

void ApiServer::Stop() {
  if (!impl_->server) return;
  impl_->server->Stop();
  impl_->server.reset();
}

http::Response ApiServer::ServeInProcess(http::Request request) {
  Impl& i = *impl_;
  if (!i.in_process) i.in_process = i.Routes();
  return http::ServeInProcess(*i.in_process, std::move(request), i.HttpOptions());
}

namespace {

std::string_view TrimSpaces(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

// Why `token` cannot be a bearer token (one run of printable ASCII), or "" when it can.
std::string TokenProblem(std::string_view token) {
  if (token.empty()) return "is empty";
  if (token.size() > kMaxTokenBytes) {
    return "holds " + std::to_string(token.size()) + " bytes; a token has at most " +
           std::to_string(kMaxTokenBytes);
  }
  for (std::size_t i = 0; i < token.size(); ++i) {
    const auto byte = static_cast<unsigned char>(token[i]);
    if (byte >= 0x21 && byte <= 0x7e) continue;
    const std::string at = " at byte " + std::to_string(i) + " of the token";
    if (byte == '\n' || byte == '\r') return "holds more than one line (a newline" + at + ")";
    char hex[8];
    std::snprintf(hex, sizeof hex, "0x%02x", byte);
    const char* what = byte == ' ' || byte == '\t' ? "whitespace"
                       : byte >= 0x80              ? "a byte that is not ASCII"
                                                   : "a control byte";
    return std::string("holds ") + what + " (" + hex + ")" + at +
           "; a token is printable ASCII, 0x21-0x7e";
  }
  return {};
}

}  // namespace

base::Result<std::string> ReadTokenFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return base::Status::IOError("cannot read token file " + path);
  // Room for the token and whitespace around it; a longer file is refused unread.
  constexpr std::size_t kMaxFileBytes = 4 * kMaxTokenBytes;
  std::string text(kMaxFileBytes + 1, '\0');
  in.read(text.data(), static_cast<std::streamsize>(text.size()));
  text.resize(static_cast<std::size_t>(in.gcount()));
  if (text.size() > kMaxFileBytes) {
    return base::Status::InvalidArgument(
        "token file " + path + " is longer than " + std::to_string(kMaxFileBytes) +
        " bytes; a token has at most " + std::to_string(kMaxTokenBytes));
  }
  std::string_view token = TrimSpaces(text);
  if (!token.empty() && token.back() == '\n') token.remove_suffix(1);
  if (!token.empty() && token.back() == '\r') token.remove_suffix(1);
  token = TrimSpaces(token);
  if (const std::string problem = TokenProblem(token); !problem.empty()) {
    return base::Status::InvalidArgument("token file " + path + " " + problem);
  }
  return std::string(token);
}

}  // namespace gs::api
