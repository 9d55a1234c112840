#include "service/service.h"

#include <sys/statvfs.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <map>
#include <system_error>
#include <utility>
#include <vector>

#include "base/durable_file.h"
#include "base/sha256.h"
#include "base/thread_annotations.h"
#include "graph/graph.h"
#include "pool/remote.h"
#include "runner/job_files.h"
#include "runner/job_plots.h"
#include "service/discard.h"
#include "service/views.h"

namespace gs::service {
namespace {

using nlohmann::json;

json EventJson(const store::Event& e) {
  return {{"at", e.at},
          {"from", e.from_state},
          {"to", e.to_state},
          {"reason", e.reason},
          {"owner", e.owner}};
}

}  // namespace

namespace {

// "campaign 3 is named NAME too, with another spec: ..." when a campaign other than `id` has
// the name; "" otherwise.
base::Result<std::string> SameNameWarning(store::Store& store, const std::string& name,
                                          std::int64_t id) {
  auto all = store.ListCampaigns();
  if (!all.ok()) return all.status();
  std::string others;
  std::int64_t first = 0, count = 0;
  for (const store::Campaign& c : *all) {
    if (c.name != name || c.id == id) continue;
    others += (others.empty() ? "" : ", ") + std::to_string(c.id);
    if (first == 0) first = c.id;
    ++count;
  }
  if (others.empty()) return std::string();
  return (count == 1 ? "campaign " + others + " is" : "campaigns " + others + " are") + " named " +
         name + " too, with another spec; this one is new (to add grid points to campaign " +
         std::to_string(first) + " instead: grainsweep extend " + std::to_string(first) +
         " SPEC.json)";
}

}  // namespace

base::Result<store::SubmitResult> Submit(store::Store& store, const SweepSpec& spec,
                                         int max_attempts) {
  auto submitted = graph::SubmitSpec(store, spec, max_attempts);
  if (!submitted.ok() || !submitted->created) return submitted;
  auto warning = SameNameWarning(store, spec.name, submitted->campaign_id);
  if (warning.ok()) submitted->warning = std::move(*warning);
  return submitted;
}

json SubmittedJson(const store::SubmitResult& s) {
  json out = {{"id", s.campaign_id},
              {"created", s.created},
              {"jobs", s.jobs_total},
              {"jobs_new", s.jobs_new}};
  if (!s.warning.empty()) out["warning"] = s.warning;
  return out;
}

base::Result<store::ExtendResult> Extend(store::Store& store, std::int64_t id,
                                         const SweepSpec& spec, int max_attempts) {
  return graph::ExtendSpec(store, id, spec, max_attempts);
}

base::Status Cancel(store::Store& store, std::int64_t id, const std::string& reason) {
  return store.CancelCampaign(id, reason);
}

base::Status Resume(store::Store& store, std::int64_t id, const std::string& reason) {
  return store.ResumeCampaign(id, reason);
}

base::Status Archive(store::Store& store, std::int64_t id, const std::string& reason) {
  return store.SetCampaignArchived(id, true, reason);
}

base::Status Unarchive(store::Store& store, std::int64_t id, const std::string& reason) {
  return store.SetCampaignArchived(id, false, reason);
}

namespace {

constexpr std::size_t kRefineLatest = 10;  // the latest refine jobs a campaign's status lists

// Where the campaign's refinement stands (pool/refine.h); null without "refine" in its spec.
base::Result<json> RefineStatus(store::Store& store, const store::Campaign& campaign) {
  const json spec = json::parse(campaign.spec_json, nullptr, false);
  if (!spec.is_object() || !spec.contains("refine")) return json(nullptr);
  auto rounds = store.RefineRounds(campaign.id);
  if (!rounds.ok()) return rounds.status();
  auto links = store.CampaignRefineLinks(campaign.id);
  if (!links.ok()) return links.status();
  json groups = json::array();
  std::int64_t added = 0, with_jobs = 0;
  for (const store::RefineRound& r : *rounds) {
    if (groups.empty() || groups.back()["group"] != r.group_key) {
      groups.push_back({{"group", r.group_key}, {"rounds", 0}, {"jobs_added", 0}});
    }
    json& g = groups.back();
    g["round"] = r.round;
    g["fit_jobs"] = r.fit_jobs;
    g["done"] = !r.why_done.empty();
    g["why_done"] = r.why_done;
    if (r.jobs_added > 0) {
      g["rounds"] = g["rounds"].get<int>() + 1;
      g["jobs_added"] = g["jobs_added"].get<std::int64_t>() + r.jobs_added;
      added += r.jobs_added;
      ++with_jobs;
    }
  }
  json latest = json::array();
  const std::size_t first = links->size() > kRefineLatest ? links->size() - kRefineLatest : 0;
  for (std::size_t i = first; i < links->size(); ++i) {
    const store::RefineLink& l = (*links)[i];
    latest.push_back({{"job_id", l.job_id}, {"round", l.round}, {"reason", l.reason}});
  }
  json out = spec["refine"];
  out["rounds"] = with_jobs;
  out["jobs_added"] = added;
  out["groups"] = groups;
  out["latest"] = latest;
  return out;
}

}  // namespace

base::Result<json> CampaignStatus(store::Store& store, std::int64_t id) {
  auto summary = store.Summarize(id);
  if (!summary.ok()) return summary.status();
  json out = CampaignJson(*summary);
  auto refine = RefineStatus(store, summary->campaign);
  if (!refine.ok()) return refine.status();
  out["refine"] = *refine;
  return out;
}

base::Result<json> CampaignList(store::Store& store, bool archived) {
  auto all = store.SummarizeAll();
  if (!all.ok()) return all.status();
  json list = json::array();
  for (const auto& s : *all) {
    if (s.campaign.archived == archived) list.push_back(CampaignJson(s));
  }
  return json{{"campaigns", list}};
}

void AddHolders(store::Store& store, json& c) {
  c["running_unheld"] = 0;
  std::int64_t live = 0, gone = 0;
  if (c["jobs"].value("running", 0LL) > 0) {
    auto page = store.ListCampaignJobs(c.value("id", std::int64_t{0}), store::JobState::kRunning, 0,
                                       100000);
    if (!page.ok()) return;
    const double now = store.Now();
    for (const store::Job& j : page->jobs) {
      (pool::OwnerIsDead(j.lease_owner) || j.lease_expires_at < now ? gone : live) += 1;
    }
  }
  c["running_unheld"] = gone;
  if (live == 0) c["eta_s"] = nullptr;
}

base::Result<json> CampaignJobs(store::Store& store, std::int64_t id, const JobsQuery& q) {
  if (q.limit < 1 || q.limit > 1000) {
    return base::Status::InvalidArgument("limit must be an integer in 1..1000");
  }
  auto page = store.ListCampaignJobs(id, q.state, q.offset, q.limit);
  if (!page.ok()) return page.status();
  json jobs = json::array();
  for (const auto& j : page->jobs) jobs.push_back(JobJson(j));
  return json{{"campaign_id", id},
              {"total", page->total},
              {"offset", q.offset},
              {"limit", q.limit},
              {"jobs", jobs}};
}

base::Result<json> CampaignResults(store::Store& store, std::int64_t id) {
  auto rows = store.CampaignResults(id);
  if (!rows.ok()) return rows.status();
  json list = json::array();
  for (const auto& r : *rows) list.push_back(ResultRowJson(r));
  return json{{"campaign_id", id}, {"results", list}};
}

base::Result<json> JobStatus(store::Store& store, std::int64_t id) {
  auto job = store.GetJob(id);
  if (!job.ok()) return job.status();
  json out = JobJson(*job);
  auto campaigns = store.CampaignsOfJob(id);
  if (campaigns.ok()) out["campaigns"] = *campaigns;
  auto refine = store.JobRefineLinks(id);
  if (refine.ok()) {
    json list = json::array();
    for (const store::RefineLink& l : *refine) {
      list.push_back({{"campaign_id", l.campaign_id}, {"round", l.round}, {"reason", l.reason}});
    }
    out["added_by_refine"] = list;
  }
  auto events = store.JobEvents(id);
  if (events.ok()) {
    json list = json::array();
    for (const auto& e : *events) list.push_back(EventJson(e));
    out["events"] = list;
  }
  return out;
}

json JobDiscard(store::Store& store, const std::string& data_dir, std::int64_t id) {
  auto verified = VerifiedJobFile(store, data_dir, id, "result.json");
  auto text = verified.ok() ? base::ReadWholeFile(verified->path)
                            : base::Result<std::string>(verified.status());
  return DiscardOfResult(text.ok() ? json::parse(*text, nullptr, false) : json(nullptr));
}

base::Result<json> JobFiles(store::Store& store, std::int64_t id) {
  auto files = store.JobArtifacts(id);
  if (!files.ok()) return files.status();
  json list = json::array();
  for (const store::Artifact& a : *files) {
    list.push_back({{"name", a.name}, {"path", a.path}, {"sha256", a.sha256}, {"bytes", a.bytes}});
  }
  return json{{"job_id", id}, {"files", list}};
}

base::Result<VerifiedFile> VerifiedJobFile(store::Store& store, const std::string& data_dir,
                                           std::int64_t id, const std::string& name) {
  auto files = store.JobArtifacts(id);
  if (!files.ok()) return files.status();
  const store::Artifact* recorded = nullptr;
  for (const store::Artifact& a : *files) {
    if (a.name == name) recorded = &a;
  }
  const std::string job = "job " + std::to_string(id);
  if (recorded == nullptr) {
    return base::Status::NotFound(job + " has no recorded " + name + " (not a finished shear job)");
  }
  if (data_dir.empty())
    return base::Status::NotFound("this server does not know the data directory");
  auto stored = store.GetJob(id);
  if (!stored.ok()) return stored.status();
  auto expected = pool::ExpectedFiles(*stored);
  if (!expected.ok()) return expected.status();
  const pool::ExpectedFile* where = nullptr;
  for (const pool::ExpectedFile& e : *expected) {
    if (e.name == name) where = &e;
  }
  if (where == nullptr) return base::Status::NotFound(job + " leaves no " + name);
  auto file = base::ContainedFile::Open(data_dir, where->relative, where->max_bytes);
  if (!file.ok()) {
    // A link or a file of another kind in its place is a file that is not served, as a
    // damaged one is.
    const base::StatusCode code = file.status().code() == base::StatusCode::kInvalidArgument
                                      ? base::StatusCode::kFailedPrecondition
                                      : file.status().code();
    return base::Status(code, job + ": " + file.status().message() + "; it is not served");
  }
  base::Sha256 hash;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  GS_RETURN_IF_ERROR(
      file->ReadAll(deadline, [&](const char* d, std::size_t n) { hash.Update(d, n); }));
  const std::string sha256 = hash.HexDigest();
  if (sha256 != recorded->sha256 || static_cast<std::int64_t>(file->size()) != recorded->bytes) {
    return base::Status::FailedPrecondition(
        job + ": " + where->relative + " does not match the checksum recorded " +
        "with its result (sha256 " + sha256 + ", " + std::to_string(file->size()) +
        " bytes; recorded " + recorded->sha256 + ", " + std::to_string(recorded->bytes) +
        " bytes); it is not served (grainsweep verify --repair recomputes it)");
  }
  const std::string path = "/proc/self/fd/" + std::to_string(file->fd());
  return VerifiedFile{std::move(*file), path};
}

base::Result<json> JobLoop(store::Store& store, const std::string& data_dir, std::int64_t id) {
  auto verified = VerifiedJobFile(store, data_dir, id, "job.h5");
  if (!verified.ok()) return verified.status();
  auto loop = ReadJobLoop(verified->path);
  if (!loop.ok()) return loop.status();
  (*loop)["job_id"] = id;
  return loop;
}

base::Result<json> JobSnapshot(store::Store& store, const std::string& data_dir, std::int64_t id,
                               int index) {
  auto verified = VerifiedJobFile(store, data_dir, id, "job.h5");
  if (!verified.ok()) return verified.status();
  auto snapshot = ReadJobSnapshot(verified->path, index);
  if (!snapshot.ok()) return snapshot.status();
  (*snapshot)["job_id"] = id;
  return snapshot;
}

namespace {

constexpr const char* kProblemKinds[] = {"data_disk", "database", "executor"};

struct Problem {
  std::string what, reason;
  double since = 0;
};

// What Health and Metrics both report.
struct Assessment {
  std::vector<Problem> problems;
  std::optional<std::uint64_t> data_free, database_free;
};

std::optional<std::uint64_t> FreeBytes(const std::string& path) {
  struct statvfs st {};
  if (path.empty() || ::statvfs(path.c_str(), &st) != 0) return std::nullopt;
  return static_cast<std::uint64_t>(st.f_bavail) * static_cast<std::uint64_t>(st.f_frsize);
}

std::string Mib(std::uint64_t bytes) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.1f MiB", static_cast<double>(bytes) / (1 << 20));
  return buf;
}

std::string Joined(const std::vector<std::string>& parts) {
  std::string out;
  for (const std::string& p : parts) out += (out.empty() ? "" : "; ") + p;
  return out;
}

// When this process first saw each condition that keeps no history of its own (a file system
// below the floor, the executor failing), by key; forgotten once it is seen gone. Process-wide
// because Health is called per request and holds nothing between requests.
class FirstSeen {
 public:
  // The time `key` was first seen live, `now` for a first sighting; 0 when it is not live.
  double Since(const std::string& key, bool live, double now) {
    base::MutexLock lock(mu_);
    if (!live) {
      at_.erase(key);
      return 0;
    }
    return at_.emplace(key, now).first->second;
  }

