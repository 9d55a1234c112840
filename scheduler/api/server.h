// The HTTP API of `grainsweep serve` (DESIGN.md §2): JSON routes under /api/, Prometheus text
// at /metrics and the status page at /. This module only translates HTTP to calls on the store,
// the pool and the campaign views and back; cpp-httplib stays inside its .cpp files.
//
// Status codes: 201 created, 400 bad JSON or bad query, 401 missing/wrong bearer token on a
// mutating route (when a token is set; nothing is changed), 404 unknown id or route, 409 a
// campaign state that forbids cancel/resume, 413 a body over max_body_bytes, 422 an invalid
// spec ({"error", "problems": [{"field", "reason"}]}), 503 store busy or full, 500 otherwise.
// Every error body is JSON {"error": "..."}.
#pragma once

#include <cstddef>
#include <memory>
#include <string>

#include "base/status.h"
#include "pool/fits.h"
#include "pool/pool.h"
#include "store/store.h"

namespace gs::api {

struct ApiOptions {
  std::string bind = "127.0.0.1";
  int port = 8321;    // 0: any free port (see ApiServer::port())
  std::string token;  // "": no token; else required on every mutating route
  std::size_t max_body_bytes = 1 << 20;
  int threads = 64;      // request threads: keep-alive pollers hold one each
  int max_attempts = 3;  // for jobs of campaigns submitted through the API
  pool::Fitter fitter;   // provisional fits in GET .../fits
};

class ApiServer {
 public:
  // `pool` may be null (no workers in this process): submissions are stored, and /metrics
  // reports only what the store knows.
  ApiServer(store::Store& store, pool::WorkerPool* pool, ApiOptions options);
  ~ApiServer();  // Stop()
  ApiServer(const ApiServer&) = delete;
  ApiServer& operator=(const ApiServer&) = delete;

  // Binds and starts serving on a background thread; returns once the server is running.
  base::Status Start();
  int port() const;  // the bound port
  void Stop();       // stops accepting, finishes in-flight requests, joins

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

// The bearer token in `path` (surrounding whitespace removed); an empty file is an error.
base::Result<std::string> ReadTokenFile(const std::string& path);

}  // namespace gs::api
