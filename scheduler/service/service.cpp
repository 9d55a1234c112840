#include "service/service.h"

#include <filesystem>
#include <utility>
#include <vector>

#include "base/durable_file.h"
#include "runner/job_files.h"
#include "runner/job_plots.h"
#include "service/discard.h"
#include "service/views.h"
#include "store/submit.h"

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

base::Result<store::SubmitResult> Submit(store::Store& store, const SweepSpec& spec,
                                         int max_attempts) {
  return store::SubmitSpec(store, spec, max_attempts);
}

json SubmittedJson(const store::SubmitResult& s) {
  return {{"id", s.campaign_id},
          {"created", s.created},
          {"jobs", s.jobs_total},
          {"jobs_new", s.jobs_new}};
}

base::Result<store::ExtendResult> Extend(store::Store& store, std::int64_t id,
                                         const SweepSpec& spec, int max_attempts) {
  return store::ExtendSpec(store, id, spec, max_attempts);
}

base::Status Cancel(store::Store& store, std::int64_t id, const std::string& reason) {
  return store.CancelCampaign(id, reason);
}

base::Status Resume(store::Store& store, std::int64_t id, const std::string& reason) {
  return store.ResumeCampaign(id, reason);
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

base::Result<json> CampaignList(store::Store& store) {
  auto all = store.SummarizeAll();
  if (!all.ok()) return all.status();
  json list = json::array();
  for (const auto& s : *all) list.push_back(CampaignJson(s));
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
  auto path = VerifiedJobFile(store, data_dir, id, "result.json");
  auto text = path.ok() ? base::ReadWholeFile(*path) : base::Result<std::string>(path.status());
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

base::Result<std::string> VerifiedJobFile(store::Store& store, const std::string& data_dir,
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
  std::filesystem::path path(recorded->path);
  if (path.is_relative()) {
    if (data_dir.empty()) {
      return base::Status::NotFound("this server does not know the data directory");
    }
    path = std::filesystem::path(data_dir) / path;
  }
  auto found = DigestFile(name, path.string());
  if (!found.ok()) {
    return base::Status(found.status().code(), job + ": " + found.status().message());
  }
  if (found->sha256 != recorded->sha256 ||
      static_cast<std::int64_t>(found->bytes) != recorded->bytes) {
    return base::Status::FailedPrecondition(
        job + ": " + path.string() + " does not match the checksum recorded " +
        "with its result (sha256 " + found->sha256 + ", " + std::to_string(found->bytes) +
        " bytes; recorded " + recorded->sha256 + ", " + std::to_string(recorded->bytes) +
        " bytes); it is not served (grainsweep verify --repair recomputes it)");
  }
  return path.string();
}

base::Result<json> JobLoop(store::Store& store, const std::string& data_dir, std::int64_t id) {
  auto path = VerifiedJobFile(store, data_dir, id, "job.h5");
  if (!path.ok()) return path.status();
  auto loop = ReadJobLoop(*path);
  if (!loop.ok()) return loop.status();
  (*loop)["job_id"] = id;
  return loop;
}

base::Result<json> JobSnapshot(store::Store& store, const std::string& data_dir, std::int64_t id,
                               int index) {
  auto path = VerifiedJobFile(store, data_dir, id, "job.h5");
  if (!path.ok()) return path.status();
  auto snapshot = ReadJobSnapshot(*path, index);
  if (!snapshot.ok()) return snapshot.status();
  (*snapshot)["job_id"] = id;
  return snapshot;
}

base::Result<json> Health(store::Store& store, const pool::WorkerPool* pool, json executor) {
  auto version = store.SchemaVersion();
  if (!version.ok()) return version.status();
  if (executor.is_null()) executor = {{"kind", "threads"}};
  json out = {{"status", "ok"},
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
                                  const json& executor) {
  auto counts = store.CountAllJobs();
  if (!counts.ok()) return counts.status();
  auto depth = store.QueueDepth();
  if (!depth.ok()) return depth.status();
  auto steps = store.TotalStepsPerSecond();
  if (!steps.ok()) return steps.status();
  std::optional<pool::PoolMetrics> metrics;
  if (pool) metrics = pool->Metrics();
  return MetricsText(*counts, *depth, *steps, metrics, executor);
}

}  // namespace gs::service
