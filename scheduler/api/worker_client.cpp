#include "api/worker_client.h"

namespace gs::api {

using nlohmann::json;

namespace {

std::string StringAt(const json& doc, const char* key) {
  auto it = doc.find(key);
  return it != doc.end() && it->is_string() ? it->get<std::string>() : std::string();
}

}  // namespace

WorkerClient::WorkerClient(const std::string& url, std::string token, std::string worker_id)
    : client_(url, std::move(token)), worker_(std::move(worker_id)) {}

base::Result<json> WorkerClient::Call(const std::string& path, json body) {
  body["worker"] = worker_;
  auto reply = client_.Post(path, body.dump(-1, ' ', false, json::error_handler_t::replace));
  last_unauthorized_ = false;
  if (!reply.ok()) return reply.status();
  if (reply->status == 200 && reply->json.is_object()) return reply->json;
  if (reply->status == 401) {
    last_unauthorized_ = true;
    return base::Status::FailedPrecondition(ReplyError(*reply));
  }
  if (reply->status == 409) return base::Status::NotFound(ReplyError(*reply));
  if (reply->status >= 500 || reply->status == 200) {
    return base::Status::IOError(ReplyError(*reply));
  }
  return base::Status::InvalidArgument(ReplyError(*reply));
}

base::Result<std::optional<ClaimedJob>> WorkerClient::Claim(std::optional<std::int64_t> campaign) {
  json body = json::object();
  if (campaign) body["campaign"] = *campaign;
  auto reply = Call("/api/workers/claim", body);
  if (!reply.ok()) return reply.status();
  const json& job = (*reply)["job"];
  if (job.is_null()) return std::optional<ClaimedJob>();
  if (!job.is_object() || !job.contains("id") || !job["id"].is_number_integer() ||
      !job.contains("params_json") || !job["params_json"].is_string()) {
    return base::Status::IOError("the daemon's claim reply has no job id and parameters");
  }
  ClaimedJob out;
  out.id = job["id"].get<std::int64_t>();
  out.kind = StringAt(job, "kind");
  out.key = StringAt(job, "key");
  out.params_json = job["params_json"].get<std::string>();
  out.attempts = job.contains("attempts") && job["attempts"].is_number_integer()
                     ? job["attempts"].get<int>()
                     : 0;
  out.lease = StringAt(job, "lease");
  if (out.id <= 0 || (out.kind != "prep" && out.kind != "shear")) {
    return base::Status::Corruption("the daemon's claim names no job id and kind");
  }
  if (!pool::IsJobKey(out.key)) {
    return base::Status::Corruption("the daemon's claim of job " + std::to_string(out.id) +
                                    " has a key that is not 64 hex digits: " +
                                    json(out.key.substr(0, 80)).dump() + "; not run");
  }
  if (!pool::IsLeaseSecret(out.lease)) {
    return base::Status::Corruption("the daemon's claim of job " + std::to_string(out.id) +
                                    " has no lease secret (an older daemon?); not run");
  }
  return std::optional<ClaimedJob>(std::move(out));
}

base::Result<store::LeaseRenewal> WorkerClient::Beat(const std::vector<pool::LeasedBeat>& beats) {
  json jobs = json::array();
  for (const pool::LeasedBeat& leased : beats) {
    const store::Heartbeat& b = leased.beat;
    json j = {{"id", b.job_id},   {"lease", leased.secret},       {"progress", b.progress},
              {"stage", b.stage}, {"steps_per_s", b.steps_per_s}, {"checkpoint", b.checkpoint}};
    if (b.eta_s) j["eta_s"] = *b.eta_s;
    jobs.push_back(std::move(j));
  }
  auto reply = Call("/api/workers/heartbeat", {{"jobs", jobs}});
  if (!reply.ok()) return reply.status();
  store::LeaseRenewal out;
  for (const char* key : {"cancel", "lost"}) {
    auto& list = std::string(key) == "cancel" ? out.cancel_requested : out.lost;
    if (reply->contains(key) && (*reply)[key].is_array()) {
      for (const json& id : (*reply)[key]) {
        if (id.is_number_integer()) list.push_back(id.get<std::int64_t>());
      }
    }
  }
  return out;
}

base::Result<std::string> WorkerClient::Finish(const ClaimedJob& job,
                                               const pool::RemoteReport& report) {
  using Kind = pool::RemoteReport::Kind;
  const char* outcome = report.kind == Kind::kDone       ? "done"
                        : report.kind == Kind::kFailed   ? "failed"
                        : report.kind == Kind::kReleased ? "released"
                                                         : "cancelled";
  json body = {{"job", job.id},
               {"lease", job.lease},
               {"outcome", outcome},
               {"code", base::StatusCodeName(report.code)},
               {"reason", report.reason}};
  if (report.kind == Kind::kDone) {
    body["result"] = report.result;
    json files = json::array();
    for (const store::Artifact& f : report.files) {
      files.push_back(
          {{"name", f.name}, {"path", f.path}, {"sha256", f.sha256}, {"bytes", f.bytes}});
    }
    body["files"] = files;
  }
  auto reply = Call("/api/workers/finish", body);
  if (!reply.ok()) return reply.status();
  return reply->value("recorded", std::string());
}

base::Status WorkerClient::Notice(const ClaimedJob& job, const std::string& text) {
  auto reply = Call("/api/workers/notice", {{"job", job.id}, {"lease", job.lease}, {"text", text}});
  return reply.status();
}

}  // namespace gs::api
