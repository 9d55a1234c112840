// The whole worker cycle against a real `grainsweep-fake serve` (not a test): prints one line
// per figure.
//
//   pilot_load_bench [--workers W] [--jobs J] [--seconds S] [--job-seconds T] [--beat B]
//                    [--threads N] [--restart-signal SIG] [--pilots P] [--pilot-jobs J3]
//                    [--dir DIR]
//
// Phase 1: serve on 127.0.0.1 (--workers 0, a token file, a temp data dir) holds a campaign of
// J fake shear jobs (and their one preparation). W simulated workers, each with two connections
// of its own (api::WorkerClient, as `grainsweep worker` has one for calls and one for beats),
// claim a job, heartbeat it with its lease every B seconds for T seconds, write the files the
// fake runner writes (pool::RunStoredJob with the fake runner: real sizes, digests, manifest)
// and finish it. N threads (default 64) drive the W workers' steps from one queue of due
// times, so that the machine is not drowned in threads.
// Phase 2: after S seconds serve is killed (SIGKILL unless --restart-signal 15) and started
// again on the same db and port; the workers retry as `grainsweep worker` does (0.5 s doubling
// to 10 s). Reported: the time from the kill until p99 of claims and finishes over a 1 s window
// is under 50 ms. Then the workers drain the queue.
// Phase 3 (--pilots P > 0): a fresh serve with J3 jobs (default 10000), P pilots looping
// claim/finish (no run time) until every job is done; the wall time.
// After each serve: the store read back: every job done, each finished once (lost updates:
// a beat answered "lost", a finish refused with 409, a second finish of a job).
#include <signal.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <queue>
#include <string>
#include <thread>
#include <vector>

#include "api/client.h"
#include "api/worker_client.h"
#include "base/thread_annotations.h"
#include "common/fake_runner.h"
#include "common/process.h"
#include "pool/job_runner.h"
#include "pool/remote.h"
#include "store/store.h"

#ifndef GRAINSWEEP_FAKE_BIN
#error "GRAINSWEEP_FAKE_BIN must name the grainsweep-fake binary"
#endif

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
using nlohmann::json;

constexpr const char* kToken = "load-bench-token-0123456789";

struct Options {
  int workers = 1000;
  int jobs = 5000;
  double seconds = 20;
  double job_seconds = 4;
  double beat = 2;
  int threads = 64;
  int restart_signal = SIGKILL;
  int pilots = 0;
  int pilot_jobs = 10000;
  double drain_seconds = 300;
  std::string dir = "/tmp/gs-pilot-load";
};

Options ParseOptions(int argc, char** argv) {
  Options o;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    const char* v = argv[i + 1];
    if (a == "--workers") o.workers = std::atoi(v);
    if (a == "--jobs") o.jobs = std::atoi(v);
    if (a == "--seconds") o.seconds = std::atof(v);
    if (a == "--job-seconds") o.job_seconds = std::atof(v);
    if (a == "--beat") o.beat = std::atof(v);
    if (a == "--threads") o.threads = std::atoi(v);
    if (a == "--restart-signal") o.restart_signal = std::atoi(v);
    if (a == "--pilots") o.pilots = std::atoi(v);
    if (a == "--pilot-jobs") o.pilot_jobs = std::atoi(v);
    if (a == "--drain-seconds") o.drain_seconds = std::atof(v);
    if (a == "--dir") o.dir = v;
  }
  return o;
}

double SecondsSince(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

Clock::time_point After(Clock::time_point t, double seconds) {
  return t + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
}

std::string Spec(int jobs) {
  // One pressure, `jobs` amplitudes: the shear jobs wait for the one preparation.
  return R"({"name": "pilot-load", "grid": {"pressure_hat": [1e-3], "gamma0_eff": {"logspace": )"
         R"({"from": 1e-6, "to": 1, "num": )" +
         std::to_string(jobs) +
         R"(}}, "omega_hat_over_2pi": [1e-3], "mu": [1.0]}, "system": {"N": 64, "seeds": [1]},
            "protocol": {"cycles_discard": 1, "cycles_average": 1}})";
}