 private:
  base::Mutex mu_;
  std::map<std::string, double> at_ GS_GUARDED_BY(mu_);
};

FirstSeen& Seen() {
  static FirstSeen seen;
  return seen;
}

double Earliest(double a, double b) {
  if (a == 0) return b;
  if (b == 0) return a;
  return std::min(a, b);
}

void AddDataDisk(Assessment& a, const pool::WorkerPool& pool, double now,
                 const HealthOptions& options) {
  std::error_code ec;
  const std::string dir = std::filesystem::absolute(pool.data_dir(), ec).string();
  a.data_free = FreeBytes(dir);
  const bool low = a.data_free && *a.data_free < options.min_free_bytes;
  const double low_since = Seen().Since("disk:" + dir, low, now);
  const pool::NoSpaceFailures failures = pool.NoSpace();
  const bool failing = failures.Live(now);
  if (!low && !failing) return;
  std::vector<std::string> parts;
  if (failing) {
    const std::int64_t n = failures.episode;
    parts.push_back(std::to_string(n) + (n == 1 ? " job attempt" : " job attempts") +
                    " failed writing there in the last " +
                    FormatDuration(now - failures.episode_since) + " (" + failures.last_reason +
                    ")");
  }
  if (low) {
    parts.push_back("its file system has " + Mib(*a.data_free) + " free, below the floor of " +
                    Mib(options.min_free_bytes));
  }
  a.problems.push_back({"data_disk",
                        "the data directory " + dir +
                            (failing ? " is full: " : " is nearly full: ") + Joined(parts) +
                            "; jobs fail until there is room",
                        Earliest(failing ? failures.episode_since : 0, low_since)});
}

void AddDatabase(Assessment& a, store::Store& store, double now, const HealthOptions& options) {
  const store::WriteHealth writes = store.LastWrite();
  // Held for a while: when nothing writes after a full write, nothing can clear it.
  const bool full = writes.full && now - writes.last_full_at < pool::kNoSpaceEpisodeSeconds;
  a.database_free = FreeBytes(store.path());
  const bool low = a.database_free && *a.database_free < options.min_free_bytes;
  const double low_since = Seen().Since("disk:" + store.path(), low, now);
  if (!full && !low) return;
  std::vector<std::string> parts;
  if (full) {
    parts.push_back("a write " + FormatDuration(now - writes.last_full_at) +
                    " ago found no room (" + writes.last_error + ")");
  }
  if (low) {
    parts.push_back("its file system has " + Mib(*a.database_free) + " free, below the floor of " +
                    Mib(options.min_free_bytes));
  }
  a.problems.push_back({"database",
                        "the database " + store.path() +
                            (full ? " is full: " : " is nearly full: ") + Joined(parts) +
                            "; submissions and job updates fail until there is room",
                        Earliest(full ? writes.full_since : 0, low_since)});
}

void AddExecutor(Assessment& a, const std::string& key, const json& executor, double now) {
  if (!executor.is_object() || executor.value("kind", std::string()) != "slurm") return;
  const bool known = executor.value("queue_known", false);
  const auto error_it = executor.find("last_error");
  const std::string error =
      error_it != executor.end() && error_it->is_string() ? error_it->get<std::string>() : "";
  const double since = Seen().Since(key, !known || !error.empty(), now);
  if (since == 0) return;
  a.problems.push_back({"executor",
                        !known
                            ? "the Slurm executor does not know its pilots' state: " +
                                  (error.empty() ? std::string("no answer from squeue yet") : error)
                            : "the Slurm executor's last cycle failed: " + error,
                        since});
}

Assessment Assess(store::Store& store, const pool::WorkerPool* pool, const json& executor,
                  const HealthOptions& options) {
  Assessment a;
  const double now = store.Now();
  if (pool) AddDataDisk(a, *pool, now, options);
  AddDatabase(a, store, now, options);
  AddExecutor(a, "executor:" + store.path(), executor, now);
  return a;
}

std::string HealthMetricsText(const Assessment& a, const store::WriteHealth& writes,
                              const std::optional<pool::PoolMetrics>& pool) {
  std::string out;
  auto line = [&out](const std::string& text) { out += text + "\n"; };
  line("# HELP grainsweep_health_degraded 1 when GET /api/health says \"degraded\", else 0.");
  line("# TYPE grainsweep_health_degraded gauge");
  line(std::string("grainsweep_health_degraded ") + (a.problems.empty() ? "0" : "1"));
  line("# HELP grainsweep_problem 1 for each kind of problem GET /api/health names now.");
  line("# TYPE grainsweep_problem gauge");
  for (const char* what : kProblemKinds) {
    bool live = false;
    for (const Problem& p : a.problems) live = live || p.what == what;
    line(std::string("grainsweep_problem{what=\"") + what + "\"} " + (live ? "1" : "0"));
  }
  if (a.data_free) {
    line("# HELP grainsweep_data_disk_free_bytes Free bytes of the data directory's file system.");
    line("# TYPE grainsweep_data_disk_free_bytes gauge");
    line("grainsweep_data_disk_free_bytes " + std::to_string(*a.data_free));
  }
  if (a.database_free) {
    line("# HELP grainsweep_database_disk_free_bytes Free bytes of the database's file system.");
    line("# TYPE grainsweep_database_disk_free_bytes gauge");
    line("grainsweep_database_disk_free_bytes " + std::to_string(*a.database_free));
  }
  line("# HELP grainsweep_store_write_failures_total Store writes that failed, by reason.");
  line("# TYPE grainsweep_store_write_failures_total counter");
  line("grainsweep_store_write_failures_total{reason=\"full\"} " +
       std::to_string(writes.full_failures));
  if (pool) {
    line(
        "# HELP grainsweep_jobs_failed_resource_exhausted_total Job attempts of this process "
        "that failed with resource_exhausted (a full disk, or an engine limit).");
    line("# TYPE grainsweep_jobs_failed_resource_exhausted_total counter");
    line("grainsweep_jobs_failed_resource_exhausted_total " +
         std::to_string(pool->attempts_resource_exhausted));
    line(
        "# HELP grainsweep_jobs_failed_no_space_total Job attempts of this process that failed "
        "because a write found no space left.");
    line("# TYPE grainsweep_jobs_failed_no_space_total counter");
    line("grainsweep_jobs_failed_no_space_total " + std::to_string(pool->no_space.total));
  }
  return out;
}

}  // namespace

