// The HTTP API of `grainsweep serve` (DESIGN.md §2): JSON routes under /api/, Prometheus text
// at /metrics and the status page at /. The read routes (GET): /api/campaigns, /api/campaigns/ID,
// .../jobs?state=&offset=&limit=, .../results[?format=csv|json], .../fits, /api/jobs/ID,
// .../files, .../loop, .../snapshot?index=, /metrics, /api/health, and the page's files /,
// /index.html, /web/NAME. The mutating routes (POST, the token when one is set): /api/campaigns
// (submit), /api/campaigns/ID/cancel, .../resume, .../archive, .../unarchive, .../extend. GET
// /api/health is 200 whenever it answers (a load balancer reads "status"): {"status": "ok" |
// "degraded", "problems": [{"what": "data_disk" | "database" | "executor", "reason", "since"}]
// (empty when ok), "schema_version", "workers", "owner", "executor"} (service::Health says when
// each problem is live). The routes of worker processes (`grainsweep worker`, pool/remote.h), all
// POST with a JSON body and the token when one is set:
//   /api/workers/claim     {"worker", "campaign"?} -> {"job": {"id", "kind", "key",
//                          "params_json", "attempts", "lease"} | null, "lease_seconds"}
//   /api/workers/heartbeat {"worker", "jobs": [{"id", "lease", "progress", "stage",
//                          "steps_per_s", "eta_s", "checkpoint"}]} -> {"cancel": [ids],
//                          "lost": [ids]} (a job whose lease is not this one is "lost")
//   /api/workers/finish    {"worker", "job", "lease", "outcome": done|failed|released|
//                          cancelled, "result", "files": [{"name", "path", "sha256", "bytes"}],
//                          "code", "reason"} -> {"recorded": ...}; 409 when the worker does not
//                          hold the job with this lease, 422 when the report does not pass the
//                          checks of pool/remote.h (files, manifest, result)
//   /api/workers/notice    {"worker", "job", "lease", "text"} -> {"recorded": "notice" |
//                          "dropped"} (dropped: the job has its maximum of notices)
// "lease" is the secret a claim returned for that job (pool/remote.h); a call without it is 422.
// This module only translates HTTP to calls on the service layer (service/service.h: one
// handler per route) and the pool's remote workers, and back; the HTTP layer itself, with its
// limits on clients, is api/http_server.h.
//
// Exports (GET /api/campaigns/ID/results?format=csv|json, service/export.h) are written a page
// of rows at a time to an unlinked temporary file, then sent from it: a handler holds a page in
// memory, whatever the campaign's size, and reads the store in short transactions (never its
// writer). At most options.max_exports are written at once.
//
// Who may call what, when a token is set: every mutating route needs it; with
// options.reads_need_token (serve beyond loopback) every route does, but GET /api/health and the
// status page's files (/, /index.html, /web/*).
//
// Status codes: 201 created, 400 bad JSON (invalid UTF-8 included) or bad query, or a request
// the HTTP layer refuses (http_server.h: Content-Length beside Transfer-Encoding, Content-Lengths
// that differ, a GET with a body, a control byte in the path or query), 401 missing/wrong bearer
// token on a route that needs it (nothing is changed, and the body is not read), 404 unknown id
// or route, 405 a known route with another method, 409 a campaign state that forbids
// cancel/resume/archive/unarchive (or, for extend, another campaign that is the spec already), or a
// job file that does not match the SHA-256 and size recorded with its result (it is never served),
// 411 a POST without Content-Length, 413 a body over limits.max_body_bytes, or over 4 KiB for
// cancel, resume, archive and unarchive (chunked too, as soon as it passes it), 422 an invalid spec
// ({"error", "problems":
// [{"field", "reason"}]}; for extend also a spec that differs from the campaign's in more than
// its grid, the field named), 501 a Transfer-Encoding other than chunked, 503 store busy or
// full, or the server busy (every handler thread taken and the queue full, or too many bodies at
// once) or stopping, or max_exports exports being written already ("N exports are running; try
// again"), or the disk full while an export is written ("disk full: ..."), 500 otherwise. Every
// error body is JSON {"error": "..."}, with any bytes of the request that are not UTF-8
// replaced.
#pragma once

