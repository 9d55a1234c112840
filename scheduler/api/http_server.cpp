#include "api/http_server.h"

#include <microhttpd.h>
#include <netdb.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <deque>
#include <exception>
#include <mutex>
#include <thread>
#include <unordered_map>

#include "base/thread_annotations.h"

namespace gs::http {
namespace {

using Clock = std::chrono::steady_clock;
constexpr Clock::time_point kNever = Clock::time_point::max();

// What a request that has been answered on its socket mid-body may still send and be drained,
// so that it reads the answer rather than a reset; past it the connection is closed.
constexpr std::size_t kDrainBytes = 4 << 20;
constexpr double kDrainSeconds = 5;
// A chunked body reserves its share of max_body_bytes_total in steps of this.
constexpr std::size_t kReserveStep = 64 << 10;

bool EqualsIgnoreCase(std::string_view a, std::string_view b) {
  return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), [](char x, char y) {
           return std::tolower(static_cast<unsigned char>(x)) ==
                  std::tolower(static_cast<unsigned char>(y));
         });
}

// "/a/b" -> {"a", "b"}; "/" -> {""}; "/a/" -> {"a", ""}.
std::vector<std::string> Segments(std::string_view path) {
  std::vector<std::string> out;
  if (!path.empty() && path.front() == '/') path.remove_prefix(1);
  for (;;) {
    const std::size_t slash = path.find('/');
    out.emplace_back(path.substr(0, slash));
    if (slash == std::string_view::npos) break;
    path.remove_prefix(slash + 1);
  }
  return out;
}

const char* Reason(int status) {
  switch (status) {
    case 400:
      return "Bad Request";
    case 413:
      return "Content Too Large";
    case 501:
      return "Not Implemented";
    case 500:
      return "Internal Server Error";
    case 503:
      return "Service Unavailable";
    default:
      return "Error";
  }
}

Response PlainError(int status, const std::string& message) {
  return {status, "text/plain; charset=utf-8", message + "\n", {}};
}

Clock::time_point After(double seconds) {
  return Clock::now() +
         std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
}

void RaiseOpenFileLimit(rlim_t wanted) {
  rlimit limit{};
  if (getrlimit(RLIMIT_NOFILE, &limit) != 0 || limit.rlim_cur >= wanted) return;
  limit.rlim_cur = limit.rlim_max;
  setrlimit(RLIMIT_NOFILE, &limit);
}

}  // namespace

const std::string* Request::Header(std::string_view name) const {
  for (const auto& [key, value] : headers) {
    if (EqualsIgnoreCase(key, name)) return &value;
  }
  return nullptr;
}

const std::string* Request::Query(std::string_view name) const {
  for (const auto& [key, value] : query) {
    if (key == name) return &value;
  }
  return nullptr;
}

void Router::Add(std::string method, std::string pattern, Handler handler, Guard guard, Body body) {
  routes_.push_back(
      {std::move(method), Segments(pattern), std::move(handler), std::move(guard), body});
}

Router::Match Router::Find(std::string_view method, std::string_view path) const {
  const std::vector<std::string> segments = Segments(path);
  const std::string_view wanted = method == "HEAD" ? std::string_view("GET") : method;
  Match out;
  for (const Route& route : routes_) {
    if (route.segments.size() != segments.size()) continue;
    std::vector<std::string> captures;
    bool same = true;
    for (std::size_t i = 0; i < segments.size() && same; ++i) {
      if (route.segments[i] == "*") {
        same = !segments[i].empty();
        captures.push_back(segments[i]);
      } else {
        same = route.segments[i] == segments[i];
      }
    }
    if (!same) continue;
    if (route.method == wanted) {
      out.route = &route;
      out.status = 0;
      out.captures = std::move(captures);
      return out;
    }
    if (out.allow.find(route.method) == std::string::npos) {
      out.allow += (out.allow.empty() ? "" : ", ") + route.method;
    }
  }
  out.status = out.allow.empty() ? 404 : 405;
  return out;
}

