// A small HTTP client for the API, used by `grainsweep submit/status/cancel/resume/fits
// --server URL` and the end-to-end tests.
#pragma once

#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "base/status.h"

namespace gs::api {

struct HttpReply {
  int status = 0;
  std::string body;
  nlohmann::json json;  // the body parsed, or null when it is not JSON
};

class ApiClient {
 public:
  // url: http://host:port (a trailing slash is ignored). token: sent as a bearer token if set.
  explicit ApiClient(const std::string& url, std::string token = {});
  ~ApiClient();
  ApiClient(const ApiClient&) = delete;
  ApiClient& operator=(const ApiClient&) = delete;

  // kIOError when the server cannot be reached; any HTTP status is a reply.
  base::Result<HttpReply> Get(const std::string& path);
  base::Result<HttpReply> Post(const std::string& path, const std::string& body,
                               const std::string& content_type = "application/json");

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The message of an error reply: its "error" (and the problems, one per line), else the body.
std::string ReplyError(const HttpReply& reply);

}  // namespace gs::api