#include <cstddef>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "api/http_server.h"
#include "base/status.h"
#include "plan/speed.h"
#include "pool/fits.h"
#include "pool/pool.h"
#include "pool/remote.h"
#include "spec/spec.h"
#include "store/store.h"

namespace gs::api {

struct ApiOptions {
  std::string bind = "127.0.0.1";
  int port = 8321;     // 0: any free port (see ApiServer::port())
  int listen_fd = -1;  // a socket http::Listen opened, listened on instead of bind:port
  std::string token;   // "": no token; else required on every mutating route
  // With a token: the read routes (GETs) need it too, all but GET /api/health and the status
  // page's own files (/, /index.html, /web/*: they hold no data, and the page asks for the
  // token). `grainsweep serve` sets it when --bind is not a loopback address, unless
  // --public-read.
  bool reads_need_token = false;
  http::Limits limits;   // body size, connections, handler threads, timeouts
  int max_attempts = 3;  // for jobs of campaigns submitted through the API
  pool::Fitter fitter;   // provisional fits in GET .../fits
  // The routes of worker processes (/api/workers/...); null: those routes answer 404.
  pool::RemoteWorkers* remote = nullptr;
  // Called after a submission, a cancel or a resume, beside the pool's Notify (an executor
  // that decides where jobs run).
  std::function<void()> notify;
  // Where the jobs' recorded files are (GET /api/jobs/ID/loop, .../snapshot); "": the pool's.
  std::string data_dir;
  // Exports (GET /api/campaigns/ID/results?format=csv|json) being written at once; one past it
  // is refused at once with 503, never queued.
  int max_exports = 2;
  // Opens the file an export is written to before it is sent: by default an unlinked
  // temporary file in the data directory (else $TMPDIR, else /tmp). Tests replace it (a full
  // disk: /dev/full).
  std::function<base::Result<int>()> export_file;
  // Of a submitted spec (the fuzzer lowers max_jobs).
  SpecLimits spec_limits;
  // The engine speed of the cost estimates in submit's reply and the campaign view
  // ("estimate", plan/cost.h), called once; null: "estimate" is null. Their wall time is on
  // estimate_workers workers.
  std::function<plan::Speed()> engine_speed;
  int estimate_workers = 1;
  // GET /api/health's "executor" (an executor that decides where jobs run, e.g.
  // executor::SnapshotJson) and its lines in /metrics, called per request; null: {"kind":
  // "threads"}.
  std::function<nlohmann::json()> executor_state;
};

class ApiServer {
 public:
  // `pool` may be null (no workers in this process): submissions are stored, and /metrics
  // reports only what the store knows.
  ApiServer(store::Store& store, pool::WorkerPool* pool, ApiOptions options);
  ~ApiServer();  // Stop()
  ApiServer(const ApiServer&) = delete;
  ApiServer& operator=(const ApiServer&) = delete;

  // Binds and starts serving; returns once the server is running.
  base::Status Start();
  int port() const;  // the bound port
  // Stops accepting, finishes the requests being handled, closes every connection, joins.
  // Prompt whatever the clients do.
  void Stop();

  // The reply to `request` sent in full, without a socket (Start() is not needed): the same
  // routes, guards, limits and error bodies, through http::ServeInProcess. For tests and the
  // fuzzer (tests/fuzz/http_request_fuzz.cpp).
  http::Response ServeInProcess(http::Request request);

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

// The bearer token in `path`: one line of printable ASCII (0x21-0x7e), at most kMaxTokenBytes,
// with spaces and tabs around it and one final newline allowed. kInvalidArgument, saying why,
// for an empty token, a second line, a space, control byte or non-ASCII byte inside, or one
// too long (a token no request could carry); kIOError for a file that cannot be read.
inline constexpr std::size_t kMaxTokenBytes = 4096;
base::Result<std::string> ReadTokenFile(const std::string& path);

}  // namespace gs::api
