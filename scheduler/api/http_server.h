// A small HTTP/1.1 server that holds under hostile clients, over GNU libmicrohttpd (the only
// file that includes microhttpd.h is http_server.cpp).
//
// One event-loop thread (epoll) owns every connection, so an idle or slow client costs a socket
// and a few kilobytes, never a thread. A request is read in three steps:
//   1. the request line and headers (Admit below): the framing is checked (RFC 9112: both
//      Content-Length and Transfer-Encoding, Content-Lengths that differ or are no number, a
//      GET or HEAD with a body: 400; a transfer coding other than chunked: 501; each closes
//      the connection, since where the next request would start is unknown), then the target
//      (a control byte, 0x00-0x1f or 0x7f, in the percent-decoded path or in a query key or
//      value: 400); the route is looked up (404, or 405 with Allow), a POST without
//      Content-Length or chunked encoding gets 411, the route's guard runs (e.g. a 401), and a
//      Content-Length over what the route takes gets 413, all at once and without reading a
//      byte of the body (a reply made on the headers closes the connection: what follows them
//      is never read as a next request). Only then is the body's share of max_body_bytes_total
//      reserved (503 past it), so that no client reserves any before its guard has passed;
//   2. the body, accumulated up to what the route takes (Body: none, kSmallBodyBytes or
//      max_body_bytes); a chunked body that passes it gets 413 as soon as it does, and the
//      rest of it is never stored;
//   3. the complete request goes to a bounded pool of handler threads (the connection is
//      suspended meanwhile, so a slow handler never blocks the loop); a full queue is 503.
// Every client's time is bounded: idle_timeout_s without a byte closes a connection (also a
// keep-alive one between requests), and each phase has its own deadline (head, body, reply),
// so a client trickling a byte at a time is closed too. Connections are capped in all
// (max_connections; past it the kernel's backlog holds new ones) and per client address
// (max_connections_per_client; past it a new connection is closed at once), so that one host
// cannot fill the server for the others. Stop() returns promptly however many connections are
// open.
//
// A reply's body is a string, or an open file (Response::file: an export written to an unlinked
// temporary file) that the library sends from its descriptor, never reading it into memory.
//
// The types are plain structs; Request::captures holds what the route's "*" segments matched.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "base/status.h"

namespace gs::http {

struct Request {
  std::string method;  // "GET", "POST", ...; HEAD is routed as GET (the reply has no body)
  std::string path;    // percent-decoded (a %00 as 0x7f, see Admit), without the query
  std::vector<std::pair<std::string, std::string>> query;    // decoded, in order
  std::vector<std::pair<std::string, std::string>> headers;  // as received
  std::vector<std::string> captures;                         // the route's "*" segments
  std::string body;                                          // empty in a guard

  const std::string* Header(std::string_view name) const;  // case-insensitive; first one
  const std::string* Query(std::string_view name) const;   // first one
};

// An open file that a reply's body is read from (e.g. an export written to an unlinked
// temporary file), owned: closed when the last Response holding it goes, on every path.
class BodyFile {
 public:
  explicit BodyFile(int fd) : fd_(fd) {}
  ~BodyFile();
  BodyFile(const BodyFile&) = delete;
  BodyFile& operator=(const BodyFile&) = delete;
  int fd() const { return fd_; }

 private:
  int fd_;
};

struct Response {
  int status = 200;
  std::string content_type = "application/json";
  std::string body;
  std::vector<std::pair<std::string, std::string>> headers;  // extra ones
  // When set, the body is this file from offset 0 to its size when the reply is queued, sent
  // from the descriptor (never read into memory), and `body` is ignored.
  std::shared_ptr<const BodyFile> file = nullptr;
};

// The body of `response`: its `body`, or the whole of its file (for tests and in-process
// callers; the server never reads a file body into memory).
base::Result<std::string> BodyText(const Response& response);

using Handler = std::function<Response(const Request&)>;
// Runs on the request line and headers alone: a Response refuses the request before its body.
using Guard = std::function<std::optional<Response>(const Request&)>;

// What a route takes of a request's body. A GET or HEAD never carries one, whatever its route
// says (400).
enum class Body {
  kNone,   // none: a Content-Length over 0, or a chunked body's first byte, is 413
  kSmall,  // up to kSmallBodyBytes (a POST that acts on its path, e.g. a cancel)
  kFull,   // up to Limits::max_body_bytes
};
inline constexpr std::size_t kSmallBodyBytes = 4096;

class Router {
 public:
  // pattern: an absolute path whose "*" segments each match one non-empty segment
  // ("/api/campaigns/*/jobs"). The first route added that matches wins.
  void Add(std::string method, std::string pattern, Handler handler, Guard guard = {},
           Body body = Body::kFull);