// One request: when it started (seconds since the bench's start), how long it took, whether
// the daemon answered it.
struct Sample {
  double at = 0;
  double ms = 0;
  bool ok = false;
  // Started at or after `from` and answered before `to`: a request cut by the kill belongs to
  // the restart, not to the phase before it.
  bool Within(double from, double to) const { return at >= from && at + ms / 1e3 < to; }
};

double Quantile(std::vector<double> ms, double q) {
  if (ms.empty()) return 0;
  std::sort(ms.begin(), ms.end());
  return ms[std::min(ms.size() - 1, static_cast<std::size_t>(q * static_cast<double>(ms.size())))];
}

enum class Op { kClaim, kBeat, kFinish };

// Every request's sample, and every job's finishes, from all driver threads.
class Record {
 public:
  explicit Record(Clock::time_point t0) : t0_(t0) {}
  void Add(Op op, Clock::time_point start, const base::Status& status) {
    const bool ok = status.ok();
    if (!ok && said_.fetch_add(1) < 10) {
      std::fprintf(stderr, "t=%.2f %s: %s\n", Now(),
                   op == Op::kClaim  ? "claim"
                   : op == Op::kBeat ? "heartbeat"
                                     : "finish",
                   status.message().c_str());
    }
    Sample s{std::chrono::duration<double>(start - t0_).count(),
             1e3 * std::chrono::duration<double>(Clock::now() - start).count(), ok};
    base::MutexLock lock(mu_);
    samples_[static_cast<int>(op)].push_back(s);
  }
  void Finished(std::int64_t job) {
    base::MutexLock lock(mu_);
    ++finishes_[job];
    ++done_;
  }
  void Lost() { lost_.fetch_add(1); }
  void Refused() { refused_.fetch_add(1); }
  void ReplyLost() { replies_lost_.fetch_add(1); }
  long replies_lost() const { return replies_lost_.load(); }
  long done() {
    base::MutexLock lock(mu_);
    return done_;
  }
  std::vector<Sample> Of(Op op) {
    base::MutexLock lock(mu_);
    return samples_[static_cast<int>(op)];
  }
  // Jobs the bench saw finished more than once.
  long Twice() {
    base::MutexLock lock(mu_);
    long n = 0;
    for (const auto& [job, count] : finishes_) n += count > 1 ? 1 : 0;
    return n;
  }
  long lost() const { return lost_.load(); }
  long refused() const { return refused_.load(); }
  double Now() const { return SecondsSince(t0_); }

 private:
  Clock::time_point t0_;
  base::Mutex mu_;
  std::vector<Sample> samples_[3] GS_GUARDED_BY(mu_);
  std::map<std::int64_t, int> finishes_ GS_GUARDED_BY(mu_);
  long done_ GS_GUARDED_BY(mu_) = 0;
  std::atomic<long> lost_{0}, refused_{0}, replies_lost_{0}, said_{0};
};

bool Retryable(const base::Status& s) {
  return s.code() == base::StatusCode::kIOError ||
         s.code() == base::StatusCode::kFailedPrecondition;
}

struct Cycle {
  std::string url, data;
  double job_seconds = 0, beat = 2;
  long jobs_total = 0;  // prep + shear: all done, the workers stop
};

// One simulated `grainsweep worker`: a state machine whose Step() makes one request and says
// when it wants the next.
class SimWorker {
 public:
  SimWorker(const Cycle& cycle, Record& record, const std::string& id)
      : cycle_(cycle),
        record_(record),
        calls_(cycle.url, kToken, id),
        beats_(cycle.url, kToken, id),
        runner_(gs::pool::FakeRunner({std::chrono::milliseconds(0), 1})) {}

  // The time of the next step; nullopt when every job is done.
  std::optional<Clock::time_point> Step() {
    if (record_.done() >= cycle_.jobs_total) return std::nullopt;
    if (!job_) return Claim();
    if (Clock::now() < job_ends_) return Beat();
    return Finish();
  }

 private:
  Clock::time_point RetryLater() {
    const auto at = After(Clock::now(), backoff_);
    backoff_ = std::min(10.0, backoff_ * 2);
    return at;
  }

