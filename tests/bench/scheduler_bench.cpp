// Scheduler benchmark (not a test): prints one line per figure.
//
//   scheduler_bench [--seconds S] [--pollers P] [--dir DIR]
//
// 1. expand_store: parse, expand and store a 100 000-job spec (target < 2 s).
// 2. cpu: two workers run CPU-bound jobs (a spinning fake runner) from that database for S
//    seconds; the process CPU not spent in the workers is the scheduler's (target < 1 %).
// 3. status_latency: P clients poll GET /api/campaigns/{id} (and the job list) for S seconds
//    while the workers write; p50/p99 of the request latency (target p99 < 20 ms), for the
//    100 000-job campaign and for a 1 000-job one.
#include <httplib.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "api/server.h"
#include "common/fake_runner.h"
#include "graph/graph.h"
#include "pool/job_runner.h"
#include "pool/pool.h"
#include "spec/spec.h"
#include "store/store.h"

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double Since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

std::string BigSpec(const std::string& name, int amplitudes, int omegas, int mus) {
  // 10 pressures x amplitudes x omegas x mus shear jobs, 10 preparations.
  std::string s = R"({"name": ")" + name + R"(", "grid": {"pressure_hat": {"logspace": )" +
                  R"({"from": 1e-4, "to": 1e-2, "num": 10}}, "gamma0_eff": {"logspace": )" +
                  R"({"from": 1e-6, "to": 1, "num": )" + std::to_string(amplitudes) +
                  R"(}}, "omega_hat_over_2pi": {"logspace": {"from": 1e-4, "to": 1e-2, "num": )" +
                  std::to_string(omegas) + R"(}}, "mu": {"linspace": {"from": 0.1, "to": 1.0, )" +
                  R"("num": )" + std::to_string(mus) +
                  R"(}}}, "system": {"N": 512, "seeds": [1]}, "protocol": {"cycles_discard": 2, )" +
                  R"("cycles_average": 3}})";
  return s;
}

gs::pool::JobRunner SpinRunner(double seconds) {
  auto spin = [seconds](const gs::RunControl& control) {
    auto until = Clock::now() + std::chrono::duration<double>(seconds);
    volatile double x = 0;
    while (Clock::now() < until) {
      for (int i = 0; i < 1000; ++i) x = x + std::sqrt(x + 1.0);
      if (control.cancel && control.cancel->load()) return false;
    }
    return true;
  };
  gs::pool::JobRunner r;
  r.prepare = [spin](const dem::JobParams&, const gs::JobPaths&, const gs::CheckpointPolicy&,
                     const gs::RunControl& c) -> base::Result<gs::JobOutput> {
    if (!spin(c)) return base::Status::Aborted("stopped");
    return gs::JobOutput{};
  };
  r.shear = [spin](const dem::JobParams& job, const gs::JobPaths&, const gs::CheckpointPolicy&,
                   const gs::RunControl& c) -> base::Result<gs::JobOutput> {
    if (!spin(c)) return base::Status::Aborted("stopped");
    return gs::JobOutput{gs::pool::FakeResult(job), {}};
  };
  return r;
}

struct Latency {
  double p50 = 0, p99 = 0, max = 0;
  long requests = 0, errors = 0;
};

