// Load of the worker routes (not a test): prints one line per figure.
//
//   worker_load_bench [--workers W] [--seconds S] [--beat S] [--pollers P] [--dir DIR]
//
// A `serve`-like daemon in this process (store, API server with the worker routes, no worker
// threads) holds a campaign of W shear jobs. W simulated worker processes claim one job each,
// then heartbeat it every --beat seconds (default 2, as `grainsweep worker` does) for S
// seconds, each with a new progress value, through client threads that share keep-alive
// connections; P clients poll the campaign's status meanwhile. Reported: p50/p99/max of a
// heartbeat and of a status request (targets: 50 ms and 20 ms), and lost updates: jobs whose
// stored progress is not the last one their worker sent (target 0).
#include <httplib.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "api/server.h"
#include "graph/graph.h"
#include "pool/remote.h"
#include "spec/spec.h"
#include "store/store.h"

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
using nlohmann::json;

double Ms(Clock::time_point t0) {
  return 1e3 * std::chrono::duration<double>(Clock::now() - t0).count();
}

struct Stats {
  std::vector<double> ms;
  long errors = 0;
  void Add(const Stats& o) {
    ms.insert(ms.end(), o.ms.begin(), o.ms.end());
    errors += o.errors;
  }
  double At(double q) {
    if (ms.empty()) return 0;
    std::sort(ms.begin(), ms.end());
    return ms[std::min(ms.size() - 1,
                       static_cast<std::size_t>(q * static_cast<double>(ms.size())))];
  }
};

std::string Spec(int jobs) {
  // One pressure, `jobs` amplitudes: the shear jobs need the one preparation done first.
  return R"({"name": "load", "grid": {"pressure_hat": [1e-3], "gamma0_eff": {"logspace": )"
         R"({"from": 1e-6, "to": 1, "num": )" +
         std::to_string(jobs) +
         R"(}}, "omega_hat_over_2pi": [1e-3], "mu": [1.0]}, "system": {"N": 64, "seeds": [1]},
            "protocol": {"cycles_discard": 1, "cycles_average": 1}})";
}

}  // namespace