  Clock::time_point Claim() {
    const auto t0 = Clock::now();
    auto claimed = calls_.Claim(std::nullopt);
    record_.Add(Op::kClaim, t0, claimed.status());
    if (!claimed.ok()) {
      if (!Retryable(claimed.status())) record_.Refused();
      return RetryLater();
    }
    backoff_ = 0.5;
    if (!claimed->has_value()) return After(Clock::now(), 1.0);
    job_ = **claimed;
    job_ends_ = After(Clock::now(), cycle_.job_seconds);
    return Clock::now();
  }

  Clock::time_point Beat() {
    gs::store::Heartbeat b;
    b.job_id = job_->id;
    b.progress = 1 - std::chrono::duration<double>(job_ends_ - Clock::now()).count() /
                         std::max(1e-9, cycle_.job_seconds);
    b.stage = job_->kind == "prep" ? "compression" : "shear";
    b.steps_per_s = 1000;
    const auto t0 = Clock::now();
    auto renewal = beats_.Beat({{b, job_->lease}});
    record_.Add(Op::kBeat, t0, renewal.status());
    if (renewal.ok() &&
        std::find(renewal->lost.begin(), renewal->lost.end(), job_->id) != renewal->lost.end()) {
      record_.Lost();
      job_.reset();
      return Clock::now();
    }
    // One try per beat, as the worker does: the next beat tries again.
    return std::min(After(Clock::now(), cycle_.beat), job_ends_);
  }

  Clock::time_point Finish() {
    if (!report_) report_ = Run();
    const auto t0 = Clock::now();
    auto recorded = calls_.Finish(*job_, *report_);
    record_.Add(Op::kFinish, t0, recorded.status());
    if (!recorded.ok() && Retryable(recorded.status())) {
      finish_retried_ = true;
      return RetryLater();
    }
    backoff_ = 0.5;
    const bool refused_as_not_held =
        !recorded.ok() && recorded.status().code() == base::StatusCode::kNotFound;
    if (recorded.ok() && *recorded == "done") {
      record_.Finished(job_->id);
    } else if (refused_as_not_held && finish_retried_ && StoredAsDone()) {
      // The daemon recorded the finish and died before it answered: the retry is refused
      // because the job is done already. A reply lost, not an update.
      record_.ReplyLost();
      record_.Finished(job_->id);
    } else if (refused_as_not_held) {
      record_.Lost();
    } else {
      record_.Refused();
    }
    job_.reset();
    report_.reset();
    finish_retried_ = false;
    return Clock::now();
  }

  bool StoredAsDone() {
    gs::api::ApiClient client(cycle_.url, kToken);
    auto r = client.Get("/api/jobs/" + std::to_string(job_->id));
    return r.ok() && r->status == 200 && r->json.is_object() &&
           r->json.value("state", "") == "done";
  }

  // The job's files written by the fake runner, as `grainsweep worker` runs it, and the report
  // of them with paths relative to the data directory.
  gs::pool::RemoteReport Run() {
    const gs::JobPaths paths = gs::pool::PathsOf(cycle_.data, job_->key);
    gs::RunControl control;
    gs::pool::RunResult run = gs::pool::RunStoredJob(runner_, job_->kind == "prep",
                                                     job_->params_json, paths, {}, control);
    gs::pool::RemoteReport report;
    if (!run.status.ok()) {
      report.kind = gs::pool::RemoteReport::Kind::kFailed;
      report.code = run.status.code();
      report.reason = run.status.message();
      return report;
    }
    report.result = run.output->result;
    for (const gs::OutputFile& f : run.output->files) {
      report.files.push_back({f.name, fs::path(f.path).lexically_relative(cycle_.data).string(),
                              f.sha256, static_cast<std::int64_t>(f.bytes)});
    }
    return report;
  }

  const Cycle& cycle_;
  Record& record_;
  gs::api::WorkerClient calls_, beats_;
  gs::pool::JobRunner runner_;
  std::optional<gs::api::ClaimedJob> job_;
  std::optional<gs::pool::RemoteReport> report_;
  Clock::time_point job_ends_;
  double backoff_ = 0.5;
  bool finish_retried_ = false;
};

