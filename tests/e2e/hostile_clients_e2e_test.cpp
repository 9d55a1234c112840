// End to end against a real `grainsweep serve` whose clients misbehave: bodies that never end or
// pass the limit, bodies sent without the token, bytes that are not UTF-8, JSON nested 75 000
// deep, hundreds of idle and trickling connections, SIGTERM and SIGHUP while they are open and
// a real job runs, databases that cannot be written, token files no request could carry, GETs
// that announce a body, and thousands of idle connections from one address.
#include <gtest/gtest.h>
#include <signal.h>
#include <sqlite3.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "api/client.h"
#include "common/process.h"
#include "common/raw_http.h"
#include "common/sql_text.h"
#include "common/temp_dir.h"
#include "common/wait.h"

#ifndef GRAINSWEEP_BIN
#error "GRAINSWEEP_BIN must name the grainsweep binary"
#endif

namespace gs::e2e {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using Clock = std::chrono::steady_clock;
using gs::testing::BodyOf;
using gs::testing::Chunk;
using gs::testing::FreePort;
using gs::testing::RawSocket;
using gs::testing::RssMiB;
using gs::testing::StatusOf;
using gs::testing::WriteFile;

double SecondsSince(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

struct TempDir : gs::testing::TempDir {
  TempDir() : gs::testing::TempDir("gs-hostile-clients") {}
};

std::vector<std::string> WithProgram(std::vector<std::string> args) {
  args.insert(args.begin(), GRAINSWEEP_BIN);
  return args;
}

// A `grainsweep serve` on a free port, with the real engine; `extra`: more of its options.
class Serve {
 public:
  explicit Serve(const TempDir& dir, const std::string& token_file = {},
                 const std::vector<std::string>& extra = {})
      : dir_(dir), port_(FreePort()) {
    std::vector<std::string> args = {"serve",  "--db",           dir.File("db"),
                                     "--data", dir.File("data"), "--workers",
                                     "1",      "--port",         std::to_string(port_)};
    if (!token_file.empty()) {
      args.push_back("--token-file");
      args.push_back(token_file);
    }
    args.insert(args.end(), extra.begin(), extra.end());
    // No test here runs a job on this server except with the real engine: no fake runner.
    process_ = std::make_unique<gs::testing::Process>(WithProgram(args), std::vector<std::string>{},
                                                      dir.File("serve.out"), dir.File("serve.err"));
    api::ApiClient client(Url());
    const auto until = Clock::now() + std::chrono::seconds(15);
    while (Clock::now() < until) {
      auto r = client.Get("/api/health");
      if (r.ok() && r->status == 200) {
        // owner: hostname:pid:start-time
        const std::string owner = r->json.value("owner", "");
        const auto first = owner.find(':');
        pid_ = std::atoi(owner.c_str() + first + 1);
        return;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    ADD_FAILURE() << "the server did not come up: " << process_->Stderr();
  }
  std::string Url() const { return "http://127.0.0.1:" + std::to_string(port_); }
  int port() const { return port_; }
  int pid() const { return pid_; }
  gs::testing::Process& process() { return *process_; }
  bool Healthy() {
    api::ApiClient client(Url());
    auto r = client.Get("/api/health");
    return r.ok() && r->status == 200;
  }

 private:
  const TempDir& dir_;
  int port_;
  int pid_ = 0;
  std::unique_ptr<gs::testing::Process> process_;
};

// The crowds below stand for many clients, but all connect from 127.0.0.1: past the default cap
// per client address (256) the server would close most of them at once.
const std::vector<std::string> kManyClientsOnOneAddress = {"--max-connections-per-client", "4096"};

const std::string kChunkedPost =
    "POST /api/campaigns HTTP/1.1\r\nHost: t\r\nTransfer-Encoding: chunked\r\n\r\n";

TEST(HostileServeE2E, AChunkedBodyOverTheLimitIs413BeforeItEndsWhileTheServerStaysSmall) {
  TempDir dir;
  Serve serve(dir);
  ASSERT_GT(serve.pid(), 0);
  const double rss0 = RssMiB(serve.pid());
  const std::string chunk = Chunk(std::string(64 * 1024, ' '));
  {
    // 1.5 MiB of chunks, no last chunk, and the socket kept open: the answer comes anyway.
    RawSocket s(serve.port());
    ASSERT_TRUE(s.Send(kChunkedPost));
    for (int k = 0; k < 24; ++k) ASSERT_TRUE(s.Send(chunk));
    const std::string reply = s.ReadReply(5);
    EXPECT_EQ(StatusOf(reply), 413) << reply;
    EXPECT_TRUE(json::parse(BodyOf(reply), nullptr, false)["error"].is_string()) << reply;
  }
  // Streaming as fast as it can (up to 256 MiB): the answer arrives early, and the body is
  // never held.
  RawSocket s(serve.port());
  ASSERT_TRUE(s.Send(kChunkedPost));
  std::size_t sent = 0;
  double peak = rss0;
  for (int k = 0; k < 4096; ++k) {
    if (s.Readable(0) || !s.Send(chunk)) break;
    sent += 64 * 1024;
    if (k % 32 == 0) peak = std::max(peak, RssMiB(serve.pid()));
  }
  const std::string reply = s.ReadReply(5);
  peak = std::max(peak, RssMiB(serve.pid()));
  EXPECT_EQ(StatusOf(reply), 413) << reply;
  EXPECT_LT(sent, std::size_t{64} << 20) << "the answer came before the body's end";
  EXPECT_LT(peak - rss0, 50.0) << "RSS " << rss0 << " -> " << peak << " MiB";
  std::printf("chunked: answered after %.1f MiB sent; RSS %.0f -> %.0f MiB\n",
              static_cast<double>(sent) / (1 << 20), rss0, peak);
  EXPECT_TRUE(serve.Healthy());
}

TEST(HostileServeE2E, AnUnauthorizedPostIs401BeforeAnyByteOfItsBody) {
  TempDir dir;
  WriteFile(dir.File("token"), "tok\n");
  Serve serve(dir, dir.File("token"));
  ASSERT_GT(serve.pid(), 0);
  const double rss0 = RssMiB(serve.pid());
  for (const char* framing :
       {"Transfer-Encoding: chunked", "Content-Length: 104857600", "Content-Length: 1000"}) {
    RawSocket s(serve.port());
    const auto t0 = Clock::now();
    ASSERT_TRUE(
        s.Send(std::string("POST /api/campaigns HTTP/1.1\r\nHost: t\r\n") + framing + "\r\n\r\n"));
    const std::string reply = s.ReadReply(5);
    EXPECT_EQ(StatusOf(reply), 401) << framing << ": " << reply;
    EXPECT_LT(SecondsSince(t0), 2.0) << framing;
    // What the client sends after the refusal is not kept.
    for (int k = 0; k < 256 && s.Send(Chunk(std::string(64 * 1024, 'x'))); ++k) {
    }
  }
  EXPECT_LT(RssMiB(serve.pid()) - rss0, 50.0);
  EXPECT_EQ(Sql(dir.File("db"), "SELECT COUNT(*) FROM campaigns"), "0");
}

TEST(HostileServeE2E, InvalidUtf8InABodyIs400WithAMessage) {
  TempDir dir;
  Serve serve(dir);
  api::ApiClient client(serve.Url());
  for (const std::string& body :
       {std::string("{\"name\": \"\xff\xfe\"}"), std::string("{\"\xc3\x28\": 1}"),
        std::string("{\"name\": \"ok\", \"grid\": \"\xed\xa0\x80\"}")}) {
    auto r = client.Post("/api/campaigns", body);
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    EXPECT_EQ(r->status, 400) << r->body;
    EXPECT_TRUE(r->json["error"].is_string()) << r->body;
  }
  EXPECT_TRUE(serve.Healthy());
}

// Needs the spec reader's nesting limit (the parser built paths for every level, O(depth^2)).
TEST(HostileServeE2E, ABodyNested75000DeepIs4xxAndTheServerStaysUp) {
  TempDir dir;
  Serve serve(dir);
  api::ApiClient client(serve.Url());
  const int depth = 75000;
  const std::vector<std::string> bodies = {
      std::string(depth, '[') + std::string(depth, ']'),
      "{\"name\": \"deep\", \"grid\": " + std::string(depth, '[') + std::string(depth, ']') + "}",
      [&] {
        std::string s;
        for (int k = 0; k < depth; ++k) s += "{\"a\":";
        return s + "1" + std::string(depth, '}');
      }()};
  for (const std::string& body : bodies) {
    const auto t0 = Clock::now();
    auto r = client.Post("/api/campaigns", body);
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    EXPECT_GE(r->status, 400) << r->body.substr(0, 300);
    EXPECT_LT(r->status, 500) << r->body.substr(0, 300);
    EXPECT_LT(SecondsSince(t0), 5.0);
    ASSERT_TRUE(serve.Healthy());
  }
}

// Idle sockets and sockets that trickle a header byte every 200 ms, for as long as they live.
class HostileCrowd {
 public:
  HostileCrowd(int port, int idle, int trickling) {
    gs::testing::RaiseOpenFileLimit();
    // The trickling ones first: a server with a thread per connection gives them its threads.
    for (int k = 0; k < trickling; ++k) trickling_.emplace_back(port);
    for (int k = 0; k < idle; ++k) idle_.emplace_back(port);
    thread_ = std::thread([this] {
      const std::string head = "GET /api/health HTTP/1.1\r\nHost: t\r\nX-Slow: ";
      for (std::size_t i = 0; !stop_; ++i) {
        const char byte = i < head.size() ? head[i] : 'a';
        for (RawSocket& s : trickling_) s.Send(std::string_view(&byte, 1));
        std::this_thread::sleep_for(std::chrono::milliseconds(200));
      }
    });
  }
  ~HostileCrowd() {
    stop_ = true;
    thread_.join();
  }
  bool AllConnected() const {
    for (const auto& s : idle_) {
      if (!s.ok()) return false;
    }
    for (const auto& s : trickling_) {
      if (!s.ok()) return false;
    }
    return true;
  }

 private:
  std::vector<RawSocket> idle_, trickling_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

TEST(HostileServeE2E, AGetAnswersWithin1sBeside500IdleAnd100TricklingConnections) {
  TempDir dir;
  Serve serve(dir, {}, kManyClientsOnOneAddress);
  HostileCrowd crowd(serve.port(), 500, 100);
  ASSERT_TRUE(crowd.AllConnected());
  std::this_thread::sleep_for(std::chrono::seconds(1));
  double worst = 0;
  for (int k = 0; k < 5; ++k) {
    RawSocket s(serve.port());
    const auto t0 = Clock::now();
    ASSERT_TRUE(s.Send("GET /api/campaigns HTTP/1.1\r\nHost: t\r\n\r\n"));
    const std::string reply = s.ReadReply(5);
    const double took = SecondsSince(t0);
    EXPECT_EQ(StatusOf(reply), 200) << reply;
    worst = std::max(worst, took);
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  std::printf("GET beside 500 idle + 100 trickling connections: worst of 5 %.1f ms\n",
              worst * 1000);
  EXPECT_LT(worst, 1.0);
}

// A real-engine job long enough to be mid-shear when the signal comes: N = 256, Omega/2pi =
// 1e-4, 1 + 10 cycles (1 + 2 cycles, about 10 s when written, ran in 2-3 s with the faster
// engine and could end before the signal on an idle machine; the stop ends the test, so the
// longer job costs nothing).
void StopWhileAJobRunsAndHostileClientsHang(int signal_number) {
#ifndef GS_E2E_HAVE_RUNNER
  GTEST_SKIP() << "grainsweep was built without gs_runner";
#else
  TempDir dir;
  Serve serve(dir, {}, kManyClientsOnOneAddress);
  api::ApiClient client(serve.Url());
  auto submitted =
      client.Post("/api/campaigns",
                  R"({"name": "stop", "grid": {"pressure_hat": [2e-3], "gamma0_eff": [2e-4],
          "omega_hat_over_2pi": [1e-4], "mu": [1.0]}, "system": {"N": 256, "seeds": [1]},
          "protocol": {"cycles_discard": 1, "cycles_average": 10}})");
  ASSERT_TRUE(submitted.ok());
  ASSERT_EQ(submitted->status, 201) << submitted->body;
  const std::string db = dir.File("db");
  const auto until = Clock::now() + std::chrono::seconds(90);
  std::string progress;
  while (Clock::now() < until) {
    progress = Sql(db, "SELECT progress FROM jobs WHERE kind = 'shear' AND state = 'running'");
    if (!progress.empty() && std::atof(progress.c_str()) > 0.05) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  ASSERT_GT(std::atof(progress.c_str()), 0.05) << "the shear job did not get going";
  const std::string key = Sql(db, "SELECT key FROM jobs WHERE kind = 'shear'");
  const fs::path checkpoint = fs::path(dir.File("data")) / "jobs" / key / "checkpoint";
  ASSERT_FALSE(fs::exists(checkpoint)) << "a checkpoint only every 120 s, or at the stop";

  HostileCrowd crowd(serve.port(), 500, 100);
  RawSocket endless(serve.port());  // a chunked upload that never ends
  ASSERT_TRUE(endless.Send(kChunkedPost + Chunk("{\"name\": ")));
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  const auto t0 = Clock::now();
  serve.process().Signal(signal_number);
  int status = -1;
  const bool exited = serve.process().WaitFor(10, status);
  const double took = SecondsSince(t0);
  std::printf("signal %d to exit: %.2f s\n", signal_number, took);
  ASSERT_TRUE(exited) << "still running 10 s after the signal";
  EXPECT_EQ(status, 0) << serve.process().Stderr();
  EXPECT_NE(serve.process().Stderr().find("running jobs write a checkpoint"), std::string::npos);
  EXPECT_EQ(Sql(db, "SELECT state FROM jobs WHERE kind = 'shear'"), "pending");
  EXPECT_EQ(Sql(db, "SELECT COUNT(*) FROM jobs WHERE state = 'running'"), "0");
  EXPECT_EQ(Sql(db, "SELECT attempts FROM jobs WHERE kind = 'shear'"), "0")
      << "a stop is not a failed attempt";
  EXPECT_TRUE(fs::exists(checkpoint)) << checkpoint;
#endif
}

TEST(HostileServeE2E, SigtermWithHostileClientsOpenCheckpointsTheRunningRealJobWithin10s) {
  StopWhileAJobRunsAndHostileClientsHang(SIGTERM);
}

TEST(HostileServeE2E, SighupTakesTheSamePathAsSigterm) {
  StopWhileAJobRunsAndHostileClientsHang(SIGHUP);
}

// ---- databases that cannot be written -------------------------------------------------------

const char* kSpec = R"({"name": "ro", "grid": {"pressure_hat": [1e-3], "gamma0_eff": [1e-4],
    "omega_hat_over_2pi": [1e-3], "mu": [1.0]}, "system": {"N": 64, "seeds": [1]}})";

std::string FirstExisting(std::initializer_list<const char*> paths) {
  for (const char* p : paths) {
    if (fs::exists(p)) return p;
  }
  return {};
}

struct Outcome {
  int status = -1;
  std::string err;
};

// `args` for a user who is not root: tests run as root, who may write any file whatever its
// mode, so the command runs as nobody (setpriv) then; another user runs it as it is.
std::vector<std::string> Unprivileged(std::vector<std::string> args) {
  args = WithProgram(std::move(args));
  if (geteuid() == 0) {
    const std::string setpriv = FirstExisting({"/usr/bin/setpriv", "/bin/setpriv"});
    EXPECT_FALSE(setpriv.empty()) << "running as root and there is no setpriv to drop to nobody";
    args.insert(args.begin(), {setpriv, "--reuid=65534", "--regid=65534", "--clear-groups"});
  }
  return args;
}

Outcome RunUnprivileged(const TempDir& dir, std::vector<std::string> args) {
  gs::testing::Process p(Unprivileged(std::move(args)), {}, dir.File("cmd.out"),
                         dir.File("cmd.err"));
  Outcome o;
  o.status = p.WaitOrKill(20);
  o.err = p.Stderr();
  fs::remove(dir.File("cmd.err"));
  return o;
}

void GiveToNobody(const std::string& path) {
  if (geteuid() == 0) {
    ASSERT_EQ(chown(path.c_str(), 65534, 65534), 0) << path;
  }
}

TEST(ReadOnlyDatabaseE2E, ServeRunAndSubmitRefuseADatabaseTheyCannotWriteNamingWhy) {
  TempDir dir;
  const std::string home = dir.File("home");
  const std::string db = home + "/db";
  fs::create_directory(home);
  WriteFile(dir.File("spec.json"), kSpec);
  {
    gs::testing::Process submit(WithProgram({"submit", dir.File("spec.json"), "--db", db}), {},
                                dir.File("s.out"), dir.File("s.err"));
    ASSERT_EQ(submit.Wait(), 0) << submit.Stderr();
  }
  fs::remove(db + "-wal");
  fs::remove(db + "-shm");
  chmod(fs::path(home).parent_path().c_str(), 0755);
  chmod(dir.File("spec.json").c_str(), 0644);
  GiveToNobody(home);
  GiveToNobody(db);
  // The file without write permission.
  ASSERT_EQ(chmod(db.c_str(), 0444), 0);
  const std::vector<std::vector<std::string>> commands = {
      {"serve", "--db", db, "--data", home + "/data", "--port", std::to_string(FreePort())},
      {"run", dir.File("spec.json"), "--db", db, "--data", home + "/data"},
      {"submit", dir.File("spec.json"), "--db", db}};
  for (const auto& command : commands) {
    const Outcome o = RunUnprivileged(dir, command);
    EXPECT_EQ(o.status, 1) << command[0] << ": " << o.err;
    EXPECT_NE(o.err.find("cannot open database " + db + " for writing: no write permission"),
              std::string::npos)
        << command[0] << ": " << o.err;
  }
  // A writable file in a directory where SQLite cannot create db-wal.
  ASSERT_EQ(chmod(db.c_str(), 0644), 0);
  ASSERT_EQ(chmod(home.c_str(), 0555), 0);
  const Outcome o = RunUnprivileged(dir, commands[0]);
  chmod(home.c_str(), 0755);
  EXPECT_EQ(o.status, 1) << o.err;
  EXPECT_NE(o.err.find("permission denied on directory " + home + " (SQLite needs to create " + db +
                       "-wal there)"),
            std::string::npos)
      << o.err;
  // With both writable, the same user's serve starts: it answers its health route, with the
  // campaign in the database it opened (and stops on SIGTERM).
  gs::testing::Process serve(Unprivileged(commands[0]), {}, dir.File("ok.out"), dir.File("ok.err"));
  api::ApiClient client("http://127.0.0.1:" + commands[0][6]);
  int status = -1;
  auto answers = [&] {
    auto r = client.Get("/api/campaigns");
    return (r.ok() && r->status == 200) || serve.WaitFor(0, status);
  };
  ASSERT_TRUE(gs::testing::WaitUntil(answers, std::chrono::seconds(60), "serve to answer"));
  ASSERT_FALSE(serve.WaitFor(0, status)) << "serve stopped: " << serve.Stderr();
  auto campaigns = client.Get("/api/campaigns");
  ASSERT_TRUE(campaigns.ok());
  EXPECT_NE(campaigns->body.find("\"name\":\"ro\""), std::string::npos) << campaigns->body;
  serve.Signal(SIGTERM);
  EXPECT_EQ(serve.WaitOrKill(10), 0) << serve.Stderr();
}

// A read-only tmpfs mounted in a private mount namespace (unshare -m as root, unshare -rm as
// another user); where neither is allowed, an immutable file (chattr +i) takes its place so that
// the refusal is still exercised.
TEST(ReadOnlyDatabaseE2E, ServeOnAReadOnlyFileSystemSaysSo) {
  TempDir dir;
  const std::string db = dir.File("db");
  WriteFile(dir.File("spec.json"), kSpec);
  {
    gs::testing::Process submit(WithProgram({"submit", dir.File("spec.json"), "--db", db}), {},
                                dir.File("s.out"), dir.File("s.err"));
    ASSERT_EQ(submit.Wait(), 0) << submit.Stderr();
  }
  const std::string unshare = FirstExisting({"/usr/bin/unshare", "/bin/unshare"});
  const std::string mnt = dir.File("ro");
  fs::create_directory(mnt);
  const std::string script = "mount -t tmpfs tmpfs '" + mnt + "' || exit 97; cp '" + db + "' '" +
                             mnt + "/db' && mount -o remount,ro '" + mnt + "' || exit 97; exec '" +
                             GRAINSWEEP_BIN + "' serve --db '" + mnt + "/db' --data '" +
                             dir.File("data") + "' --port " + std::to_string(FreePort());
  Outcome o;
  if (!unshare.empty()) {
    gs::testing::Process p({unshare, geteuid() == 0 ? "-m" : "-rm", "/bin/sh", "-c", script}, {},
                           dir.File("u.out"), dir.File("u.err"));
    o.status = p.WaitOrKill(20);
    o.err = p.Stderr();
  }
  if (o.err.find("grainsweep serve:") != std::string::npos) {
    EXPECT_EQ(o.status, 1) << o.err;
    EXPECT_NE(o.err.find("cannot open database " + mnt +
                         "/db for writing: read-only file system (" + mnt + ")"),
              std::string::npos)
        << o.err;
    return;
  }
  // No mount namespace here (the script exits 97, or unshare refuses): an immutable file.
  std::printf("no read-only mount possible (%d: %s); using chattr +i\n", o.status, o.err.c_str());
  const std::string chattr = FirstExisting({"/usr/bin/chattr", "/bin/chattr"});
  ASSERT_FALSE(chattr.empty()) << "neither a read-only mount nor chattr: " << o.err;
  gs::testing::Process lock({chattr, "+i", db}, {}, dir.File("c.out"), dir.File("c.err"));
  ASSERT_EQ(lock.Wait(), 0) << "neither a read-only mount nor chattr +i: " << lock.Stderr();
  gs::testing::Process serve(
      WithProgram({"serve", "--db", db, "--port", std::to_string(FreePort())}), {},
      dir.File("i.out"), dir.File("i.err"));
  const int status = serve.WaitOrKill(20);
  gs::testing::Process unlock({chattr, "-i", db}, {}, dir.File("c.out"), dir.File("c.err"));
  unlock.Wait();
  EXPECT_EQ(status, 1) << serve.Stderr();
  EXPECT_NE(serve.Stderr().find("cannot open database " + db + " for writing"), std::string::npos)
      << serve.Stderr();
}

// ---- token files, bodies announced on GETs, connections per client address ----------------

TEST(HostileServeE2E, ServeAndWorkerRefuseATokenFileNoRequestCouldCarryWithExit2SayingWhy) {
  TempDir dir;
  const std::string token = dir.File("token");
  const std::vector<std::pair<std::string, std::string>> files = {
      {"tok\nen\n", "holds more than one line (a newline at byte 3 of the token)"},
      {std::string(133 * 1000, 'a') + "\n", "is longer than 16384 bytes"},
      {std::string(5000, 'a') + "\n", "holds 5000 bytes; a token has at most 4096"},
      {"tok\x01"
       "en\n",
       "holds a control byte (0x01) at byte 3"},
      {" \n", "is empty"}};
  for (const auto& [text, why] : files) {
    WriteFile(token, text);
    const std::vector<std::vector<std::string>> commands = {
        {"serve", "--db", dir.File("db"), "--data", dir.File("data"), "--port",
         std::to_string(FreePort()), "--token-file", token},
        {"worker", "--server", "http://127.0.0.1:1", "--data", dir.File("data"), "--token-file",
         token}};
    for (const auto& command : commands) {
      gs::testing::Process p(WithProgram(command), {}, dir.File("bad.out"), dir.File("bad.err"));
      EXPECT_EQ(p.WaitOrKill(20), 2) << command[0] << ": " << p.Stderr();
      EXPECT_NE(p.Stderr().find("grainsweep " + command[0] + ": token file " + token + " " + why),
                std::string::npos)
          << command[0] << ": " << p.Stderr();
      fs::remove(dir.File("bad.err"));
    }
  }
  EXPECT_FALSE(fs::exists(dir.File("db"))) << "refused before the database is opened";
}

// A GET never carries a body, so one that announces a Content-Length is refused on its headers
// and reserves nothing of the budget of bodies held at once (64 MiB, 64 of the 1 MiB most a
// body may have); a POST without the token is 401, also before its body.
TEST(HostileServeE2E, SlowGetsAndTokenlessPostsAnnouncingBodiesLeaveTokenBearingPostsAnswered) {
  TempDir dir;
  WriteFile(dir.File("token"), "tok\n");
  Serve serve(dir, dir.File("token"));
  ASSERT_GT(serve.pid(), 0);
  const std::string announce = "Content-Length: 1048576\r\n\r\n";
  std::vector<RawSocket> gets, posts;
  for (int k = 0; k < 64; ++k) {
    gets.emplace_back(serve.port());
    ASSERT_TRUE(gets.back().Send("GET /api/campaigns HTTP/1.1\r\nHost: t\r\n" + announce));
    posts.emplace_back(serve.port());
    ASSERT_TRUE(posts.back().Send("POST /api/campaigns HTTP/1.1\r\nHost: t\r\n" + announce));
  }
  // Every one of them is still open (or answered) while the token-bearing client posts.
  api::ApiClient client(serve.Url(), "tok");
  auto submitted = client.Post("/api/campaigns", kSpec);
  ASSERT_TRUE(submitted.ok()) << submitted.status().ToString();
  EXPECT_EQ(submitted->status, 201) << submitted->body;
  const std::string id = submitted->json.value("id", json(0)).dump();
  auto cancelled = client.Post("/api/campaigns/" + id + "/cancel", "");
  ASSERT_TRUE(cancelled.ok()) << cancelled.status().ToString();
  EXPECT_EQ(cancelled->status, 200) << cancelled->body;
  const auto until = Clock::now() + std::chrono::seconds(5);
  auto left = [&] {
    return std::max(0.0, std::chrono::duration<double>(until - Clock::now()).count());
  };
  for (int k = 0; k < 64; ++k) {
    const std::string get = gets[k].ReadReply(left());
    EXPECT_EQ(StatusOf(get), 400) << get;
    EXPECT_NE(get.find("takes no body"), std::string::npos) << get;
    const std::string post = posts[k].ReadReply(left());
    EXPECT_EQ(StatusOf(post), 401) << post;
  }
}

// The cap per client address (--max-connections-per-client, 256 by default): one host that
// opens thousands of connections and sends nothing holds 256 of the server's slots, and the
// server closes the rest at once, so that another client is accepted and answered at once.
// Without it, 4096 of them fill the server and the rest wait in the kernel's backlog, ahead of
// the other client (4300 delayed a GET 9.3 s).
TEST(HostileServeE2E, FiveThousandIdleConnectionsFromOneAddressLeaveGetsFromAnotherUnder100ms) {
  gs::testing::RaiseOpenFileLimit();
  TempDir dir;
  WriteFile(dir.File("token"), "tok\n");
  Serve serve(dir, dir.File("token"));
  ASSERT_GT(serve.pid(), 0);
  std::vector<RawSocket> crowd;
  crowd.reserve(5000);
  const auto t0 = Clock::now();
  for (int k = 0; k < 5000; ++k) {
    crowd.emplace_back(serve.port(), "127.0.0.2");
    ASSERT_TRUE(crowd.back().ok()) << "connection " << k << " from 127.0.0.2";
  }
  const double connect_s = SecondsSince(t0);
  std::vector<double> ms;
  for (int k = 0; k < 20; ++k) {
    RawSocket s(serve.port());
    const auto start = Clock::now();
    ASSERT_TRUE(s.Send("GET /api/campaigns HTTP/1.1\r\nHost: t\r\n\r\n"));
    const std::string reply = s.ReadReply(2);
    ms.push_back(SecondsSince(start) * 1000);
    EXPECT_EQ(StatusOf(reply), 200) << "GET " << k << ": " << reply;
  }
  int closed = 0;
  for (RawSocket& c : crowd) closed += c.Readable(0) ? 1 : 0;
  const std::vector<double> each = ms;
  std::sort(ms.begin(), ms.end());
  const double median = (ms[9] + ms[10]) / 2;
  std::printf(
      "5000 idle connections from 127.0.0.2 (in %.2f s; %d closed by the server): "
      "20 GETs from 127.0.0.1, median %.2f ms, max %.2f ms\n",
      connect_s, closed, median, ms.back());
  for (std::size_t k = 0; k < each.size(); ++k) {
    EXPECT_LT(each[k], 100.0) << "GET " << k;
  }
  EXPECT_GE(closed, 5000 - 256) << "the server holds at most 256 of them";
}

}  // namespace
}  // namespace gs::e2e
