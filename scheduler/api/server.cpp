#include "api/server.h"

#include <httplib.h>
#include <sys/socket.h>

#include <chrono>
#include <fstream>
#include <sstream>
#include <thread>

#include "api/web_assets.h"
#include "pool/views.h"
#include "spec/spec.h"
#include "store/submit.h"

namespace gs::api {
namespace {

using nlohmann::json;

constexpr const char* kJson = "application/json";
constexpr int kListenBacklog = 512;

void SendJson(httplib::Response& res, int status, const json& body) {
  res.status = status;
  res.set_content(body.dump(), kJson);
}

void SendError(httplib::Response& res, int status, const std::string& message) {
  SendJson(res, status, {{"error", message}});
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

void SendStatus(httplib::Response& res, const base::Status& s) {
  SendError(res, HttpStatusOf(s), s.message());
}

const char* ReasonPhrase(int status) {
  switch (status) {
    case 400:
      return "bad request";
    case 401:
      return "unauthorized";
    case 404:
      return "not found";
    case 405:
      return "method not allowed";
    case 409:
      return "conflict";
    case 413:
      return "request body too large";
    case 414:
      return "request URI too long";
    case 422:
      return "unprocessable";
    case 503:
      return "service unavailable";
    default:
      return "error";
  }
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

// A non-negative integer query parameter; `fallback` when absent.
bool QueryInt(const httplib::Request& req, const char* name, std::int64_t fallback,
              std::int64_t& out) {
  if (!req.has_param(name)) {
    out = fallback;
    return true;
  }
  return ParseId(req.get_param_value(name), out);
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

}  // namespace

struct ApiServer::Impl {
  store::Store& store;
  pool::WorkerPool* pool;
  ApiOptions options;
  httplib::Server server;
  pool::FitCache fit_cache;
  std::thread thread;
  int port = 0;
  int listen_fd = -1;

  Impl(store::Store& s, pool::WorkerPool* p, ApiOptions o)
      : store(s), pool(p), options(std::move(o)) {}

  // False (and a 401 sent) when a token is configured and the request does not carry it.
  bool Authorized(const httplib::Request& req, httplib::Response& res) const {
    if (options.token.empty()) return true;
    const std::string header = req.get_header_value("Authorization");
    const std::string prefix = "Bearer ";
    if (header.size() > prefix.size() && header.compare(0, prefix.size(), prefix) == 0 &&
        TokensEqual(header.substr(prefix.size()), options.token)) {
      return true;
    }
    res.set_header("WWW-Authenticate", "Bearer");
    SendError(res, 401,
              header.empty() ? "this server requires a bearer token (Authorization: Bearer ...)"
                             : "wrong bearer token");
    return false;
  }

  void Notify() {
    if (pool) pool->Notify();
  }

  void Routes();
  void Submit(const httplib::Request& req, httplib::Response& res);
  void CampaignAction(const httplib::Request& req, httplib::Response& res, bool cancel);
};

void ApiServer::Impl::Submit(const httplib::Request& req, httplib::Response& res) {
  if (!Authorized(req, res)) return;
  json doc;
  try {
    doc = json::parse(req.body);
  } catch (const json::parse_error& e) {
    SendJson(res, 400,
             {{"error", "the body is not valid JSON"},
              {"problems", json::array({{{"field", ""}, {"reason", e.what()}}})}});
    return;
  } catch (const json::out_of_range& e) {
    SendJson(res, 400,
             {{"error", "the body holds a number out of range"},
              {"problems", json::array({{{"field", ""}, {"reason", e.what()}}})}});
    return;
  }
  auto spec = ParseSweepSpec(doc);
  if (!spec.ok()) {
    json problems = json::array();
    for (const Problem& p : spec.problems) {
      problems.push_back({{"field", p.field}, {"reason", p.reason}});
    }
    SendJson(res, 422,
             {{"error", "invalid sweep spec: " + FormatProblems(spec.problems)},
              {"problems", problems}});
    return;
  }
  auto submitted = store::SubmitSpec(store, spec.value, options.max_attempts);
  if (!submitted.ok()) {
    SendStatus(res, submitted.status());
    return;
  }
  Notify();
  SendJson(res, submitted->created ? 201 : 200,
           {{"id", submitted->campaign_id},
            {"created", submitted->created},
            {"jobs", submitted->jobs_total},
            {"jobs_new", submitted->jobs_new}});
}

void ApiServer::Impl::CampaignAction(const httplib::Request& req, httplib::Response& res,
                                     bool cancel) {
  if (!Authorized(req, res)) return;
  std::int64_t id = 0;
  if (!ParseId(req.matches[1], id)) return SendError(res, 404, "no such campaign");
  base::Status s = cancel ? store.CancelCampaign(id, "cancelled through the API")
                          : store.ResumeCampaign(id, "resumed through the API");
  if (!s.ok()) return SendStatus(res, s);
  Notify();
  auto summary = store.Summarize(id);
  if (!summary.ok()) return SendStatus(res, summary.status());
  SendJson(res, 200, pool::CampaignJson(*summary));
}

void ApiServer::Impl::Routes() {
  server.Post("/api/campaigns",
              [this](const httplib::Request& req, httplib::Response& res) { Submit(req, res); });

  server.Get("/api/campaigns", [this](const httplib::Request&, httplib::Response& res) {
    auto all = store.SummarizeAll();
    if (!all.ok()) return SendStatus(res, all.status());
    json list = json::array();
    for (const auto& s : *all) list.push_back(pool::CampaignJson(s));
    SendJson(res, 200, {{"campaigns", list}});
  });

  server.Get(R"(/api/campaigns/([^/]+))",
             [this](const httplib::Request& req, httplib::Response& res) {
               std::int64_t id = 0;
               if (!ParseId(req.matches[1], id)) return SendError(res, 404, "no such campaign");
               auto s = store.Summarize(id);
               if (!s.ok()) return SendStatus(res, s.status());
               SendJson(res, 200, pool::CampaignJson(*s));
             });

  server.Get(R"(/api/campaigns/([^/]+)/jobs)",
             [this](const httplib::Request& req, httplib::Response& res) {
               std::int64_t id = 0, offset = 0, limit = 0;
               if (!ParseId(req.matches[1], id)) return SendError(res, 404, "no such campaign");
               if (!QueryInt(req, "offset", 0, offset)) {
                 return SendError(res, 400, "offset must be a non-negative integer");
               }
               if (!QueryInt(req, "limit", 100, limit) || limit < 1 || limit > 1000) {
                 return SendError(res, 400, "limit must be an integer in 1..1000");
               }
               std::optional<store::JobState> state;
               if (req.has_param("state") && !req.get_param_value("state").empty()) {
                 state = store::ParseState(req.get_param_value("state"));
                 if (!state) {
                   return SendError(res, 400,
                                    "state must be one of pending, running, done, failed, "
                                    "cancelled");
                 }
               }
               auto page = store.ListCampaignJobs(id, state, offset, limit);
               if (!page.ok()) return SendStatus(res, page.status());
               json jobs = json::array();
               for (const auto& j : page->jobs) jobs.push_back(pool::JobJson(j));
               SendJson(res, 200,
                        {{"campaign_id", id},
                         {"total", page->total},
                         {"offset", offset},
                         {"limit", limit},
                         {"jobs", jobs}});
             });

  server.Get(R"(/api/jobs/([^/]+))", [this](const httplib::Request& req, httplib::Response& res) {
    std::int64_t id = 0;
    if (!ParseId(req.matches[1], id)) return SendError(res, 404, "no such job");
    auto job = store.GetJob(id);
    if (!job.ok()) return SendStatus(res, job.status());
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
    SendJson(res, 200, out);
  });

  server.Get(R"(/api/campaigns/([^/]+)/results)",
             [this](const httplib::Request& req, httplib::Response& res) {
               std::int64_t id = 0;
               if (!ParseId(req.matches[1], id)) return SendError(res, 404, "no such campaign");
               auto rows = store.CampaignResults(id);
               if (!rows.ok()) return SendStatus(res, rows.status());
               json list = json::array();
               for (const auto& r : *rows) list.push_back(pool::ResultJson(r));
               SendJson(res, 200, {{"campaign_id", id}, {"results", list}});
             });

  server.Get(R"(/api/campaigns/([^/]+)/fits)",
             [this](const httplib::Request& req, httplib::Response& res) {
               std::int64_t id = 0;
               if (!ParseId(req.matches[1], id)) return SendError(res, 404, "no such campaign");
               auto fits = pool::CampaignFitsJson(store, id, options.fitter, &fit_cache);
               if (!fits.ok()) return SendStatus(res, fits.status());
               SendJson(res, 200, *fits);
             });

  server.Post(R"(/api/campaigns/([^/]+)/cancel)",
              [this](const httplib::Request& req, httplib::Response& res) {
                CampaignAction(req, res, true);
              });
  server.Post(R"(/api/campaigns/([^/]+)/resume)",
              [this](const httplib::Request& req, httplib::Response& res) {
                CampaignAction(req, res, false);
              });

  server.Get("/api/health", [this](const httplib::Request&, httplib::Response& res) {
    auto version = store.SchemaVersion();
    if (!version.ok()) return SendStatus(res, version.status());
    json out = {{"status", "ok"}, {"schema_version", *version}, {"workers", nullptr}};
    if (pool) {
      out["workers"] = pool->workers();
      out["owner"] = pool->owner();
    }
    SendJson(res, 200, out);
  });

  server.Get("/metrics", [this](const httplib::Request&, httplib::Response& res) {
    auto counts = store.CountAllJobs();
    if (!counts.ok()) return SendStatus(res, counts.status());
    auto depth = store.QueueDepth();
    if (!depth.ok()) return SendStatus(res, depth.status());
    auto steps = store.TotalStepsPerSecond();
    if (!steps.ok()) return SendStatus(res, steps.status());
    std::optional<pool::PoolMetrics> metrics;
    if (pool) metrics = pool->Metrics();
    res.status = 200;
    res.set_content(pool::MetricsText(*counts, *depth, *steps, metrics),
                    "text/plain; version=0.0.4");
  });

  auto page = [](const httplib::Request&, httplib::Response& res) {
    res.status = 200;
    res.set_content(WebFile("index.html"), "text/html; charset=utf-8");
  };
  server.Get("/", page);
  server.Get("/index.html", page);

  // cpp-httplib reads a POST without Content-Length or chunks (what `curl -X POST URL` sends)
  // until the read timeout and then refuses it; this runs before that read and says what to
  // send instead, at once.
  server.set_pre_routing_handler([](const httplib::Request& req, httplib::Response& res) {
    if (req.method == "POST" && !req.has_header("Content-Length") &&
        !req.has_header("Transfer-Encoding")) {
      SendError(res, 411,
                "a POST needs a Content-Length header, 0 for no body (curl -X POST -d '' URL)");
      return httplib::Server::HandlerResponse::Handled;
    }
    return httplib::Server::HandlerResponse::Unhandled;
  });
  // JSON for every error without a body of its own: unknown routes (404), 413, ...
  server.set_error_handler(
      httplib::Server::HandlerWithResponse([](const httplib::Request&, httplib::Response& res) {
        if (!res.body.empty()) return httplib::Server::HandlerResponse::Unhandled;
        SendError(res, res.status, ReasonPhrase(res.status));
        return httplib::Server::HandlerResponse::Handled;
      }));
  server.set_exception_handler(
      [](const httplib::Request&, httplib::Response& res, std::exception_ptr ep) {
        std::string what = "internal error";
        try {
          if (ep) std::rethrow_exception(ep);
        } catch (const std::exception& e) {
          what = std::string("internal error: ") + e.what();
        } catch (...) {
        }
        SendError(res, 500, what);
      });
}

ApiServer::ApiServer(store::Store& store, pool::WorkerPool* pool, ApiOptions options)
    : impl_(std::make_unique<Impl>(store, pool, std::move(options))) {}

ApiServer::~ApiServer() {
  Stop();
}

base::Status ApiServer::Start() {
  Impl& i = *impl_;
  if (i.thread.joinable()) return base::Status::FailedPrecondition("the server is running already");
  const int threads = std::max(1, i.options.threads);
  i.server.new_task_queue = [threads] {
    return new httplib::ThreadPool(static_cast<size_t>(threads));
  };
  i.server.set_payload_max_length(i.options.max_body_bytes);
  i.server.set_tcp_nodelay(true);  // small JSON replies: no Nagle/delayed-ACK 40 ms stalls
  i.server.set_keep_alive_max_count(1000);
  i.server.set_keep_alive_timeout(5);
  i.server.set_read_timeout(10);
  i.server.set_write_timeout(10);
  // Debian's libcpp-httplib is compiled with a listen backlog of 5: twenty pollers connecting at
  // once overflow it, the kernel drops SYNs, and clients resend them only after 1 s. The socket
  // is remembered here and listened on again with a deep backlog once bound. SO_REUSEADDR (not
  // the library's SO_REUSEPORT) so that a second server on a port in use fails to bind.
  i.server.set_socket_options([&i](socket_t fd) {
    int yes = 1;
    setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof(yes));
    i.listen_fd = fd;
  });
  i.Routes();
  if (i.options.port == 0) {
    i.port = i.server.bind_to_any_port(i.options.bind);
    if (i.port <= 0) return base::Status::IOError("cannot bind " + i.options.bind);
  } else {
    if (!i.server.bind_to_port(i.options.bind, i.options.port)) {
      return base::Status::IOError("cannot bind " + i.options.bind + ":" +
                                   std::to_string(i.options.port) + " (in use?)");
    }
    i.port = i.options.port;
  }
  if (i.listen_fd >= 0 && ::listen(i.listen_fd, kListenBacklog) != 0) {
    return base::Status::IOError("cannot listen on " + i.options.bind);
  }
  i.thread = std::thread([&i] { i.server.listen_after_bind(); });
  // cpp-httplib 0.11 has no wait_until_ready(): poll is_running().
  for (int k = 0; k < 500 && !i.server.is_running(); ++k) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  if (!i.server.is_running()) {
    i.server.stop();
    i.thread.join();
    return base::Status::IOError("the HTTP server did not start");
  }
  return base::Status::Ok();
}

int ApiServer::port() const {
  return impl_->port;
}

void ApiServer::Stop() {
  if (!impl_->thread.joinable()) return;
  impl_->server.stop();
  impl_->thread.join();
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
