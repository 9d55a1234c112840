// The HTTP layer alone (api/http_server.h) on a loopback port, with short limits so that its
// deadlines and refusals are quick to see: routing, guards that run before the body, the body
// limit for Content-Length and chunked bodies (and per route), the framing checks of RFC 9112,
// control bytes in the target, the handler queue, the total body budget, the per-phase
// deadlines, the cap per client address and a prompt Stop() with hundreds of connections open.
#include "api/http_server.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "common/raw_http.h"

namespace gs::http {
namespace {

using Clock = std::chrono::steady_clock;
using gs::testing::BodyOf;
using gs::testing::Chunk;
using gs::testing::RawSocket;
using gs::testing::StatusOf;

double SecondsSince(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

std::string Get(const std::string& path) {
  return "GET " + path + " HTTP/1.1\r\nHost: t\r\n\r\n";
}

std::size_t Count(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (std::size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) {
    ++n;
  }
  return n;
}

class HttpServerTest : public ::testing::Test {
 protected:
  // Routes: GET /echo/*/x (captures and query), POST /upload (the body's size; guarded by
  // "X-Key: k"), POST /small and /none (the body's size; Body::kSmall and kNone), GET /slow
  // (waits until Release()), GET /throw.
  void Start(Limits limits = {}) {
    Router r;
    r.Add("GET", "/echo/*/x", [](const Request& req) {
      const std::string* q = req.Query("q");
      return Response{200, "text/plain", req.captures[0] + "|" + (q ? *q : "-"), {}};
    });
    r.Add("POST", "/echo/*/x", [](const Request&) { return Response{201, "text/plain", "p", {}}; });
    r.Add(
        "POST", "/upload",
        [](const Request& req) {
          return Response{200, "text/plain", std::to_string(req.body.size()), {}};
        },
        [](const Request& req) -> std::optional<Response> {
          const std::string* key = req.Header("x-key");
          if (key && *key == "k") return std::nullopt;
          return Response{401, "text/plain", "no key", {{"WWW-Authenticate", "Key"}}};
        });
    const Handler size = [](const Request& req) {
      return Response{200, "text/plain", std::to_string(req.body.size()), {}};
    };
    r.Add("POST", "/small", size, {}, Body::kSmall);
    r.Add("POST", "/none", size, {}, Body::kNone);
    r.Add("GET", "/slow", [this](const Request&) {
      ++slow_started_;
      std::unique_lock<std::mutex> lock(mu_);
      cv_.wait(lock, [this] { return released_; });
      return Response{200, "text/plain", "slow", {}};
    });
    r.Add("GET", "/throw", [](const Request&) -> Response { throw std::runtime_error("boom"); });
    ServerOptions o;
    o.port = 0;
    o.limits = limits;
    server_ = std::make_unique<Server>(std::move(r), o);
    ASSERT_TRUE(server_->Start().ok());
  }
  void Release() {
    std::lock_guard<std::mutex> lock(mu_);
    released_ = true;
    cv_.notify_all();
  }
  void TearDown() override {
    Release();
    if (server_) server_->Stop();
  }
  int port() const { return server_->port(); }
  std::string Ask(const std::string& request, double seconds = 5) {
    RawSocket s(port());
    EXPECT_TRUE(s.ok());
    EXPECT_TRUE(s.Send(request));
    return s.ReadReply(seconds);
  }

  std::unique_ptr<Server> server_;
  std::mutex mu_;
  std::condition_variable cv_;
  bool released_ = false;
  std::atomic<int> slow_started_{0};
};

TEST_F(HttpServerTest, RoutesCapturesQueryMethodsAndHead) {
  Start();
  std::string r = Ask(Get("/echo/a%20b/x?q=1%2B2&q=3"));
  EXPECT_EQ(StatusOf(r), 200) << r;
  EXPECT_EQ(BodyOf(r), "a b|1+2");
  EXPECT_EQ(StatusOf(Ask(Get("/echo//x"))), 404) << "a * matches a non-empty segment";
  EXPECT_EQ(StatusOf(Ask(Get("/echo/a/x/"))), 404);
  EXPECT_EQ(StatusOf(Ask(Get("/nothing"))), 404);
  r = Ask("DELETE /echo/a/x HTTP/1.1\r\nHost: t\r\n\r\n");
  EXPECT_EQ(StatusOf(r), 405) << r;
  EXPECT_NE(r.find("Allow: GET, POST"), std::string::npos) << r;
  r = Ask("POST /echo/a/x HTTP/1.1\r\nHost: t\r\nContent-Length: 0\r\n\r\n");
  EXPECT_EQ(StatusOf(r), 201) << r;
  r = Ask("HEAD /echo/a/x HTTP/1.1\r\nHost: t\r\nConnection: close\r\n\r\n");
  EXPECT_EQ(StatusOf(r), 200) << r;
  EXPECT_EQ(BodyOf(r), "");
  r = Ask(Get("/throw"));
  EXPECT_EQ(StatusOf(r), 500) << r;
  EXPECT_NE(BodyOf(r).find("boom"), std::string::npos) << r;
}

TEST_F(HttpServerTest, KeepAliveServesRequestsInTurnOnOneConnection) {
  Start();
  RawSocket s(port());
  for (int k = 0; k < 3; ++k) {
    ASSERT_TRUE(s.Send(Get("/echo/" + std::to_string(k) + "/x")));
    const std::string r = s.ReadReply(5);
    EXPECT_EQ(StatusOf(r), 200) << r;
    EXPECT_EQ(BodyOf(r), std::to_string(k) + "|-");
  }
}

// Headers alone, then nothing: a refusal must come without waiting for a body.
TEST_F(HttpServerTest, AGuardAndThe411And413RefuseOnTheHeadersWithoutReadingTheBody) {
  Limits l;
  l.max_body_bytes = 64 * 1024;
  Start(l);
  for (const char* framing : {"Content-Length: 60000", "Transfer-Encoding: chunked"}) {
    RawSocket s(port());
    const auto t0 = Clock::now();
    ASSERT_TRUE(s.Send(std::string("POST /upload HTTP/1.1\r\nHost: t\r\n") + framing + "\r\n\r\n"));
    const std::string r = s.ReadReply(5);
    EXPECT_EQ(StatusOf(r), 401) << framing << ": " << r;
    EXPECT_NE(r.find("WWW-Authenticate: Key"), std::string::npos) << r;
    EXPECT_LT(SecondsSince(t0), 2.0) << framing;
  }
  std::string r = Ask("POST /upload HTTP/1.1\r\nHost: t\r\nX-Key: k\r\n\r\n");
  EXPECT_EQ(StatusOf(r), 411) << r;
  EXPECT_NE(BodyOf(r).find("Content-Length header, 0 for no body"), std::string::npos) << r;
  r = Ask("POST /upload HTTP/1.1\r\nHost: t\r\nX-Key: k\r\nContent-Length: 70000\r\n\r\n");
  EXPECT_EQ(StatusOf(r), 413) << r;
  r = Ask("POST /upload HTTP/1.1\r\nHost: t\r\nX-Key: k\r\nContent-Length: 5\r\n\r\nhello");
  EXPECT_EQ(StatusOf(r), 200) << r;
  EXPECT_EQ(BodyOf(r), "5");
}

TEST_F(HttpServerTest, AChunkedBodyPastTheLimitIs413WhileTheClientKeepsTheConnection) {
  Limits l;
  l.max_body_bytes = 64 * 1024;
  Start(l);
  {
    RawSocket s(port());
    ASSERT_TRUE(
        s.Send("POST /upload HTTP/1.1\r\nHost: t\r\nX-Key: k\r\n"
               "Transfer-Encoding: chunked\r\n\r\n" +
               Chunk(std::string(50000, 'a')) + Chunk("b") + Chunk("") + "\r\n"));
    const std::string r = s.ReadReply(5);
    EXPECT_EQ(StatusOf(r), 200) << r;
    EXPECT_EQ(BodyOf(r), "50001");
  }
  RawSocket s(port());
  ASSERT_TRUE(
      s.Send("POST /upload HTTP/1.1\r\nHost: t\r\nX-Key: k\r\n"
             "Transfer-Encoding: chunked\r\n\r\n"));
  for (int k = 0; k < 3; ++k) ASSERT_TRUE(s.Send(Chunk(std::string(30000, 'x'))));
  // No last chunk: the body has not ended, and the answer comes anyway.
  const std::string r = s.ReadReply(5);
  EXPECT_EQ(StatusOf(r), 413) << r;
  EXPECT_NE(r.find("Connection: close"), std::string::npos) << r;
  EXPECT_TRUE(s.ClosedWithin(8)) << "drained, then closed";
  EXPECT_EQ(StatusOf(Ask(Get("/echo/1/x"))), 200);
}

TEST_F(HttpServerTest, AFullHandlerQueueIs503AtOnceAndQueuedRequestsRunInTurn) {
  Limits l;
  l.handler_threads = 1;
  l.handler_queue = 1;
  Start(l);
  RawSocket running(port()), queued(port()), refused(port());
  ASSERT_TRUE(running.Send(Get("/slow")));
  for (int k = 0; k < 200 && slow_started_ == 0; ++k) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_EQ(slow_started_, 1);
  ASSERT_TRUE(queued.Send(Get("/echo/q/x")));
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  const auto t0 = Clock::now();
  ASSERT_TRUE(refused.Send(Get("/echo/r/x")));
  const std::string r = refused.ReadReply(5);
  EXPECT_EQ(StatusOf(r), 503) << r;
  EXPECT_LT(SecondsSince(t0), 1.0);
  EXPECT_FALSE(queued.Readable(0.2)) << "still waiting for the handler thread";
  Release();
  EXPECT_EQ(StatusOf(running.ReadReply(5)), 200);
  EXPECT_EQ(BodyOf(queued.ReadReply(5)), "q|-");
  EXPECT_GE(server_->counters().refused_busy, 1);
}

TEST_F(HttpServerTest, UploadsPastTheTotalBodyBudgetAre503) {
  Limits l;
  l.max_body_bytes = 64 * 1024;
  l.max_body_bytes_total = 100 * 1024;
  Start(l);
  const std::string head =
      "POST /upload HTTP/1.1\r\nHost: t\r\nX-Key: k\r\nContent-Length: 60000\r\n\r\n";
  RawSocket first(port()), second(port());
  ASSERT_TRUE(first.Send(head + "x"));
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  ASSERT_TRUE(second.Send(head));
  const std::string r = second.ReadReply(5);
  EXPECT_EQ(StatusOf(r), 503) << r;
  ASSERT_TRUE(first.Send(std::string(59999, 'y')));
  EXPECT_EQ(BodyOf(first.ReadReply(5)), "60000");
  // The budget is back once the first body has been answered.
  const std::string again = Ask(head + std::string(60000, 'z'));
  EXPECT_EQ(BodyOf(again), "60000") << again;
}

TEST_F(HttpServerTest, IdleTricklingAndSlowBodyClientsAreClosedAtTheirDeadlines) {
  Limits l;
  l.idle_timeout_s = 2;
  l.head_timeout_s = 1;
  l.body_timeout_s = 1;
  Start(l);
  RawSocket idle(port()), trickler(port()), slow_body(port());
  ASSERT_TRUE(slow_body.Send(
      "POST /upload HTTP/1.1\r\nHost: t\r\nX-Key: k\r\nContent-Length: 1000\r\n\r\n"));
  const std::string request = Get("/echo/t/x");
  const auto t0 = Clock::now();
  double trickler_closed = 0, slow_body_closed = 0, idle_closed = 0;
  std::size_t sent = 0;
  while (SecondsSince(t0) < 6 && (!trickler_closed || !slow_body_closed || !idle_closed)) {
    if (!trickler_closed) {
      if (!trickler.Send(request.substr(sent % 8, 1)) || trickler.Readable(0)) {
        trickler_closed = SecondsSince(t0);
      }
      ++sent;
    }
    if (!slow_body_closed && (!slow_body.Send("b") || slow_body.Readable(0))) {
      slow_body_closed = SecondsSince(t0);
    }
    if (!idle_closed && idle.Readable(0)) idle_closed = SecondsSince(t0);
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  // Each one kept sending (or stayed within the idle timeout): only the deadlines close them.
  EXPECT_GT(trickler_closed, 0.8);
  EXPECT_LT(trickler_closed, 2.0);
  EXPECT_GT(slow_body_closed, 0.8);
  EXPECT_LT(slow_body_closed, 2.0);
  EXPECT_GT(idle_closed, 0.8);
  EXPECT_LT(idle_closed, 4.0);
  EXPECT_GE(server_->counters().closed_past_deadline, 2);
  EXPECT_EQ(StatusOf(Ask(Get("/echo/1/x"))), 200);
}

// Request smuggling (RFC 9112 §6.1): a proxy in front that goes by the Content-Length sees one
// request; a server that goes by the chunked coding would serve a second one hidden in it.
TEST_F(HttpServerTest, ContentLengthBesideTransferEncodingIs400AndNothingAfterItIsServed) {
  Start();
  const std::string hidden = Get("/echo/smuggled/x");
  RawSocket s(port());
  ASSERT_TRUE(s.Send("POST /upload HTTP/1.1\r\nHost: t\r\nX-Key: k\r\nContent-Length: " +
                     std::to_string(5 + hidden.size()) +
                     "\r\nTransfer-Encoding: chunked\r\n\r\n0\r\n\r\n" + hidden));
  bool closed = false;
  const std::string all = s.ReadToEnd(5, closed);
  EXPECT_EQ(StatusOf(all), 400) << all;
  EXPECT_NE(BodyOf(all).find("both Content-Length and Transfer-Encoding"), std::string::npos)
      << all;
  EXPECT_EQ(Count(all, "Connection: close"), 1u) << all;
  EXPECT_EQ(Count(all, "HTTP/1.1 "), 1u) << "one reply only: " << all;
  EXPECT_TRUE(closed);
}

TEST_F(HttpServerTest, ContentLengthsThatDifferOrAreAListAre400AndClose) {
  Start();
  for (const char* lengths :
       {"Content-Length: 5\r\nContent-Length: 6", "Content-Length: 6\r\ncontent-length: 5",
        "Content-Length: 5, 6", "Content-Length: 5, 5"}) {
    RawSocket s(port());
    ASSERT_TRUE(s.Send(std::string("POST /upload HTTP/1.1\r\nHost: t\r\nX-Key: k\r\n") + lengths +
                       "\r\n\r\nhello!" + Get("/echo/smuggled/x")));
    bool closed = false;
    const std::string all = s.ReadToEnd(5, closed);
    // A list is not a number, and the library refuses it before Admit (0.9.75 writes the head
    // of its own 400 twice, then closes).
    EXPECT_EQ(StatusOf(all), 400) << lengths << ": " << all;
    EXPECT_EQ(all.find("smuggled|-"), std::string::npos) << lengths << ": " << all;
    EXPECT_TRUE(closed) << lengths;
  }
  // The same length twice is one length.
  const std::string r =
      Ask("POST /upload HTTP/1.1\r\nHost: t\r\nX-Key: k\r\nContent-Length: 5\r\nContent-Length: "
          "5\r\n\r\nhello");
  EXPECT_EQ(StatusOf(r), 200) << r;
  EXPECT_EQ(BodyOf(r), "5");
}

TEST_F(HttpServerTest, ATransferCodingOtherThanChunkedIs501AtOnceAndCloses) {
  Start();
  for (const char* coding : {"gzip", "gzip, chunked", "chunked, chunked", "identity",
                             "chunked\r\nTransfer-Encoding: gzip"}) {
    RawSocket s(port());
    const auto t0 = Clock::now();
    ASSERT_TRUE(s.Send(std::string("POST /upload HTTP/1.1\r\nHost: t\r\nX-Key: k\r\n") +
                       "Transfer-Encoding: " + coding + "\r\n\r\n"));
    bool closed = false;
    const std::string all = s.ReadToEnd(3, closed);
    EXPECT_EQ(StatusOf(all), 501) << coding << ": " << all;
    EXPECT_NE(all.find("Connection: close"), std::string::npos) << coding << ": " << all;
    EXPECT_NE(BodyOf(all).find("only chunked"), std::string::npos) << coding << ": " << all;
    EXPECT_TRUE(closed) << coding;
    EXPECT_LT(SecondsSince(t0), 1.0) << coding;
  }
  const std::string r =
      Ask("POST /upload HTTP/1.1\r\nHost: t\r\nX-Key: k\r\nTransfer-Encoding: Chunked\r\n\r\n" +
          Chunk("abc") + Chunk("") + "\r\n");
  EXPECT_EQ(BodyOf(r), "3") << r;
}

TEST_F(HttpServerTest, AGetOrHeadWithABodyIs400AndCloses) {
  Start();
  for (const std::string& request :
       {std::string("GET /echo/1/x HTTP/1.1\r\nHost: t\r\nContent-Length: 5\r\n\r\nhello"),
        "GET /echo/1/x HTTP/1.1\r\nHost: t\r\nTransfer-Encoding: chunked\r\n\r\n" + Chunk(""),
        std::string("HEAD /echo/1/x HTTP/1.1\r\nHost: t\r\nContent-Length: 3\r\n\r\nabc"),
        std::string("GET /nothing HTTP/1.1\r\nHost: t\r\nContent-Length: 1\r\n\r\nx")}) {
    RawSocket s(port());
    ASSERT_TRUE(s.Send(request + Get("/echo/smuggled/x")));
    bool closed = false;
    const std::string all = s.ReadToEnd(5, closed);
    EXPECT_EQ(StatusOf(all), 400) << request << all;
    if (request.rfind("HEAD", 0) != 0) {
      EXPECT_NE(BodyOf(all).find("takes no body"), std::string::npos) << request << all;
    }
    EXPECT_EQ(Count(all, "HTTP/1.1 "), 1u) << request << all;
    EXPECT_TRUE(closed) << request;
  }
  const std::string r = Ask("GET /echo/1/x HTTP/1.1\r\nHost: t\r\nContent-Length: 0\r\n\r\n");
  EXPECT_EQ(StatusOf(r), 200) << r;
}

// The library hands the decoded path over as a C string: %00 would cut it short, and the other
// control bytes would reach a handler.
TEST_F(HttpServerTest, AControlByteInThePathOrAQueryKeyOrValueIs400PercentEncodedOrNot) {
  Start();
  for (const char* target :
       {"/echo/1%00/x", "/echo/1%00", "/echo/1%01/x", "/echo/1%1F/x", "/echo/1%7f/x",
        "/echo/1%0d%0aX-Injected:%20y/x", "/echo/1\x01/x", "/echo/1/x?q=a%00b", "/echo/1/x?q=%1b",
        "/echo/1/x?a=1&q=%7F", "/echo/1/x?%00=1", "/echo/1/x?k%0a"}) {
    const std::string r = Ask(Get(target));
    EXPECT_EQ(StatusOf(r), 400) << target << ": " << r;
    EXPECT_NE(BodyOf(r).find("control byte"), std::string::npos) << target << ": " << r;
  }
  // The decoding is otherwise the library's: a literal percent, a malformed escape, '+' in the
  // query, and bytes past 0x7f.
  for (const auto& [target, body] : std::vector<std::pair<std::string, std::string>>{
           {"/echo/1%2500/x", "1%00|-"},
           {"/echo/1%0/x?q=%", "1%0|%"},
           {"/echo/a%20b/x?q=1+2%2b3", "a b|1 2+3"},
           {"/echo/%e2%82%ac/x?q=%C3%A9", "\xe2\x82\xac|\xc3\xa9"}}) {
    const std::string r = Ask(Get(target));
    EXPECT_EQ(StatusOf(r), 200) << target << ": " << r;
    EXPECT_EQ(BodyOf(r), body) << target;
  }
}

TEST_F(HttpServerTest, ARouteTakesNoMoreBodyThanItSays) {
  Limits l;
  l.max_body_bytes = 64 * 1024;
  Start(l);
  const std::string small(kSmallBodyBytes, 's');
  auto post = [&](const char* path, const std::string& framing, const std::string& body) {
    return Ask(std::string("POST ") + path + " HTTP/1.1\r\nHost: t\r\n" + framing + "\r\n\r\n" +
               body);
  };
  auto length = [](const std::string& body) {
    return "Content-Length: " + std::to_string(body.size());
  };
  std::string r = post("/small", length(small), small);
  EXPECT_EQ(BodyOf(r), std::to_string(kSmallBodyBytes)) << r;
  r = post("/small", length(small + "s"), "");
  EXPECT_EQ(StatusOf(r), 413) << r;
  r = post("/small", "Transfer-Encoding: chunked", Chunk(small) + Chunk("s"));
  EXPECT_EQ(StatusOf(r), 413) << r;
  r = post("/none", "Content-Length: 0", "");
  EXPECT_EQ(BodyOf(r), "0") << r;
  r = post("/none", "Content-Length: 1", "");
  EXPECT_EQ(StatusOf(r), 413) << r;
  r = post("/none", "Transfer-Encoding: chunked", Chunk("x"));
  EXPECT_EQ(StatusOf(r), 413) << r;
  r = post("/upload", "X-Key: k\r\n" + length(small + small), small + small);
  EXPECT_EQ(BodyOf(r), std::to_string(2 * kSmallBodyBytes)) << "kFull, the default: " << r;
}

// The budget of bodies held at once is taken only by a request its route and guard admit.
TEST_F(HttpServerTest, GetsAndUnguardedPostsWithALengthReserveNoneOfTheBodyBudget) {
  Limits l;
  l.max_body_bytes = 64 * 1024;
  l.max_body_bytes_total = 100 * 1024;
  Start(l);
  std::vector<RawSocket> slow;
  for (int k = 0; k < 8; ++k) {
    slow.emplace_back(port());
    ASSERT_TRUE(slow.back().Send(k % 2 == 0
                                     ? "GET /echo/1/x HTTP/1.1\r\nHost: t\r\nContent-Length: "
                                       "60000\r\n\r\n"
                                     : "POST /upload HTTP/1.1\r\nHost: t\r\nContent-Length: "
                                       "60000\r\n\r\n"));
  }
  for (int k = 0; k < 8; ++k) {
    const std::string r = slow[k].ReadReply(5);
    EXPECT_EQ(StatusOf(r), k % 2 == 0 ? 400 : 401) << r;
  }
  const std::string r = Ask("POST /upload HTTP/1.1\r\nHost: t\r\nX-Key: k\r\nContent-Length: " +
                            std::to_string(60000) + "\r\n\r\n" + std::string(60000, 'b'));
  EXPECT_EQ(BodyOf(r), "60000") << r;
  EXPECT_EQ(server_->counters().refused_busy, 0);
}

TEST_F(HttpServerTest, ConnectionsPastTheCapPerClientAddressAreClosedAtOnceOthersAreServed) {
  Limits l;
  l.max_connections_per_client = 4;
  Start(l);
  std::vector<RawSocket> held;
  for (int k = 0; k < 4; ++k) {
    held.emplace_back(port());
    ASSERT_TRUE(held.back().Send("GET /echo/1/x HTTP/1.1\r\n"));
  }
  const auto until = Clock::now() + std::chrono::seconds(5);
  while (server_->counters().connections_open < 4 && Clock::now() < until) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_EQ(server_->counters().connections_open, 4);
  RawSocket fifth(port());
  ASSERT_TRUE(fifth.ok());
  const auto t0 = Clock::now();
  EXPECT_TRUE(fifth.ClosedWithin(3)) << "a fifth connection from 127.0.0.1";
  EXPECT_LT(SecondsSince(t0), 1.0);
  {
    RawSocket other(port(), "127.0.0.2");
    ASSERT_TRUE(other.ok());
    ASSERT_TRUE(other.Send(Get("/echo/other/x")));
    EXPECT_EQ(BodyOf(other.ReadReply(5)), "other|-") << "another address is served";
  }
  // Once one of the four has gone, 127.0.0.1 is served again.
  held.pop_back();
  std::string r;
  while (StatusOf(r) != 200 && Clock::now() < until + std::chrono::seconds(5)) {
    RawSocket again(port());
    if (again.Send(Get("/echo/again/x"))) r = again.ReadReply(1);
  }
  EXPECT_EQ(BodyOf(r), "again|-") << r;
}

TEST_F(HttpServerTest, StopIsPromptWithHundredsOfConnectionsOpenAndAHandlerRunning) {
  gs::testing::RaiseOpenFileLimit();
  Limits l;
  l.max_connections_per_client = 0;  // all of them come from 127.0.0.1
  Start(l);
  std::vector<RawSocket> idle;
  for (int k = 0; k < 300; ++k) idle.emplace_back(port());
  RawSocket half(port());
  ASSERT_TRUE(half.Send("GET /echo/1/x HTTP/1.1\r\nHo"));
  RawSocket slow(port());
  ASSERT_TRUE(slow.Send(Get("/slow")));
  for (int k = 0; k < 200 && slow_started_ == 0; ++k) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  std::thread releaser([this] {
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    Release();
  });
  const auto t0 = Clock::now();
  server_->Stop();
  EXPECT_LT(SecondsSince(t0), 2.0);
  releaser.join();
  EXPECT_EQ(StatusOf(slow.ReadReply(2)), 200) << "the running handler finished its reply";
  EXPECT_TRUE(idle.front().ClosedWithin(1));
  EXPECT_TRUE(half.ClosedWithin(1));
}

TEST_F(HttpServerTest, ASecondServerOnThePortFailsToBind) {
  Start();
  ServerOptions o;
  o.port = port();
  Server second(Router{}, o);
  const base::Status s = second.Start();
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.ToString().find("another process listens there"), std::string::npos) << s.ToString();
}

}  // namespace
}  // namespace gs::http