// ---- file bodies -----------------------------------------------------------------------------

BodyFile::~BodyFile() {
  if (fd_ >= 0) close(fd_);
}

base::Result<std::string> BodyText(const Response& response) {
  if (!response.file) return response.body;
  std::string out;
  char buf[64 << 10];
  for (off_t at = 0;;) {
    const ssize_t n = pread(response.file->fd(), buf, sizeof buf, at);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0)
      return base::Status::IOError("cannot read a reply's body: " +
                                   std::string(std::strerror(errno)));
    if (n == 0) return out;
    out.append(buf, static_cast<std::size_t>(n));
    at += n;
  }
}

// ---- the steps without a socket --------------------------------------------------------------

namespace {

Response ErrorReply(const ServerOptions& options, int status, const std::string& message) {
  return options.error ? options.error(status, message) : PlainError(status, message);
}

// A refusal after which the rest of the stream cannot be read as requests.
Response ClosingReply(const ServerOptions& options, int status, const std::string& message) {
  Response r = ErrorReply(options, status, message);
  r.headers.emplace_back("Connection", "close");
  return r;
}

std::string_view TrimSpaces(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

bool IsDecimal(std::string_view s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; });
}

bool HasControlByte(std::string_view s) {
  return std::any_of(s.begin(), s.end(), [](char c) {
    const auto byte = static_cast<unsigned char>(c);
    return byte < 0x20 || byte == 0x7f;
  });
}

bool HasControlByteInTarget(const Request& req) {
  if (HasControlByte(req.path)) return true;
  return std::any_of(req.query.begin(), req.query.end(), [](const auto& pair) {
    return HasControlByte(pair.first) || HasControlByte(pair.second);
  });
}

// RFC 9112 §6: a message whose length cannot be known for sure is refused, and the connection
// closed, rather than read one way here and another way by a proxy in front (request
// smuggling). The library itself reads only the first Content-Length, and any
// Transfer-Encoding as "until the connection closes" unless it is chunked.
std::optional<Response> FramingRefusal(const Request& req, const ServerOptions& options) {
  std::vector<std::string_view> lengths, codings;
  for (const auto& [name, value] : req.headers) {
    if (EqualsIgnoreCase(name, MHD_HTTP_HEADER_CONTENT_LENGTH)) {
      lengths.push_back(TrimSpaces(value));
    } else if (EqualsIgnoreCase(name, MHD_HTTP_HEADER_TRANSFER_ENCODING)) {
      codings.push_back(TrimSpaces(value));
    }
  }
  if (!lengths.empty() && !codings.empty()) {
    return ClosingReply(options, 400,
                        "a request with both Content-Length and Transfer-Encoding; send one");
  }
  if (!codings.empty() && (codings.size() > 1 || !EqualsIgnoreCase(codings[0], "chunked"))) {
    std::string all;
    for (std::string_view c : codings) all += (all.empty() ? "" : ", ") + std::string(c);
    return ClosingReply(options, 501,
                        "transfer coding not supported: \"" + all + "\"; only chunked is");
  }
  std::optional<unsigned long long> length;
  for (std::string_view text : lengths) {
    const unsigned long long bytes = std::strtoull(std::string(text).c_str(), nullptr, 10);
    if (!IsDecimal(text) || (length && bytes != *length)) {
      return ClosingReply(options, 400,
                          "Content-Length must be one decimal number, the same in every "
                          "Content-Length header");
    }
    length = bytes;
  }
  const bool has_body = !codings.empty() || length.value_or(0) > 0;
  if (has_body && (req.method == "GET" || req.method == "HEAD")) {
    return ClosingReply(options, 400, "a " + req.method + " request takes no body");
  }
  return std::nullopt;
}

}  // namespace

std::size_t MaxBodyBytes(const Router::Route& route, const Limits& limits) {
  switch (route.body) {
    case Body::kNone:
      return 0;
    case Body::kSmall:
      return std::min(kSmallBodyBytes, limits.max_body_bytes);
    case Body::kFull:
      break;
  }
  return limits.max_body_bytes;
}