base::Result<json> Health(store::Store& store, const pool::WorkerPool* pool, json executor,
                          const HealthOptions& options) {
  auto version = store.SchemaVersion();
  if (!version.ok()) return version.status();
  const Assessment a = Assess(store, pool, executor, options);
  json problems = json::array();
  for (const Problem& p : a.problems) {
    problems.push_back({{"what", p.what}, {"reason", p.reason}, {"since", p.since}});
  }
  if (executor.is_null()) executor = {{"kind", "threads"}};
  json out = {{"status", a.problems.empty() ? "ok" : "degraded"},
              {"problems", std::move(problems)},
              {"schema_version", *version},
              {"workers", nullptr},
              {"executor", std::move(executor)}};
  if (pool) {
    out["workers"] = pool->workers();
    out["owner"] = pool->owner();
  }
  return out;
}

base::Result<std::string> Metrics(store::Store& store, const pool::WorkerPool* pool,
                                  const json& executor, const HealthOptions& options) {
  auto counts = store.CountAllJobs();
  if (!counts.ok()) return counts.status();
  auto depth = store.QueueDepth();
  if (!depth.ok()) return depth.status();
  auto steps = store.TotalStepsPerSecond();
  if (!steps.ok()) return steps.status();
  std::optional<pool::PoolMetrics> metrics;
  if (pool) metrics = pool->Metrics();
  return MetricsText(*counts, *depth, *steps, metrics, executor) +
         HealthMetricsText(Assess(store, pool, executor, options), store.LastWrite(), metrics);
}

}  // namespace gs::service