int main(int argc, char** argv) {
  int workers = 1000, pollers = 20;
  double seconds = 20, beat = 2;
  std::string dir = "/tmp/gs-worker-load";
  for (int i = 1; i + 1 < argc; i += 2) {
    std::string a = argv[i];
    if (a == "--workers") workers = std::atoi(argv[i + 1]);
    if (a == "--seconds") seconds = std::atof(argv[i + 1]);
    if (a == "--beat") beat = std::atof(argv[i + 1]);
    if (a == "--pollers") pollers = std::atoi(argv[i + 1]);
    if (a == "--dir") dir = argv[i + 1];
  }
  fs::remove_all(dir);
  fs::create_directories(dir);
  auto opened = gs::store::Store::Open(dir + "/db");
  if (!opened.ok()) return 1;
  gs::store::Store& store = **opened;
  auto spec = gs::ParseSweepSpec(Spec(workers));
  if (!spec.ok() || !gs::graph::SubmitSpec(store, spec.value, 3).ok()) return 1;
  // The preparation done, so that every shear job is claimable.
  auto prep = store.ClaimNext("worker:bench:0:0", 60);
  if (!prep.ok() || !prep->has_value() ||
      !store.CompleteJob((*prep)->id, "worker:bench:0:0", "", {}).ok()) {
    return 1;
  }
  gs::pool::RemoteOptions ro;
  ro.data_dir = dir + "/data";
  gs::pool::RemoteWorkers remote(
      store, {}, ro, [] {}, [](const std::string&) {});
  gs::api::ApiOptions ao;
  ao.port = 0;
  ao.remote = &remote;
  gs::api::ApiServer server(store, nullptr, ao);
  if (!server.Start().ok()) return 1;
  const int port = server.port();

  // Each client thread plays workers/threads workers on one keep-alive connection.
  const int threads = std::min(workers, 50);
  std::vector<std::int64_t> job_of(static_cast<std::size_t>(workers), 0);
  std::vector<std::string> lease_of(static_cast<std::size_t>(workers));
  std::vector<double> last_sent(static_cast<std::size_t>(workers), -1);
  std::vector<Stats> beat_stats(static_cast<std::size_t>(threads));
  std::atomic<int> claim_errors{0};
  auto worker_id = [](int w) { return "slurm:" + std::to_string(1000 + w) + ":node:1:1"; };
  {
    std::vector<std::thread> claimers;
    for (int t = 0; t < threads; ++t) {
      claimers.emplace_back([&, t] {
        httplib::Client c("127.0.0.1", port);
        c.set_keep_alive(true);
        for (int w = t; w < workers; w += threads) {
          auto r = c.Post("/api/workers/claim", json{{"worker", worker_id(w)}}.dump(),
                          "application/json");
          json doc = r ? json::parse(r->body, nullptr, false) : json();
          if (!r || r->status != 200 || !doc.is_object() || !doc["job"].is_object()) {
            ++claim_errors;
            continue;
          }
          job_of[static_cast<std::size_t>(w)] = doc["job"]["id"].get<std::int64_t>();
          lease_of[static_cast<std::size_t>(w)] = doc["job"]["lease"].get<std::string>();
        }
      });
    }
    for (auto& t : claimers) t.join();
  }

  std::atomic<bool> stop{false};
  std::vector<std::thread> clients;
  for (int t = 0; t < threads; ++t) {
    clients.emplace_back([&, t] {
      httplib::Client c("127.0.0.1", port);
      c.set_keep_alive(true);
      c.set_tcp_nodelay(true);
      Stats& st = beat_stats[static_cast<std::size_t>(t)];
      // This thread's workers beat in turn, each every `beat` seconds.
      std::vector<int> mine;
      for (int w = t; w < workers; w += threads) mine.push_back(w);
      const double gap = beat / static_cast<double>(std::max<std::size_t>(1, mine.size()));
      auto next = Clock::now();
      for (long k = 0; !stop.load(); ++k) {
        const int w = mine[static_cast<std::size_t>(k) % mine.size()];
        const std::int64_t job = job_of[static_cast<std::size_t>(w)];
        next += std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(gap));
        std::this_thread::sleep_until(next);
        if (job == 0) continue;
        const double progress = static_cast<double>(k % 1000) / 1000.0;
        json body = {{"worker", worker_id(w)},
                     {"jobs", json::array({{{"id", job},
                                            {"lease", lease_of[static_cast<std::size_t>(w)]},
                                            {"progress", progress},
                                            {"stage", "shear"},
                                            {"steps_per_s", 1000.0 + w}}})}};
        const auto t0 = Clock::now();
        auto r = c.Post("/api/workers/heartbeat", body.dump(), "application/json");
        st.ms.push_back(Ms(t0));
        json doc = r ? json::parse(r->body, nullptr, false) : json();
        if (!r || r->status != 200 || !doc.is_object() || !doc["lost"].empty()) {
          ++st.errors;
        } else {
          last_sent[static_cast<std::size_t>(w)] = progress;
        }
      }
    });
  }
  Stats status;
  std::mutex status_mu;
  std::vector<std::thread> polls;
  for (int p = 0; p < pollers; ++p) {
    polls.emplace_back([&] {
      httplib::Client c("127.0.0.1", port);
      c.set_keep_alive(true);
      c.set_tcp_nodelay(true);
      Stats mine;
      while (!stop.load()) {
        const auto t0 = Clock::now();
        auto r = c.Get("/api/campaigns/1");
        mine.ms.push_back(Ms(t0));
        if (!r || r->status != 200) ++mine.errors;
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
      }
      std::lock_guard<std::mutex> l(status_mu);
      status.Add(mine);
    });
  }
  std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
  stop = true;
  for (auto& t : clients) t.join();
  for (auto& t : polls) t.join();

  Stats beats;
  for (auto& s : beat_stats) beats.Add(s);
  int lost = 0;
  for (int w = 0; w < workers; ++w) {
    const std::int64_t job = job_of[static_cast<std::size_t>(w)];
    if (job == 0 || last_sent[static_cast<std::size_t>(w)] < 0) continue;
    auto j = store.GetJob(job);
    if (!j.ok() || j->progress != last_sent[static_cast<std::size_t>(w)] ||
        j->lease_owner !=
            gs::pool::LeaseOwner(worker_id(w), lease_of[static_cast<std::size_t>(w)])) {
      ++lost;
    }
  }
  server.Stop();
  const double rate = static_cast<double>(beats.ms.size()) / seconds;
  std::printf(
      "worker_heartbeats workers=%d beat_s=%.1f seconds=%.0f heartbeats=%zu (%.0f/s) errors=%ld "
      "claim_errors=%d p50_ms=%.2f p99_ms=%.2f max_ms=%.2f target_p99_ms=50 %s\n",
      workers, beat, seconds, beats.ms.size(), rate, beats.errors, claim_errors.load(),
      beats.At(0.5), beats.At(0.99), beats.At(1.0), beats.At(0.99) < 50 ? "ok" : "SLOW");
  std::printf(
      "status_under_worker_load pollers=%d requests=%zu errors=%ld p50_ms=%.2f p99_ms=%.2f "
      "max_ms=%.2f target_p99_ms=20 %s\n",
      pollers, status.ms.size(), status.errors, status.At(0.5), status.At(0.99), status.At(1.0),
      status.At(0.99) < 20 ? "ok" : "SLOW");
  std::printf("lost_updates %d of %d workers target=0 %s\n", lost, workers,
              lost == 0 ? "ok" : "LOST");
  return lost == 0 && beats.errors == 0 ? 0 : 1;
}