Admission Admit(const Router& router, Request& req, const ServerOptions& options) {
  Admission out;
  if ((out.refusal = FramingRefusal(req, options))) return out;
  if (HasControlByteInTarget(req)) {
    out.refusal = ErrorReply(options, 400,
                             "a control byte (0x00-0x1f or 0x7f) in the path or the query, "
                             "percent-encoded or not");
    return out;
  }
  const std::string* length = req.Header(MHD_HTTP_HEADER_CONTENT_LENGTH);
  if (req.method == "POST" && length == nullptr &&
      req.Header(MHD_HTTP_HEADER_TRANSFER_ENCODING) == nullptr) {
    out.refusal =
        ErrorReply(options, 411,
                   "a POST needs a Content-Length header, 0 for no body (curl -X POST -d '' URL)");
    return out;
  }
  Router::Match match = router.Find(req.method, req.path);
  if (match.route == nullptr) {
    if (match.status == 405) {
      out.refusal = ErrorReply(options, 405, "method not allowed; this path takes " + match.allow);
      out.refusal->headers.emplace_back("Allow", match.allow);
    } else {
      out.refusal = ErrorReply(options, 404, "not found");
    }
    return out;
  }
  req.captures = std::move(match.captures);
  if (match.route->guard) {
    if (std::optional<Response> refusal = match.route->guard(req)) {
      out.refusal = std::move(refusal);
      return out;
    }
  }
  if (length != nullptr) {
    const std::size_t limit = MaxBodyBytes(*match.route, options.limits);
    if (std::strtoull(length->c_str(), nullptr, 10) > limit) {
      out.refusal = ErrorReply(
          options, 413,
          "request body too large: " + *length + " bytes, the limit is " + std::to_string(limit));
      return out;
    }
  }
  out.route = match.route;
  return out;
}

Response Handle(const Router::Route& route, const Request& request, const ServerOptions& options) {
  try {
    return route.handler(request);
  } catch (const std::exception& e) {
    return ErrorReply(options, 500, std::string("internal error: ") + e.what());
  } catch (...) {
    return ErrorReply(options, 500, "internal error");
  }
}

Response ServeInProcess(const Router& router, Request request, const ServerOptions& options) {
  std::string body = std::move(request.body);
  request.body.clear();
  Admission admission = Admit(router, request, options);
  if (admission.refusal) return std::move(*admission.refusal);
  const std::size_t limit = MaxBodyBytes(*admission.route, options.limits);
  if (body.size() > limit) {
    return ErrorReply(options, 413,
                      "request body too large: more than " + std::to_string(limit) + " bytes");
  }
  request.body = std::move(body);
  return Handle(*admission.route, request, options);
}

// ---- the server ------------------------------------------------------------------------------

namespace {

// One request on a connection, from its headers to the end of its reply (MHD's con_cls).
struct Exchange {
  enum class Phase { kBody, kQueued, kAnsweredOnSocket };
  MHD_Connection* connection = nullptr;
  Request request;
  const Router::Route* route = nullptr;
  Phase phase = Phase::kBody;
  std::size_t reserved = 0;          // bytes of max_body_bytes_total held by this body
  std::size_t drained = 0;           // after an answer on the socket
  std::optional<Response> response;  // set by a handler thread, queued once resumed
};

MHD_Result CollectPair(void* cls, MHD_ValueKind, const char* key, const char* value) {
  auto* out = static_cast<std::vector<std::pair<std::string, std::string>>*>(cls);
  out->emplace_back(key ? key : "", value ? value : "");
  return MHD_YES;
}

void DeleteString(void* cls) {
  delete static_cast<std::string*>(cls);
}

int HexDigit(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

// The library's own decoding of the path and of each query key and value (every %XX, nothing
// else; a '+' in the query is a space already), but a decoded NUL becomes 0x7f: the library
// hands them over as C strings, where a NUL would cut "/api/campaigns/1%00/jobs" to
// "/api/campaigns/1", and Admit refuses every control byte, 0x7f too.
std::size_t UnescapeMarkingNul(void*, MHD_Connection*, char* text) {
  char* out = text;
  for (const char* in = text; *in != '\0';) {
    const int high = in[0] == '%' ? HexDigit(in[1]) : -1;
    const int low = high >= 0 ? HexDigit(in[2]) : -1;
    if (low < 0) {
      *out++ = *in++;
      continue;
    }
    const char byte = static_cast<char>(high * 16 + low);
    *out++ = byte == '\0' ? '\x7f' : byte;
    in += 3;
  }
  *out = '\0';
  return static_cast<std::size_t>(out - text);
}

}  // namespace

struct Server::Impl {
  Router router;
  ServerOptions options;
  MHD_Daemon* daemon = nullptr;
  int listen_fd = -1;
  int port = 0;