Latency Poll(int port, const std::vector<std::string>& paths, int pollers, double seconds) {
  std::atomic<bool> stop{false};
  std::atomic<long> errors{0};
  std::mutex mu;
  std::vector<double> all;
  std::vector<std::thread> threads;
  for (int t = 0; t < pollers; ++t) {
    threads.emplace_back([&, t] {
      httplib::Client c("127.0.0.1", port);
      c.set_keep_alive(true);
      c.set_tcp_nodelay(true);
      std::vector<double> mine;
      for (std::size_t k = static_cast<std::size_t>(t); !stop.load(); ++k) {
        auto t0 = Clock::now();
        auto r = c.Get(paths[k % paths.size()].c_str());
        mine.push_back(1e3 * Since(t0));
        if (!r || r->status != 200) ++errors;
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
      }
      std::lock_guard<std::mutex> l(mu);
      all.insert(all.end(), mine.begin(), mine.end());
    });
  }
  std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
  stop = true;
  for (auto& t : threads) t.join();
  Latency out;
  std::sort(all.begin(), all.end());
  out.requests = static_cast<long>(all.size());
  out.errors = errors.load();
  if (!all.empty()) {
    out.p50 = all[all.size() / 2];
    out.p99 = all[all.size() * 99 / 100];
    out.max = all.back();
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  double seconds = 10;
  int pollers = 20;
  std::string dir = (fs::temp_directory_path() / ("gs-bench-" + std::to_string(getpid()))).string();
  for (int i = 1; i + 1 < argc; i += 2) {
    std::string a = argv[i];
    if (a == "--seconds") seconds = std::atof(argv[i + 1]);
    if (a == "--pollers") pollers = std::atoi(argv[i + 1]);
    if (a == "--dir") dir = argv[i + 1];
  }
  fs::create_directories(dir);
  const std::string db = (fs::path(dir) / "bench.db").string();
  fs::remove(db);
  fs::remove(db + "-wal");
  fs::remove(db + "-shm");

  auto opened = gs::store::Store::Open(db);
  if (!opened.ok()) {
    std::fprintf(stderr, "open: %s\n", opened.status().ToString().c_str());
    return 1;
  }
  gs::store::Store& store = **opened;

  // 1. Expand and store 100 000 jobs: the parts one after the other on a scratch database,
  // then gs::graph::SubmitSpec (keys computed while earlier jobs are written), as `submit` does.
  const std::string text = BigSpec("bench-100k", 100, 10, 10);
  {
    auto scratch = gs::store::Store::Open((fs::path(dir) / "split.db").string());
    if (!scratch.ok()) return 1;
    auto t0 = Clock::now();
    auto spec = gs::ParseSweepSpec(text);
    const double t_parse = Since(t0);
    auto t1 = Clock::now();
    std::vector<gs::store::NewJob> jobs = gs::graph::JobsOfSpec(spec.value);
    const double t_expand = Since(t1);
    auto t2 = Clock::now();
    auto r = (*scratch)->SubmitCampaign(spec.value.name, gs::graph::CanonicalSpec(spec.value),
                                        spec.value.source.dump(2), jobs, 3);
    const double t_store = Since(t2);
    if (!r.ok()) return 1;
    std::printf("expand_store_parts jobs=%lld parse_s=%.3f expand_key_s=%.3f store_s=%.3f\n",
                static_cast<long long>(r->jobs_total), t_parse, t_expand, t_store);
  }
  auto t0 = Clock::now();
  auto spec = gs::ParseSweepSpec(text);
  if (!spec.ok()) {
    std::fprintf(stderr, "spec: %s\n", gs::FormatProblems(spec.problems).c_str());
    return 1;
  }
  auto submitted = gs::graph::SubmitSpec(store, spec.value);
  const double t_total = Since(t0);
  if (!submitted.ok()) {
    std::fprintf(stderr, "submit: %s\n", submitted.status().ToString().c_str());
    return 1;
  }
  std::printf("expand_store jobs=%lld total_s=%.3f target_s=2 %s\n",
              static_cast<long long>(submitted->jobs_total), t_total, t_total < 2 ? "ok" : "SLOW");
  const std::int64_t big = submitted->campaign_id;

  // A second, 1 000-job campaign for the latency of an everyday status poll.
  auto small_spec = gs::ParseSweepSpec(BigSpec("bench-1k", 10, 10, 1));
  auto small = gs::graph::SubmitSpec(store, small_spec.value);
  if (!small.ok()) return 1;

  // 2. Scheduler CPU against the workers' CPU.
  gs::pool::PoolOptions po;
  po.workers = 2;
  po.data_dir = (fs::path(dir) / "data").string();
  po.log = [](const std::string&) {};
  gs::pool::WorkerPool pool(store, SpinRunner(0.5), po);
  if (!pool.Start().ok()) return 1;
  const gs::pool::PoolMetrics m0 = pool.Metrics();
  std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
  const gs::pool::PoolMetrics m1 = pool.Metrics();
  const double worker = m1.worker_cpu_s - m0.worker_cpu_s;
  const double sched = m1.scheduler_cpu_s - m0.scheduler_cpu_s;
  std::printf(
      "cpu idle_api seconds=%.0f worker_cpu_s=%.3f scheduler_cpu_s=%.4f ratio_pct=%.3f "
      "jobs_done=%lld target_pct=1 %s\n",
      seconds, worker, sched, 100 * sched / std::max(worker, 1e-9),
      static_cast<long long>(m1.jobs_done), 100 * sched / worker < 1 ? "ok" : "HIGH");

  // 3. Status latency under load, with the workers still writing.
  gs::api::ApiOptions ao;
  ao.port = 0;
  gs::api::ApiServer server(store, &pool, ao);
  if (!server.Start().ok()) return 1;
  for (auto [name, id] : {std::pair<const char*, std::int64_t>{"1k", small->campaign_id},
                          std::pair<const char*, std::int64_t>{"100k", big}}) {
    const std::string c = "/api/campaigns/" + std::to_string(id);
    const gs::pool::PoolMetrics a = pool.Metrics();
    Latency l = Poll(server.port(), {c, c + "/jobs?state=running&limit=20", c}, pollers, seconds);
    const gs::pool::PoolMetrics b = pool.Metrics();
    const double w = b.worker_cpu_s - a.worker_cpu_s, s = b.scheduler_cpu_s - a.scheduler_cpu_s;
    std::printf(
        "status_latency campaign=%s pollers=%d requests=%ld errors=%ld p50_ms=%.2f "
        "p99_ms=%.2f max_ms=%.2f target_p99_ms=20 %s (scheduler+http cpu %.1f%% of "
        "workers')\n",
        name, pollers, l.requests, l.errors, l.p50, l.p99, l.max, l.p99 < 20 ? "ok" : "SLOW",
        100 * s / std::max(w, 1e-9));
  }
  server.Stop();
  pool.Shutdown();
  std::error_code ec;
  fs::remove_all(dir, ec);
  return 0;
}