// N threads run the workers' steps in the order of their due times.
class Driver {
 public:
  Driver(std::vector<std::unique_ptr<SimWorker>>& workers, int threads) : workers_(workers) {
    {
      base::MutexLock lock(mu_);
      for (std::size_t w = 0; w < workers_.size(); ++w) due_.push({Clock::now(), w});
    }
    for (int t = 0; t < threads; ++t) threads_.emplace_back([this] { Main(); });
  }
  ~Driver() { Stop(); }
  // Returns when every worker is done or `until` passed.
  void WaitUntil(Clock::time_point until) {
    base::MutexLock lock(mu_);
    while (active_ > 0 && Clock::now() < until) idle_.WaitUntil(mu_, until);
  }
  void Stop() {
    {
      base::MutexLock lock(mu_);
      stop_ = true;
    }
    ready_.NotifyAll();
    for (auto& t : threads_) t.join();
    threads_.clear();
  }

 private:
  using Due = std::pair<Clock::time_point, std::size_t>;

  void Main() {
    for (;;) {
      std::size_t w = 0;
      {
        base::MutexLock lock(mu_);
        while (!stop_ && (due_.empty() || due_.top().first > Clock::now())) {
          if (due_.empty()) {
            ready_.Wait(mu_);
          } else {
            ready_.WaitUntil(mu_, due_.top().first);
          }
        }
        if (stop_) return;
        w = due_.top().second;
        due_.pop();
      }
      const auto next = workers_[w]->Step();
      base::MutexLock lock(mu_);
      if (next) {
        due_.push({*next, w});
        ready_.NotifyOne();
      } else if (--active_ == 0) {
        idle_.NotifyAll();
      }
    }
  }

  std::vector<std::unique_ptr<SimWorker>>& workers_;
  base::Mutex mu_;
  base::CondVar ready_, idle_;
  std::priority_queue<Due, std::vector<Due>, std::greater<>> due_ GS_GUARDED_BY(mu_);
  long active_ GS_GUARDED_BY(mu_) = static_cast<long>(workers_.size());
  bool stop_ GS_GUARDED_BY(mu_) = false;
  std::vector<std::thread> threads_;
};