  // Every open connection with the deadline of its current phase, for the reaper.
  struct Tracked {
    int fd = -1;
    Clock::time_point deadline = kNever;
  };
  mutable base::Mutex conns_mu;
  std::unordered_map<MHD_Connection*, Tracked> conns GS_GUARDED_BY(conns_mu);
  base::CondVar reaper_cv;
  bool reaper_stop GS_GUARDED_BY(conns_mu) = false;
  std::thread reaper;

  // Handler threads. An idle one waits on its own condition variable; a request wakes the one
  // that went idle last (its cache and its core are still warm), so a light load keeps one or
  // two threads busy instead of rotating through all of them.
  struct Idle {
    base::CondVar cv;    // waited on with queue_mu
    bool woken = false;  // guarded by queue_mu
  };
  base::Mutex queue_mu;
  std::deque<Exchange*> queue GS_GUARDED_BY(queue_mu);
  std::vector<Idle*> idle GS_GUARDED_BY(queue_mu);  // a stack
  // One per handler thread, owned here rather than by the thread: Dispatch notifies after
  // releasing queue_mu, by which time the thread it woke may have handled the request and
  // exited; the condition variable outlives it until the daemon (Dispatch's thread) stops.
  std::vector<std::unique_ptr<Idle>> idle_slots;
  bool handlers_stop GS_GUARDED_BY(queue_mu) = false;
  std::vector<std::thread> handlers;

  // Requests handed to a handler whose reply is not written yet: Stop() lets them finish.
  base::Mutex dispatched_mu;
  base::CondVar dispatched_cv;
  int dispatched GS_GUARDED_BY(dispatched_mu) = 0;

  std::atomic<std::size_t> body_bytes{0};
  std::atomic<std::int64_t> closed_past_deadline{0}, refused_busy{0};

  Impl(Router r, ServerOptions o) : router(std::move(r)), options(std::move(o)) {
    if (!options.error) options.error = PlainError;
  }

  const Limits& limits() const { return options.limits; }

  // ---- deadlines

  void SetDeadline(MHD_Connection* c, Clock::time_point deadline) {
    base::MutexLock lock(conns_mu);
    auto it = conns.find(c);
    if (it != conns.end()) it->second.deadline = deadline;
  }

  int FdOf(MHD_Connection* c) const {
    base::MutexLock lock(conns_mu);
    auto it = conns.find(c);
    return it == conns.end() ? -1 : it->second.fd;
  }

  // Closes the connections past their deadline. shutdown(2) rather than close(2): the library
  // owns the descriptor, sees the end of the stream and closes the connection itself; entries
  // leave the map (MHD_CONNECTION_NOTIFY_CLOSED) before their descriptor is closed.
  void ReaperMain() {
    base::MutexLock lock(conns_mu);
    while (!reaper_stop) {
      reaper_cv.WaitFor(conns_mu, std::chrono::milliseconds(200));
      const auto now = Clock::now();
      for (auto& [connection, t] : conns) {
        if (t.deadline > now) continue;
        shutdown(t.fd, SHUT_RDWR);
        t.deadline = kNever;
        ++closed_past_deadline;
      }
    }
  }

  // ---- body budget

