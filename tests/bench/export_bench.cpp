// Exports under load (not a test): prints one line per figure.
//
//   export_bench [--jobs J] [--exports E] [--bin GRAINSWEEP] [--dir DIR] [--keep]
//
// Stores a campaign of J shear jobs (default 100 000), every one done with a result of every
// quantity the engine writes, straight through the store API (with --keep, a DIR/db made by an
// earlier run is used as it is). Starts a real `grainsweep serve --workers 0` on loopback and
// waits for the campaign's fit (computed once, at start-up), then measures its memory (VmRSS of
// /proc/PID/status, sampled every 20 ms, and VmHWM, the peak) before and while E clients (default
// 8, half JSON, half CSV) export the campaign at once through GET
// /api/campaigns/ID/results?format=...: each reads its reply to the end and discards it; one
// refused with 503 (past serve's cap on exports at once) waits its Retry-After and asks again,
// until it has its export. Meanwhile GET /api/health is timed every 50 ms (p50/p99/max), and writes
// (cancel and resume of another campaign) are timed. Targets: the rise of VmRSS < 256 MB, health <
// 100 ms.
// Then the clients without the token, against the same serve (which has one): 5000 idle
// connections from 127.0.0.2 while 200 GETs come from 127.0.0.1 (p50/p99/max; target < 100 ms),
// and 64 slow GETs announcing a 1 MiB body with 64 tokenless POSTs announcing one, held open while
// 100 token-bearing cancels and resumes are sent (target: no 503).
#include <httplib.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "common/process.h"
#include "common/raw_http.h"
#include "graph/graph.h"
#include "pool/pool.h"
#include "service/export.h"
#include "spec/spec.h"
#include "store/store.h"

#ifndef GRAINSWEEP_BIN
#error "GRAINSWEEP_BIN must name the grainsweep binary"
#endif

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
using nlohmann::json;

double Ms(Clock::time_point t0) {
  return 1e3 * std::chrono::duration<double>(Clock::now() - t0).count();
}

double Quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(q * static_cast<double>(v.size())))];
}

// A /proc/PID/status field in MiB (0 if unknown).
double StatusMiB(int pid, const std::string& field) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  std::string key;
  while (in >> key) {
    if (key == field + ":") {
      double kb = 0;
      in >> kb;
      return kb / 1024;
    }
  }
  return 0;
}

// `jobs` shear jobs: 10 pressures (10 preparations) times jobs / 10 amplitudes.
std::string Spec(const std::string& name, int jobs) {
  return R"({"name": ")" + name +
         R"(", "grid": {"pressure_hat": {"logspace": {"from": 1e-4, "to": 1e-2, "num": 10}},
            "gamma0_eff": {"logspace": {"from": 1e-6, "to": 1, "num": )" +
         std::to_string(std::max(1, jobs / 10)) +
         R"(}}, "omega_hat_over_2pi": [1e-3], "mu": [1.0]}, "system": {"N": 64, "seeds": [1]},
            "protocol": {"cycles_discard": 1, "cycles_average": 1}})";
}

// A result with every quantity of README "Files" and its error, as the engine writes them.
std::string ResultOf(std::int64_t id) {
  json r = {
      {"cycles_discarded", 1},
      {"steady_state", {{"t_storage", 0.5 + 1e-6 * static_cast<double>(id)}, {"t_loss", 0.25}}}};
  double v = 0.1 + 1e-7 * static_cast<double>(id);
  for (const char* q : gs::service::kResultQuantities) {
    r[q] = v;
    r[std::string(q) + "_err"] = v / 97;
    v *= 1.0123456789;
  }
  return r.dump();
}

