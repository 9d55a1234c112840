#include "api/client.h"

#include <httplib.h>

namespace gs::api {

namespace {

// What a failed request means for the person who typed the URL.
std::string Why(httplib::Error error) {
  switch (error) {
    case httplib::Error::Connection:
      return "the connection was refused or failed (is grainsweep serve running at that address "
             "and port?)";
    case httplib::Error::ConnectionTimeout:
      return "no answer within 5 s (the host is down, or a firewall drops the connection?)";
    case httplib::Error::Read:
      return "the connection broke or timed out while reading the reply";
    case httplib::Error::Write:
      return "the connection broke while sending the request";
    case httplib::Error::SSLConnection:
    case httplib::Error::SSLLoadingCerts:
    case httplib::Error::SSLServerVerification:
      return "TLS failed (grainsweep serve speaks plain http://)";
    default:
      return "HTTP client error " + httplib::to_string(error);
  }
}

}  // namespace

struct ApiClient::Impl {
  httplib::Client client;
  std::string url;
  std::string token;
  Impl(const std::string& u, std::string t) : client(u), url(u), token(std::move(t)) {}

  httplib::Headers Headers() const {
    httplib::Headers h;
    if (!token.empty()) h.emplace("Authorization", "Bearer " + token);
    return h;
  }

  base::Result<HttpReply> Reply(const httplib::Result& r, const std::string& path) {
    if (!r) {
      return base::Status::IOError("cannot reach " + url + path + ": " + Why(r.error()));
    }
    HttpReply out;
    out.status = r->status;
    out.body = r->body;
    out.json = nlohmann::json::parse(r->body, nullptr, false);
    if (out.json.is_discarded()) out.json = nullptr;
    return out;
  }
};

namespace {
std::string Trim(std::string url) {
  while (!url.empty() && url.back() == '/') url.pop_back();
  return url;
}
}  // namespace

ApiClient::ApiClient(const std::string& url, std::string token)
    : impl_(std::make_unique<Impl>(Trim(url), std::move(token))) {
  impl_->client.set_connection_timeout(5);
  impl_->client.set_tcp_nodelay(true);
  impl_->client.set_read_timeout(60);
  impl_->client.set_write_timeout(60);
}

ApiClient::~ApiClient() = default;

base::Result<HttpReply> ApiClient::Get(const std::string& path) {
  return impl_->Reply(impl_->client.Get(path.c_str(), impl_->Headers()), path);
}

base::Result<HttpReply> ApiClient::Post(const std::string& path, const std::string& body,
                                        const std::string& content_type) {
  return impl_->Reply(
      impl_->client.Post(path.c_str(), impl_->Headers(), body, content_type.c_str()), path);
}

std::string ReplyError(const HttpReply& reply) {
  std::string out;
  if (reply.json.is_object() && reply.json.contains("error") && reply.json["error"].is_string()) {
    out = reply.json["error"].get<std::string>();
  } else {
    out = reply.body;
  }
  if (reply.json.is_object() && reply.json.contains("problems") &&
      reply.json["problems"].is_array()) {
    for (const auto& p : reply.json["problems"]) {
      out += "\n  " + p.value("field", std::string()) + ": " + p.value("reason", std::string());
    }
  }
  return "HTTP " + std::to_string(reply.status) + ": " + out;
}

}  // namespace gs::api