  bool Reserve(Exchange& ex, std::size_t bytes) {
    if (bytes <= ex.reserved) return true;
    const std::size_t more = bytes - ex.reserved;
    if (body_bytes.fetch_add(more) + more > limits().max_body_bytes_total) {
      body_bytes.fetch_sub(more);
      return false;
    }
    ex.reserved = bytes;
    return true;
  }

  void Release(Exchange& ex) {
    body_bytes.fetch_sub(ex.reserved);
    ex.reserved = 0;
    std::string().swap(ex.request.body);
  }

  // ---- replies

  // The library's response of `r`'s body: its string, or its file from a descriptor of its
  // own (a duplicate, which the library closes; r's own closes with r).
  static MHD_Response* BodyOf(Response& r) {
    if (r.file) {
      struct stat st {};
      if (fstat(r.file->fd(), &st) != 0) return nullptr;
      const int fd = dup(r.file->fd());
      if (fd < 0) return nullptr;
      MHD_Response* response =
          MHD_create_response_from_fd_at_offset64(static_cast<std::uint64_t>(st.st_size), fd, 0);
      if (response == nullptr) close(fd);
      return response;
    }
    auto* body = new std::string(std::move(r.body));
    MHD_Response* response = MHD_create_response_from_buffer_with_free_callback_cls(
        body->size(), body->data(), &DeleteString, body);
    if (response == nullptr) delete body;
    return response;
  }

  MHD_Result Queue(Exchange& ex, Response r) {
    Release(ex);
    MHD_Response* response = BodyOf(r);
    if (response == nullptr) return MHD_NO;
    MHD_add_response_header(response, MHD_HTTP_HEADER_CONTENT_TYPE, r.content_type.c_str());
    for (const auto& [name, value] : r.headers) {
      MHD_add_response_header(response, name.c_str(), value.c_str());
    }
    SetDeadline(ex.connection, After(limits().reply_timeout_s));
    const MHD_Result queued =
        MHD_queue_response(ex.connection, static_cast<unsigned>(r.status), response);
    MHD_destroy_response(response);
    return queued;
  }

  MHD_Result Refuse(Exchange& ex, int status, const std::string& message) {
    return Queue(ex, options.error(status, message));
  }

  // The library (0.9.75, and its later versions too) cannot queue a reply while a body is
  // being received. A chunked body that passes its limit is answered by writing the reply on
  // the socket and closing the sending side; what the client still sends is drained, within
  // bounds, so that it reads the answer instead of a reset.
  MHD_Result AnswerOnSocket(Exchange& ex, int status, const std::string& message) {
    Release(ex);
    const Response r = options.error(status, message);
    const std::string wire = "HTTP/1.1 " + std::to_string(status) + " " + Reason(status) +
                             "\r\nContent-Type: " + r.content_type +
                             "\r\nContent-Length: " + std::to_string(r.body.size()) +
                             "\r\nConnection: close\r\n\r\n" + r.body;
    const int fd = FdOf(ex.connection);
    if (fd < 0) return MHD_NO;
    // A fresh reply on a connection that is only receiving: it fits the empty send buffer.
    if (send(fd, wire.data(), wire.size(), MSG_NOSIGNAL | MSG_DONTWAIT) !=
        static_cast<ssize_t>(wire.size())) {
      return MHD_NO;
    }
    shutdown(fd, SHUT_WR);
    ex.phase = Exchange::Phase::kAnsweredOnSocket;
    SetDeadline(ex.connection, After(kDrainSeconds));
    return MHD_YES;
  }

  // ---- the three steps of a request