// A real serve with no local workers, on `port`, its output appended under `dir`.
class Serve {
 public:
  Serve(const std::string& dir, int port) : dir_(dir), port_(port) {}
  bool Start() {
    process_ = std::make_unique<gs::testing::Process>(
        std::vector<std::string>{GRAINSWEEP_FAKE_BIN, "serve", "--db", dir_ + "/db", "--data",
                                 dir_ + "/data", "--workers", "0", "--port", std::to_string(port_),
                                 "--token-file", dir_ + "/token", "--max-connections-per-client",
                                 "0"},
        std::vector<std::string>{}, dir_ + "/serve.out", dir_ + "/serve.err");
    const auto until = After(Clock::now(), 30);
    while (Clock::now() < until) {
      auto r = gs::api::ApiClient(Url()).Get("/api/health");
      if (r.ok() && r->status == 200) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return false;
  }
  int Stop(int sig) {
    process_->Signal(sig);
    return process_->WaitOrKill(30);
  }
  std::string Url() const { return "http://127.0.0.1:" + std::to_string(port_); }

 private:
  std::string dir_;
  int port_;
  std::unique_ptr<gs::testing::Process> process_;
};

std::optional<std::int64_t> SubmitCampaign(const std::string& url, int jobs) {
  gs::api::ApiClient client(url, kToken);
  auto r = client.Post("/api/campaigns", Spec(jobs));
  if (!r.ok() || r->status != 201 || !r->json.is_object()) return std::nullopt;
  return r->json.value("id", std::int64_t{0});
}

std::string Figures(const std::vector<Sample>& samples, double from, double to) {
  std::vector<double> ms;
  long errors = 0;
  for (const Sample& s : samples) {
    if (!s.Within(from, to)) continue;
    if (s.ok) {
      ms.push_back(s.ms);
    } else {
      ++errors;
    }
  }
  char line[256];
  std::snprintf(line, sizeof line, "n=%zu errors=%ld p50_ms=%.2f p99_ms=%.2f max_ms=%.2f",
                ms.size(), errors, Quantile(ms, 0.5), Quantile(ms, 0.99), Quantile(ms, 1.0));
  return line;
}

double P99Between(const std::vector<Sample>& samples, double from, double to) {
  std::vector<double> ms;
  for (const Sample& s : samples) {
    if (s.Within(from, to) && s.ok) ms.push_back(s.ms);
  }
  return Quantile(ms, 0.99);
}

void PrintOps(const char* phase, Record& record, double from, double to) {
  const char* names[] = {"claim", "heartbeat", "finish"};
  const double targets[] = {50, 20, 50};
  for (int op = 0; op < 3; ++op) {
    const auto samples = record.Of(static_cast<Op>(op));
    const double p99 = P99Between(samples, from, to);
    std::printf("%s %s %s target_p99_ms=%.0f %s\n", phase, names[op],
                Figures(samples, from, to).c_str(), targets[op], p99 < targets[op] ? "ok" : "SLOW");
  }
}

// Seconds from `kill_at` until a 1 s window (sliding by 0.1 s) of claims and finishes, all
// answered and at least a few, has p99 under 50 ms; -1 if none did.
double RecoverySeconds(Record& record, double kill_at, double end) {
  std::vector<Sample> both = record.Of(Op::kClaim);
  const auto finishes = record.Of(Op::kFinish);
  both.insert(both.end(), finishes.begin(), finishes.end());
  for (double from = kill_at; from + 1 <= end; from += 0.1) {
    std::vector<double> ms;
    bool failed = false;
    for (const Sample& s : both) {
      if (s.at < from || s.at >= from + 1) continue;
      failed = failed || !s.ok;
      ms.push_back(s.ms);
    }
    if (!failed && ms.size() >= 10 && Quantile(ms, 0.99) < 50) return from + 1 - kill_at;
  }
  return -1;
}

// The stored campaign: jobs done, jobs not done, jobs run more than once.
struct Tally {
  long done = 0, not_done = 0, retried = 0;
};

Tally ReadBack(const std::string& db, std::int64_t campaign) {
  Tally t;
  auto store = gs::store::Store::Open(db);
  if (!store.ok()) return {0, -1, -1};
  auto page = (*store)->ListCampaignJobs(campaign, std::nullopt, 0, 1 << 30);
  if (!page.ok()) return {0, -1, -1};
  for (const gs::store::Job& j : page->jobs) {
    if (j.state == gs::store::JobState::kDone) {
      ++t.done;
    } else {
      ++t.not_done;
    }
    if (j.attempts > 1) ++t.retried;
  }
  return t;
}

std::vector<std::unique_ptr<SimWorker>> MakeWorkers(const Cycle& cycle, Record& record, int n,
                                                    const char* kind) {
  std::vector<std::unique_ptr<SimWorker>> workers;
  for (int w = 0; w < n; ++w) {
    const std::string id = "slurm:" + std::to_string(100000 + w) + ":" + kind + "-node" +
                           std::to_string(w % 64) + ":" + std::to_string(w) + ":1";
    workers.push_back(std::make_unique<SimWorker>(cycle, record, id));
  }
  return workers;
}

std::string Prepare(const std::string& dir) {
  fs::remove_all(dir);
  fs::create_directories(dir + "/data");
  gs::testing::WriteFile(dir + "/token", std::string(kToken) + "\n");
  return dir;
}

void PrintTally(const char* phase, const Tally& t, long expected, Record& record) {
  const bool once = t.done == expected && t.not_done == 0 && record.Twice() == 0;
  std::printf(
      "%s jobs_expected=%ld done=%ld not_done=%ld attempts_gt1=%ld finished_twice=%ld "
      "lost_updates=%ld refused=%ld finish_replies_lost=%ld %s\n",
      phase, expected, t.done, t.not_done, t.retried, record.Twice(), record.lost(),
      record.refused(), record.replies_lost(), once && record.lost() == 0 ? "ok" : "WRONG");
}

// Phases 1 and 2. True when every figure met its target.
bool WorkerPhases(const Options& o) {
  const std::string dir = Prepare(o.dir + "/workers");
  Serve serve(dir, gs::testing::FreePort());
  if (!serve.Start()) {
    std::fprintf(stderr, "serve did not start; see %s/serve.err\n", dir.c_str());
    return false;
  }
  const auto campaign = SubmitCampaign(serve.Url(), o.jobs);
  if (!campaign) return false;
  const Cycle cycle{serve.Url(), dir + "/data", o.job_seconds, o.beat, o.jobs + 1L};
  Record record(Clock::now());
  auto workers = MakeWorkers(cycle, record, o.workers, "w");
  Driver driver(workers, std::min(o.threads, o.workers));
  driver.WaitUntil(After(Clock::now(), o.seconds));
  const double kill_at = record.Now();
  const long done_before = record.done();
  serve.Stop(o.restart_signal);
  const bool restarted = serve.Start();
  const double up_at = record.Now();
  driver.WaitUntil(After(Clock::now(), o.drain_seconds));
  const double end = record.Now();
  driver.Stop();
  serve.Stop(SIGTERM);

  std::printf(
      "phase1 workers=%d jobs=%d job_s=%.1f beat_s=%.1f threads=%d seconds=%.1f "
      "jobs_done=%ld\n",
      o.workers, o.jobs, o.job_seconds, o.beat, std::min(o.threads, o.workers), kill_at,
      done_before);
  PrintOps("phase1", record, 0, kill_at);
  const double recovery = RecoverySeconds(record, kill_at, end);
  std::printf(
      "phase2 restart_signal=%d restarted=%s serve_down_s=%.2f recovery_s=%.2f "
      "target_s=10 %s\n",
      o.restart_signal, restarted ? "yes" : "NO", up_at - kill_at, recovery,
      recovery >= 0 && recovery <= 10 ? "ok" : "SLOW");
  PrintOps("phase2_after_recovery", record, kill_at + std::max(0.0, recovery), end);
  std::printf("drain wall_s=%.1f all_done=%s\n", end,
              record.done() >= cycle.jobs_total ? "yes" : "NO");
  const Tally t = ReadBack(dir + "/db", *campaign);
  PrintTally("phase1_2_store", t, cycle.jobs_total, record);
  return restarted && t.done == cycle.jobs_total && record.lost() == 0 && record.Twice() == 0;
}

// Phase 3. True when every job was done once.
bool PilotPhase(const Options& o) {
  const std::string dir = Prepare(o.dir + "/pilots");
  Serve serve(dir, gs::testing::FreePort());
  if (!serve.Start()) return false;
  const Cycle cycle{serve.Url(), dir + "/data", 0, o.beat, o.pilot_jobs + 1L};
  Record record(Clock::now());
  const auto campaign = SubmitCampaign(serve.Url(), o.pilot_jobs);
  if (!campaign) return false;
  auto pilots = MakeWorkers(cycle, record, o.pilots, "p");
  Driver driver(pilots, std::min(o.threads, o.pilots));
  driver.WaitUntil(After(Clock::now(), o.drain_seconds));
  const double wall = record.Now();
  driver.Stop();
  serve.Stop(SIGTERM);
  std::printf("phase3 pilots=%d jobs=%d wall_s=%.1f jobs_per_s=%.0f\n", o.pilots, o.pilot_jobs,
              wall, static_cast<double>(record.done()) / wall);
  PrintOps("phase3", record, 0, wall);
  const Tally t = ReadBack(dir + "/db", *campaign);
  PrintTally("phase3_store", t, cycle.jobs_total, record);
  return t.done == cycle.jobs_total && t.retried == 0 && record.Twice() == 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::signal(SIGPIPE, SIG_IGN);
  const Options o = ParseOptions(argc, argv);
  bool ok = true;
  if (o.workers > 0) ok = WorkerPhases(o) && ok;
  if (o.pilots > 0) ok = PilotPhase(o) && ok;
  return ok ? 0 : 1;
}