  struct Route {
    std::string method;
    std::vector<std::string> segments;
    Handler handler;
    Guard guard;
    Body body = Body::kFull;
  };
  struct Match {
    const Route* route = nullptr;  // null: no route; then status is 404 or 405
    int status = 0;
    std::string allow;  // for a 405: the methods the path has, "GET, POST"
    std::vector<std::string> captures;
  };
  Match Find(std::string_view method, std::string_view path) const;

 private:
  std::vector<Route> routes_;
};

struct Limits {
  std::size_t max_body_bytes = 1 << 20;
  // Bodies held in memory at once, over all requests: past it, 503 (a flood of uploads).
  std::size_t max_body_bytes_total = 64 << 20;
  int max_connections = 4096;  // then the kernel's backlog holds new ones
  // Open connections from one client address; past it a new one is closed at once (0: no cap).
  // A cluster node may run many workers, each with two keep-alive connections.
  int max_connections_per_client = 256;
  int listen_backlog = 1024;
  int handler_threads = 8;
  int handler_queue = 256;  // requests waiting for a handler thread; past it, 503
  // Per-connection buffer for the request line and headers (and the reply's headers): a head
  // larger than this is refused by the library (431).
  std::size_t connection_memory_bytes = 32 * 1024;
  int idle_timeout_s = 10;      // no byte from the client for this long: closed
  double head_timeout_s = 10;   // request line and headers, from the connection's start or the
                                // end of the previous request on it
  double body_timeout_s = 30;   // the body, once the headers are in
  double reply_timeout_s = 60;  // the client reads the reply, once it is ready
};

struct ServerOptions {
  std::string bind = "127.0.0.1";  // a numeric address or a host name
  int port = 0;                    // 0: any free port (see Server::port())
  // A socket Listen() opened, that Start() takes over (closing it at Stop) instead of binding
  // bind:port itself; -1: none.
  int listen_fd = -1;
  Limits limits;
  // The body of the replies the server makes itself (400, 404, 405, 411, 413, 501, 503, 500);
  // the default is text/plain.
  std::function<Response(int status, const std::string& message)> error;
};

// The steps of a request that need no socket, as the server runs them (tests and fuzzers drive
// a Router with them in-process). `options.error` makes the refusals, as in the server.
//   Admit: the request line and headers (request.body not read yet), in this order: the
//     framing (400 for Content-Length beside Transfer-Encoding, for Content-Length headers that
//     are not one decimal number, the same in each; 501 for a Transfer-Encoding other than one
//     "chunked"; 400 for a GET or HEAD with a Content-Length over 0 or a Transfer-Encoding; each
//     with "Connection: close"), 400 for a control byte in request.path or in a query key or
//     value, 411 for a POST with neither Content-Length nor Transfer-Encoding, the route (404,
//     or 405 with Allow), its guard, 413 for a Content-Length over what the route takes
//     (MaxBodyBytes). Either a refusal, or the route with request.captures set.
//   Handle: the route's handler; an exception it throws becomes a 500.
//   ServeInProcess: Admit, the 413 of a body (chunked) past what the route takes, then Handle:
//     the reply to a client that sent `request` in full, but for the 503s of a busy server.
struct Admission {
  const Router::Route* route = nullptr;  // null: refused
  std::optional<Response> refusal;
};
Admission Admit(const Router& router, Request& request, const ServerOptions& options);
// The most of a body `route` takes (Body): 0, kSmallBodyBytes, or limits.max_body_bytes (which
// also caps kSmall).
std::size_t MaxBodyBytes(const Router::Route& route, const Limits& limits);
Response Handle(const Router::Route& route, const Request& request, const ServerOptions& options);
Response ServeInProcess(const Router& router, Request request, const ServerOptions& options);

// A listening socket on bind:port (SO_REUSEADDR, not SO_REUSEPORT: a port in use fails), for
// a process that must know it can listen before it creates anything (ServerOptions::listen_fd).
// kIOError naming the address, and saying so when another process listens there.
base::Result<int> Listen(const std::string& bind, int port, int backlog = Limits{}.listen_backlog);

class Server {
 public:
  Server(Router router, ServerOptions options);
  ~Server();  // Stop()
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  // Binds (SO_REUSEADDR, not SO_REUSEPORT: a second server on a port in use fails) and starts
  // the threads. Raises the soft limit on open files to the hard one if max_connections needs it.
  base::Status Start();
  int port() const;  // the bound port
  // Stops accepting, answers queued requests 503, lets running handlers finish, closes every
  // connection and joins the threads. Idempotent.
  void Stop();

  struct Counters {
    std::int64_t connections_open = 0;
    std::int64_t closed_past_deadline = 0;  // by the head/body/reply deadlines
    std::int64_t refused_busy = 0;          // 503: full queue or too many bodies at once
  };
  Counters counters() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace gs::http