  MHD_Result Head(Exchange& ex, const char* url, const char* method) {
    Request& req = ex.request;
    req.method = method;
    req.path = url;
    MHD_get_connection_values(ex.connection, MHD_HEADER_KIND, &CollectPair, &req.headers);
    MHD_get_connection_values(ex.connection, MHD_GET_ARGUMENT_KIND, &CollectPair, &req.query);
    Admission admission = Admit(router, req, options);
    if (admission.refusal) return Queue(ex, std::move(*admission.refusal));
    ex.route = admission.route;
    if (const std::string* length = req.Header(MHD_HTTP_HEADER_CONTENT_LENGTH)) {
      // Admit has checked that it is a number within what the route takes, after its guard.
      const unsigned long long bytes = std::strtoull(length->c_str(), nullptr, 10);
      if (!Reserve(ex, static_cast<std::size_t>(bytes))) {
        ++refused_busy;
        return Refuse(ex, 503, "too many uploads at once; try again");
      }
    }
    SetDeadline(ex.connection, After(limits().body_timeout_s));
    return MHD_YES;
  }

  MHD_Result Body(Exchange& ex, const char* data, std::size_t* size) {
    std::string& body = ex.request.body;
    const std::size_t n = *size;
    const std::size_t total = body.size() + n;
    const std::size_t limit = MaxBodyBytes(*ex.route, limits());
    *size = 0;
    if (total > limit) {
      return AnswerOnSocket(
          ex, 413, "request body too large: more than " + std::to_string(limit) + " bytes");
    }
    if (total > ex.reserved &&
        !Reserve(ex, std::min(std::max(total, ex.reserved + kReserveStep), limit))) {
      ++refused_busy;
      return AnswerOnSocket(ex, 503, "too many uploads at once; try again");
    }
    body.append(data, n);
    return MHD_YES;
  }

  MHD_Result Dispatch(Exchange& ex) {
    SetDeadline(ex.connection, kNever);  // the handler's time is not the client's
    base::MutexLock lock(queue_mu);
    if (handlers_stop || queue.size() >= static_cast<std::size_t>(limits().handler_queue)) {
      lock.Unlock();
      ++refused_busy;
      return Refuse(ex, 503, "the server is busy or stopping; try again");
    }
    // Suspended before it is handed over, so that the resume cannot come first.
    MHD_suspend_connection(ex.connection);
    ex.phase = Exchange::Phase::kQueued;
    {
      base::MutexLock count(dispatched_mu);
      ++dispatched;
    }
    queue.push_back(&ex);
    Idle* wake = nullptr;
    if (!idle.empty()) {
      wake = idle.back();
      idle.pop_back();
      wake->woken = true;
    }
    lock.Unlock();
    // Woken after the unlock, so that the handler thread does not wake into a held mutex.
    if (wake != nullptr) wake->cv.NotifyOne();
    return MHD_YES;
  }

  MHD_Result Access(MHD_Connection* connection, const char* url, const char* method,
                    const char* upload, std::size_t* upload_size, void** con_cls) {
    auto* ex = static_cast<Exchange*>(*con_cls);
    if (ex == nullptr) {
      ex = new Exchange;
      ex->connection = connection;
      *con_cls = ex;
      return Head(*ex, url, method);
    }
    if (ex->phase == Exchange::Phase::kAnsweredOnSocket) {
      ex->drained += *upload_size;
      const bool more = *upload_size > 0 && ex->drained <= kDrainBytes;
      *upload_size = 0;
      return more ? MHD_YES : MHD_NO;
    }
    if (*upload_size > 0) return Body(*ex, upload, upload_size);
    if (ex->response) {
      Response r = std::move(*ex->response);
      ex->response.reset();
      return Queue(*ex, std::move(r));
    }
    if (ex->phase == Exchange::Phase::kBody) return Dispatch(*ex);
    return MHD_YES;
  }

  // ---- handler threads

  void HandlerMain(Idle& me) {
    for (;;) {
      Exchange* ex = nullptr;
      {
        base::MutexLock lock(queue_mu);
        while (queue.empty() && !handlers_stop) {
          me.woken = false;
          idle.push_back(&me);
          while (!me.woken && !handlers_stop) me.cv.Wait(queue_mu);
          if (!me.woken) idle.erase(std::find(idle.begin(), idle.end(), &me));
        }
        if (queue.empty()) return;
        ex = queue.front();
        queue.pop_front();
      }
      ex->response = Handle(*ex->route, ex->request, options);
      MHD_resume_connection(ex->connection);
    }
  }

