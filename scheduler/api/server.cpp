#include "api/server.h"

#include <fstream>
#include <optional>
#include <sstream>

#include "api/web_assets.h"
#include "pool/views.h"
#include "spec/spec.h"
#include "store/submit.h"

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

// The one place where a Status becomes an HTTP status code.
int HttpStatusOf(const base::Status& s) {
  switch (s.code()) {
    case base::StatusCode::kOk:
      return 200;
    case base::StatusCode::kInvalidArgument:
      return 400;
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

Response StatusReply(const base::Status& s) {
  return ErrorReply(HttpStatusOf(s), s.message());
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

std::string WebFile(const std::string& name) {
  for (int i = 0; i < kWebFiles_count; ++i) {
    if (name == kWebFiles[i].name) return kWebFiles[i].text;
  }
  return {};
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
  pool::FitCache fit_cache;
  std::unique_ptr<http::Server> server;
  int port = 0;
  std::optional<http::Router> in_process;  // the routes of ServeInProcess, made once

  Impl(store::Store& s, pool::WorkerPool* p, ApiOptions o)
      : store(s), pool(p), options(std::move(o)) {}

  void Notify() {
    if (pool) pool->Notify();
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

  Response Submit(const Request& req);
  Response ListCampaigns(const Request& req);
  Response GetCampaign(const Request& req);
  Response ListJobs(const Request& req);
  Response GetJob(const Request& req);
  Response Results(const Request& req);
  Response Fits(const Request& req);
  Response CampaignAction(const Request& req, bool cancel);
  Response Health(const Request& req);
  Response Metrics(const Request& req);
  static Response Page(const Request& req);
};

Response ApiServer::Impl::Submit(const Request& req) {
  // The one place a body becomes a spec: the text goes as it came to the parser that `submit
  // --db` uses (repeated keys, overflowing numbers, nesting depth, every field checked).
  auto spec = ParseSweepSpecText(req.body, options.spec_limits);
  if (!spec.ok()) {
    // The parser lists syntax errors and invalid content alike; well-formed JSON decides which.
    // json::accept is a non-recursive scan, safe on any nesting depth.
    if (!json::accept(req.body)) {
      return JsonReply(400, {{"error", "the body is not valid JSON"},
                             {"problems", ProblemsJson(spec.problems)}});
    }
    return JsonReply(422, {{"error", "invalid sweep spec: " + FormatProblems(spec.problems)},
                           {"problems", ProblemsJson(spec.problems)}});
  }
  auto submitted = store::SubmitSpec(store, spec.value, options.max_attempts);
  if (!submitted.ok()) return StatusReply(submitted.status());
  Notify();
  return JsonReply(submitted->created ? 201 : 200, {{"id", submitted->campaign_id},
                                                    {"created", submitted->created},
                                                    {"jobs", submitted->jobs_total},
                                                    {"jobs_new", submitted->jobs_new}});
}

Response ApiServer::Impl::ListCampaigns(const Request&) {
  auto all = store.SummarizeAll();
  if (!all.ok()) return StatusReply(all.status());
  json list = json::array();
  for (const auto& s : *all) list.push_back(pool::CampaignJson(s));
  return JsonReply(200, {{"campaigns", list}});
}

Response ApiServer::Impl::GetCampaign(const Request& req) {
  std::int64_t id = 0;
  if (!CapturedId(req, id)) return ErrorReply(404, "no such campaign");
  auto s = store.Summarize(id);
  if (!s.ok()) return StatusReply(s.status());
  return JsonReply(200, pool::CampaignJson(*s));
}

Response ApiServer::Impl::ListJobs(const Request& req) {
  std::int64_t id = 0, offset = 0, limit = 0;
  if (!CapturedId(req, id)) return ErrorReply(404, "no such campaign");
  if (!QueryInt(req, "offset", 0, offset)) {
    return ErrorReply(400, "offset must be a non-negative integer");
  }
  if (!QueryInt(req, "limit", 100, limit) || limit < 1 || limit > 1000) {
    return ErrorReply(400, "limit must be an integer in 1..1000");
  }
  std::optional<store::JobState> state;
  if (const std::string* text = req.Query("state"); text != nullptr && !text->empty()) {
    state = store::ParseState(*text);
    if (!state) {
      return ErrorReply(400, "state must be one of pending, running, done, failed, cancelled");
    }
  }
  auto page = store.ListCampaignJobs(id, state, offset, limit);
  if (!page.ok()) return StatusReply(page.status());
  json jobs = json::array();
  for (const auto& j : page->jobs) jobs.push_back(pool::JobJson(j));
  return JsonReply(200, {{"campaign_id", id},
                         {"total", page->total},
                         {"offset", offset},
                         {"limit", limit},
                         {"jobs", jobs}});
}

Response ApiServer::Impl::GetJob(const Request& req) {
  std::int64_t id = 0;
  if (!CapturedId(req, id)) return ErrorReply(404, "no such job");
  auto job = store.GetJob(id);
  if (!job.ok()) return StatusReply(job.status());
  json out = pool::JobJson(*job);
  auto campaigns = store.CampaignsOfJob(id);
  if (campaigns.ok()) out["campaigns"] = *campaigns;
  auto events = store.JobEvents(id);
  if (events.ok()) {
    json list = json::array();
    for (const auto& e : *events) {
      list.push_back({{"at", e.at},
                      {"from", e.from_state},
                      {"to", e.to_state},
                      {"reason", e.reason},
                      {"owner", e.owner}});
    }
    out["events"] = list;
  }
  return JsonReply(200, out);
}

Response ApiServer::Impl::Results(const Request& req) {
  std::int64_t id = 0;
  if (!CapturedId(req, id)) return ErrorReply(404, "no such campaign");
  auto rows = store.CampaignResults(id);
  if (!rows.ok()) return StatusReply(rows.status());
  json list = json::array();
  for (const auto& r : *rows) list.push_back(pool::ResultJson(r));
  return JsonReply(200, {{"campaign_id", id}, {"results", list}});
}

Response ApiServer::Impl::Fits(const Request& req) {
  std::int64_t id = 0;
  if (!CapturedId(req, id)) return ErrorReply(404, "no such campaign");
  auto fits = pool::CampaignFitsJson(store, id, options.fitter, &fit_cache);
  if (!fits.ok()) return StatusReply(fits.status());
  return JsonReply(200, *fits);
}

Response ApiServer::Impl::CampaignAction(const Request& req, bool cancel) {
  std::int64_t id = 0;
  if (!CapturedId(req, id)) return ErrorReply(404, "no such campaign");
  base::Status s = cancel ? store.CancelCampaign(id, "cancelled through the API")
                         : store.ResumeCampaign(id, "resumed through the API");
  if (!s.ok()) return StatusReply(s);
  Notify();
  auto summary = store.Summarize(id);
  if (!summary.ok()) return StatusReply(summary.status());
  return JsonReply(200, pool::CampaignJson(*summary));
}

Response ApiServer::Impl::Health(const Request&) {
  auto version = store.SchemaVersion();
  if (!version.ok()) return StatusReply(version.status());
  json out = {{"status", "ok"}, {"schema_version", *version}, {"workers", nullptr}};
  if (pool) {
    out["workers"] = pool->workers();
    out["owner"] = pool->owner();
  }
  return JsonReply(200, out);
}

Response ApiServer::Impl::Metrics(const Request&) {
  auto counts = store.CountAllJobs();
  if (!counts.ok()) return StatusReply(counts.status());
  auto depth = store.QueueDepth();
  if (!depth.ok()) return StatusReply(depth.status());
  auto steps = store.TotalStepsPerSecond();
  if (!steps.ok()) return StatusReply(steps.status());
  std::optional<pool::PoolMetrics> metrics;
  if (pool) metrics = pool->Metrics();
  return {
      200, "text/plain; version=0.0.4", pool::MetricsText(*counts, *depth, *steps, metrics), {}};
}

Response ApiServer::Impl::Page(const Request&) {
  return {200, "text/html; charset=utf-8", WebFile("index.html"), {}};
}

http::Router ApiServer::Impl::Routes() {
  http::Router r;
  auto get = [&](const char* pattern, Response (Impl::*handler)(const Request&)) {
    r.Add("GET", pattern, [this, handler](const Request& req) { return (this->*handler)(req); });
  };
  const http::Guard token = [this](const Request& req) { return RequireToken(req); };
  r.Add(
      "POST", "/api/campaigns", [this](const Request& req) { return Submit(req); }, token);
  get("/api/campaigns", &Impl::ListCampaigns);
  get("/api/campaigns/*", &Impl::GetCampaign);
  get("/api/campaigns/*/jobs", &Impl::ListJobs);
  get("/api/campaigns/*/results", &Impl::Results);
  get("/api/campaigns/*/fits", &Impl::Fits);
  get("/api/jobs/*", &Impl::GetJob);
  r.Add(
      "POST", "/api/campaigns/*/cancel",
      [this](const Request& req) { return CampaignAction(req, true); }, token);
  r.Add(
      "POST", "/api/campaigns/*/resume",
      [this](const Request& req) { return CampaignAction(req, false); }, token);
  get("/api/health", &Impl::Health);
  get("/metrics", &Impl::Metrics);
  r.Add("GET", "/", &Impl::Page);
  r.Add("GET", "/index.html", &Impl::Page);
  return r;
}

http::ServerOptions ApiServer::Impl::HttpOptions() const {
  http::ServerOptions so;
  so.bind = options.bind;
  so.port = options.port;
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

base::Result<std::string> ReadTokenFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) return base::Status::IOError("cannot read token file " + path);
  std::stringstream text;
  text << in.rdbuf();
  std::string token = text.str();
  const char* space = " \t\r\n";
  auto first = token.find_first_not_of(space);
  if (first == std::string::npos) {
    return base::Status::InvalidArgument("token file " + path + " is empty");
  }
  token = token.substr(first, token.find_last_not_of(space) - first + 1);
  return token;
}

}  // namespace gs::api