// The campaign of `jobs` shear jobs, all done: 0 when it cannot be made.
std::int64_t MakeCampaign(const std::string& db, int jobs) {
  auto opened = gs::store::Store::Open(db);
  if (!opened.ok()) return 0;
  gs::store::Store& store = **opened;
  // Set-up only: a commit per job without an fsync each (serve opens the file anew).
  if (!store.ExecForTest("PRAGMA synchronous = OFF").ok()) return 0;
  gs::SpecLimits limits;
  limits.max_jobs = 2 * jobs + 100;
  auto spec = gs::ParseSweepSpec(Spec("export-bench", jobs), limits);
  if (!spec.ok()) return 0;
  auto submitted = gs::graph::SubmitSpec(store, spec.value, 3);
  if (!submitted.ok()) return 0;
  const auto t0 = Clock::now();
  for (std::int64_t n = 0;; ++n) {
    auto job = store.ClaimNext("bench", 600);
    if (!job.ok()) return 0;
    if (!job->has_value()) break;
    const gs::store::Job& j = **job;
    const std::string result = j.kind == gs::store::JobKind::kShear ? ResultOf(j.id) : "";
    gs::store::ResultColumns columns;
    if (!result.empty()) {
      auto checked = gs::pool::CheckResult(json::parse(result));
      if (!checked.ok()) return 0;
      columns = *checked;
    }
    if (!store.CompleteJob(j.id, "bench", result, columns).ok()) return 0;
    if (n % 20000 == 0)
      std::fprintf(stderr, "  %lld jobs done (%.0f s)\n", (long long)n, Ms(t0) / 1e3);
  }
  return submitted->campaign_id;
}

struct ExportOutcome {
  int status = 0;
  long refused = 0;  // 503s before it was served
  double bytes = 0, seconds = 0;
};

}  // namespace

struct HostileFigures {
  int idle_closed = 0, idle_get_errors = 0;
  std::vector<double> idle_get_ms;
  int writes_503 = 0, writes_other_errors = 0;
  std::vector<double> write_ms;
};

HostileFigures HostileClients(int port, httplib::Client& writer, std::int64_t campaign) {
  using gs::testing::RawSocket;
  HostileFigures f;
  gs::testing::RaiseOpenFileLimit();
  {
    std::vector<RawSocket> crowd;
    crowd.reserve(5000);
    for (int k = 0; k < 5000; ++k) crowd.emplace_back(port, "127.0.0.2");
    httplib::Client c("127.0.0.1", port);
    c.set_read_timeout(10);
    for (int k = 0; k < 200; ++k) {
      const auto t0 = Clock::now();
      auto r = c.Get("/api/health");
      f.idle_get_ms.push_back(Ms(t0));
      f.idle_get_errors += !r || r->status != 200;
    }
    for (RawSocket& s : crowd) f.idle_closed += s.Readable(0) ? 1 : 0;
  }
  std::vector<RawSocket> slow;
  for (int k = 0; k < 64; ++k) {
    slow.emplace_back(port);
    (void)slow.back().Send(
        "GET /api/campaigns HTTP/1.1\r\nHost: t\r\nContent-Length: 1048576\r\n\r\nx");
    slow.emplace_back(port);
    (void)slow.back().Send(
        "POST /api/campaigns HTTP/1.1\r\nHost: t\r\nContent-Length: 1048576\r\n\r\n{");
  }
  for (int k = 0; k < 100; ++k) {
    const auto t0 = Clock::now();
    auto r =
        writer.Post("/api/campaigns/" + std::to_string(campaign) + (k % 2 ? "/resume" : "/cancel"),
                    "", "application/json");
    f.write_ms.push_back(Ms(t0));
    if (r && r->status == 503) {
      ++f.writes_503;
    } else if (!r || (r->status != 200 && r->status != 409)) {
      ++f.writes_other_errors;
    }
  }
  return f;
}