  void StopHandlers() {
    std::deque<Exchange*> waiting;
    {
      base::MutexLock lock(queue_mu);
      handlers_stop = true;
      waiting.swap(queue);
      for (Idle* i : idle) i->cv.NotifyOne();
    }
    for (Exchange* ex : waiting) {
      ex->response = options.error(503, "the server is stopping");
      MHD_resume_connection(ex->connection);
    }
    for (auto& t : handlers) t.join();
    handlers.clear();
  }

  // ---- library callbacks

  static MHD_Result OnAccess(void* cls, MHD_Connection* connection, const char* url,
                             const char* method, const char*, const char* upload,
                             std::size_t* upload_size, void** con_cls) {
    return static_cast<Impl*>(cls)->Access(connection, url, method, upload, upload_size, con_cls);
  }

  static void OnCompleted(void* cls, MHD_Connection* connection, void** con_cls,
                          MHD_RequestTerminationCode) {
    auto* self = static_cast<Impl*>(cls);
    if (auto* ex = static_cast<Exchange*>(*con_cls)) {
      self->Release(*ex);
      if (ex->phase == Exchange::Phase::kQueued) {
        base::MutexLock lock(self->dispatched_mu);
        --self->dispatched;
        self->dispatched_cv.NotifyAll();
      }
      delete ex;
      *con_cls = nullptr;
    }
    self->SetDeadline(connection, After(self->limits().head_timeout_s));
  }

  static void OnConnection(void* cls, MHD_Connection* connection, void**,
                           MHD_ConnectionNotificationCode code) {
    auto* self = static_cast<Impl*>(cls);
    base::MutexLock lock(self->conns_mu);
    if (code == MHD_CONNECTION_NOTIFY_STARTED) {
      const MHD_ConnectionInfo* info =
          MHD_get_connection_info(connection, MHD_CONNECTION_INFO_CONNECTION_FD);
      self->conns[connection] = {info ? info->connect_fd : -1,
                                 After(self->limits().head_timeout_s)};
    } else {
      self->conns.erase(connection);
    }
  }

  base::Status Bind() {
    if (options.listen_fd >= 0) {
      listen_fd = options.listen_fd;
    } else {
      auto opened = Listen(options.bind, options.port, limits().listen_backlog);
      if (!opened.ok()) return opened.status();
      listen_fd = *opened;
    }
    sockaddr_storage bound{};
    socklen_t len = sizeof bound;
    getsockname(listen_fd, reinterpret_cast<sockaddr*>(&bound), &len);
    port = ntohs(bound.ss_family == AF_INET6 ? reinterpret_cast<sockaddr_in6*>(&bound)->sin6_port
                                             : reinterpret_cast<sockaddr_in*>(&bound)->sin_port);
    return base::Status::Ok();
  }
};

base::Result<int> Listen(const std::string& bind, int port, int backlog) {
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_PASSIVE | AI_NUMERICSERV;
  addrinfo* found = nullptr;
  const std::string where = bind + ":" + std::to_string(port);
  const std::string service = std::to_string(port);
  if (const int rc = getaddrinfo(bind.c_str(), service.c_str(), &hints, &found)) {
    return base::Status::IOError("cannot listen on " + where + ": " + gai_strerror(rc));
  }
  const addrinfo& a = *found;
  int fd = socket(a.ai_family, a.ai_socktype | SOCK_NONBLOCK | SOCK_CLOEXEC, a.ai_protocol);
  int error = fd < 0 ? errno : 0;
  if (error == 0) {
    const int yes = 1;
    setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
    if (::bind(fd, a.ai_addr, a.ai_addrlen) != 0) error = errno;
  }
  freeaddrinfo(found);
  if (error == 0 && listen(fd, backlog) != 0) error = errno;
  if (error == 0) return fd;
  if (fd >= 0) close(fd);
  if (error == EADDRINUSE) {
    return base::Status::IOError("cannot listen on " + where +
                                 ": another process listens there already (another grainsweep "
                                 "serve? --port names another port)");
  }
  return base::Status::IOError("cannot listen on " + where + ": " + std::strerror(error));
}

Server::Server(Router router, ServerOptions options)
    : impl_(std::make_unique<Impl>(std::move(router), std::move(options))) {}

Server::~Server() {
  Stop();
}

base::Status Server::Start() {
  Impl& i = *impl_;
  if (i.daemon != nullptr) return base::Status::FailedPrecondition("the server is running already");
  const Limits& l = i.limits();
  RaiseOpenFileLimit(static_cast<rlim_t>(l.max_connections) + 256);
  GS_RETURN_IF_ERROR(i.Bind());
  const unsigned flags = MHD_USE_AUTO_INTERNAL_THREAD | MHD_ALLOW_SUSPEND_RESUME;
  i.daemon = MHD_start_daemon(
      flags, 0, nullptr, nullptr, &Impl::OnAccess, &i, MHD_OPTION_LISTEN_SOCKET, i.listen_fd,
      MHD_OPTION_CONNECTION_LIMIT, static_cast<unsigned>(std::max(1, l.max_connections)),
      MHD_OPTION_CONNECTION_TIMEOUT, static_cast<unsigned>(std::max(1, l.idle_timeout_s)),
      MHD_OPTION_PER_IP_CONNECTION_LIMIT,
      static_cast<unsigned>(std::max(0, l.max_connections_per_client)),
      MHD_OPTION_CONNECTION_MEMORY_LIMIT, l.connection_memory_bytes, MHD_OPTION_UNESCAPE_CALLBACK,
      &UnescapeMarkingNul, nullptr, MHD_OPTION_NOTIFY_COMPLETED, &Impl::OnCompleted, &i,
      MHD_OPTION_NOTIFY_CONNECTION, &Impl::OnConnection, &i, MHD_OPTION_END);
  if (i.daemon == nullptr) {
    close(i.listen_fd);
    i.listen_fd = -1;
    return base::Status::IOError("the HTTP server did not start on " + i.options.bind + ":" +
                                 std::to_string(i.port));
  }
  {
    base::MutexLock lock(i.queue_mu);
    i.handlers_stop = false;
  }
  i.idle_slots.clear();
  for (int k = 0; k < std::max(1, l.handler_threads); ++k) {
    Impl::Idle& slot = *i.idle_slots.emplace_back(std::make_unique<Impl::Idle>());
    i.handlers.emplace_back([&i, &slot] { i.HandlerMain(slot); });
  }
  {
    base::MutexLock lock(i.conns_mu);
    i.reaper_stop = false;
  }
  i.reaper = std::thread([&i] { i.ReaperMain(); });
  return base::Status::Ok();
}

int Server::port() const {
  return impl_->port;
}

void Server::Stop() {
  Impl& i = *impl_;
  if (i.daemon == nullptr) return;
  const MHD_socket quiesced = MHD_quiesce_daemon(i.daemon);
  i.StopHandlers();
  {
    // The replies of the requests just handled are written unless the client dawdles.
    base::MutexLock lock(i.dispatched_mu);
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(1);
    while (i.dispatched != 0) {
      if (i.dispatched_cv.WaitUntil(i.dispatched_mu, until) == std::cv_status::timeout) break;
    }
  }
  MHD_stop_daemon(i.daemon);
  i.daemon = nullptr;
  if (quiesced != MHD_INVALID_SOCKET) close(quiesced);
  i.listen_fd = -1;
  {
    base::MutexLock lock(i.conns_mu);
    i.reaper_stop = true;
    i.reaper_cv.NotifyAll();
  }
  i.reaper.join();
}

Server::Counters Server::counters() const {
  Counters c;
  {
    base::MutexLock lock(impl_->conns_mu);
    c.connections_open = static_cast<std::int64_t>(impl_->conns.size());
  }
  c.closed_past_deadline = impl_->closed_past_deadline.load();
  c.refused_busy = impl_->refused_busy.load();
  return c;
}

}  // namespace gs::http