int main(int argc, char** argv) {
  int jobs = 100'000, exports = 8;
  std::string bin = GRAINSWEEP_BIN, dir = "/tmp/gs-export-bench";
  bool keep = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const char* next = i + 1 < argc ? argv[i + 1] : "";
    if (a == "--jobs") jobs = std::atoi(next), ++i;
    if (a == "--exports") exports = std::atoi(next), ++i;
    if (a == "--bin") bin = next, ++i;
    if (a == "--dir") dir = next, ++i;
    if (a == "--keep") keep = true;
  }
  const std::string db = dir + "/db";
  std::int64_t id = 1;
  if (!keep || !fs::exists(db)) {
    fs::remove_all(dir);
    fs::create_directories(dir);
    const auto t0 = Clock::now();
    id = MakeCampaign(db, jobs);
    if (id == 0) {
      std::fprintf(stderr, "export_bench: could not store the campaign\n");
      return 1;
    }
    std::printf("campaign: %d shear jobs done, stored in %.0f s (%.0f MB database)\n", jobs,
                Ms(t0) / 1e3, static_cast<double>(fs::file_size(db)) / 1e6);
  }

  const int port = gs::testing::FreePort();
  const std::string token = "export-bench-token";
  gs::testing::WriteFile(dir + "/token", token + "\n");
  gs::testing::Process serve({bin, "serve", "--db", db, "--data", dir + "/data", "--workers", "0",
                              "--port", std::to_string(port), "--token-file", dir + "/token"},
                             {}, dir + "/serve.out", dir + "/serve.err");
  httplib::Client health("127.0.0.1", port);
  health.set_read_timeout(60);
  const auto up_by = Clock::now() + std::chrono::seconds(30);
  while (Clock::now() < up_by) {
    auto r = health.Get("/api/health");
    if (r && r->status == 200) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  const int pid = serve.pid();
  // The campaign's fit is computed once its group is complete: waited for, so that what is
  // measured below is the exports' alone.
  const auto fit0 = Clock::now();
  bool fitted = false;
  while (!fitted && Clock::now() < fit0 + std::chrono::seconds(600)) {
    auto r = health.Get("/api/campaigns/" + std::to_string(id) + "/fits");
    const json fits = r && r->status == 200 ? json::parse(r->body, nullptr, false) : json();
    fitted = fits.is_array() && !fits.empty() &&
             std::all_of(fits.begin(), fits.end(), [](const json& f) {
               const std::string status = f.value("status", "");
               return status == "final" || status == "cannot_fit";
             });
    if (!fitted) std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  std::printf("serve up, the campaign's fit stored after %.1f s (VmHWM %.0f MB by then)\n",
              Ms(fit0) / 1e3, StatusMiB(pid, "VmHWM"));
  httplib::Client writer("127.0.0.1", port);
  writer.set_read_timeout(60);
  writer.set_bearer_token_auth(token);
  // Jobs of its own (another mu), pending: serve has no worker threads.
  std::string tiny_spec = Spec("export-bench-writes", 10);
  const std::string mu = "\"mu\": [1.0]";
  tiny_spec.replace(tiny_spec.find(mu), mu.size(), "\"mu\": [0.5]");
  auto tiny = writer.Post("/api/campaigns", tiny_spec, "application/json");
  const std::int64_t small =
      tiny ? json::parse(tiny->body, nullptr, false).value("id", std::int64_t{0}) : 0;
  for (int i = 0; i < 20; ++i) (void)health.Get("/api/health");
  const double rss_before = StatusMiB(pid, "VmRSS"), hwm_before = StatusMiB(pid, "VmHWM");

  std::atomic<bool> done{false};
  std::atomic<double> rss_max{rss_before};
  std::thread sampler([&] {
    while (!done.load()) {
      const double rss = StatusMiB(pid, "VmRSS");
      if (rss > rss_max.load()) rss_max = rss;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  });
  std::vector<double> health_ms;
  long health_errors = 0;
  std::thread poller([&] {
    while (!done.load()) {
      const auto t0 = Clock::now();
      auto r = health.Get("/api/health");
      if (r && r->status == 200) {
        health_ms.push_back(Ms(t0));
      } else {
        ++health_errors;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
  });

  const auto start = Clock::now();
  const auto deadline = start + std::chrono::seconds(600);
  std::vector<ExportOutcome> outcomes(static_cast<std::size_t>(exports));
  std::vector<std::thread> clients;
  for (int e = 0; e < exports; ++e) {
    clients.emplace_back([&, e] {
      ExportOutcome& out = outcomes[static_cast<std::size_t>(e)];
      const std::string path =
          "/api/campaigns/" + std::to_string(id) + "/results?format=" + (e % 2 ? "csv" : "json");
      httplib::Client c("127.0.0.1", port);
      c.set_read_timeout(300);
      while (Clock::now() < deadline) {
        const auto t0 = Clock::now();
        double bytes = 0;
        auto r = c.Get(path, [&](const char*, std::size_t n) {
          bytes += static_cast<double>(n);
          return true;
        });
        out.status = r ? r->status : -1;
        if (out.status != 503) {
          out.bytes = bytes;
          out.seconds = Ms(t0) / 1e3;
          return;
        }
        ++out.refused;
        std::this_thread::sleep_for(std::chrono::seconds(1));  // its Retry-After
      }
    });
  }
  // Writes while the exports run (the store's writer is not theirs): a cancel and a resume of
  // a small campaign submitted before.
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  std::vector<double> write_ms;
  int write_errors = 0;
  for (const char* action : {"cancel", "resume", "cancel", "resume"}) {
    const auto w0 = Clock::now();
    auto r = writer.Post("/api/campaigns/" + std::to_string(small) + "/" + action, "",
                         "application/json");
    write_ms.push_back(Ms(w0));
    write_errors += !r || r->status != 200;
  }
  for (auto& t : clients) t.join();
  const double wall = Ms(start) / 1e3;
  done = true;
  sampler.join();
  poller.join();
  const double hwm_after = StatusMiB(pid, "VmHWM");
  const HostileFigures hostile = HostileClients(port, writer, small);
  serve.Signal(SIGTERM);
  const int serve_exit = serve.WaitOrKill(60);

  long refused = 0, ok = 0;
  double bytes = 0;
  for (const ExportOutcome& o : outcomes) {
    refused += o.refused;
    ok += o.status == 200;
    bytes += o.bytes;
  }
  std::printf(
      "exports: %d at once (half json, half csv), %ld answered 200, %ld refused 503 "
      "past the cap first, %.0f MB sent in %.1f s\n",
      exports, ok, refused, bytes / 1e6, wall);
  for (const ExportOutcome& o : outcomes) {
    std::printf("  export: %d after %ld 503s, %.1f MB in %.1f s\n", o.status, o.refused,
                o.bytes / 1e6, o.seconds);
  }
  std::printf(
      "serve VmRSS: %.0f MB before, %.0f MB at most during (rise %.0f MB; target < 256); "
      "VmHWM %.0f -> %.0f MB\n",
      rss_before, rss_max.load(), rss_max.load() - rss_before, hwm_before, hwm_after);
  std::printf(
      "health: %zu requests, p50 %.1f ms, p99 %.1f ms, max %.1f ms (target < 100), %ld "
      "errors\n",
      health_ms.size(), Quantile(health_ms, 0.5), Quantile(health_ms, 0.99),
      Quantile(health_ms, 1.0), health_errors);
  std::printf(
      "writes during the exports (cancel, resume of another campaign): max %.1f ms, %d "
      "errors\n",
      Quantile(write_ms, 1.0), write_errors);
  std::printf(
      "5000 idle connections from 127.0.0.2 (%d closed by the server at once): 200 GETs from "
      "127.0.0.1, p50 %.2f ms, p99 %.2f ms, max %.2f ms (target < 100), %d errors\n",
      hostile.idle_closed, Quantile(hostile.idle_get_ms, 0.5), Quantile(hostile.idle_get_ms, 0.99),
      Quantile(hostile.idle_get_ms, 1.0), hostile.idle_get_errors);
  std::printf(
      "64 slow GETs and 64 tokenless POSTs announcing 1 MiB bodies, held open: 100 token-bearing "
      "cancels/resumes, %d answered 503 (target 0), %d other errors, max %.1f ms\n",
      hostile.writes_503, hostile.writes_other_errors, Quantile(hostile.write_ms, 1.0));
  std::printf("serve exited %d\n", serve_exit);
  return ok == exports ? 0 : 1;
}
