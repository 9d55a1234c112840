// Raw HTTP over loopback TCP for tests whose clients misbehave on purpose: idle connections,
// headers trickled a byte at a time, chunked bodies that never end, replies read or not.
#pragma once

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <strings.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <string_view>
#include <utility>

namespace gs::testing {

class RawSocket {
 public:
  // Connects to 127.0.0.1:port; ok() says whether it did.
  explicit RawSocket(int port) : RawSocket(port, nullptr) {}
  // The same from the source address `from` (e.g. "127.0.0.2": another client, as far as a
  // server's limits per client address go); null: the kernel's choice.
  RawSocket(int port, const char* from) {
    fd_ = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (fd_ >= 0 && from != nullptr && !BindTo(from)) {
      close(fd_);
      fd_ = -1;
    }
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_port = htons(static_cast<std::uint16_t>(port));
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (fd_ >= 0 && connect(fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
      close(fd_);
      fd_ = -1;
    }
  }
  RawSocket(RawSocket&& o) noexcept : fd_(o.fd_) { o.fd_ = -1; }
  RawSocket& operator=(RawSocket&& o) noexcept {
    std::swap(fd_, o.fd_);
    return *this;
  }
  RawSocket(const RawSocket&) = delete;
  RawSocket& operator=(const RawSocket&) = delete;
  ~RawSocket() {
    if (fd_ >= 0) close(fd_);
  }

  bool ok() const { return fd_ >= 0; }
  int fd() const { return fd_; }

  // All of `data`, or false once the peer has closed or reset the connection.
  bool Send(std::string_view data) {
    while (!data.empty()) {
      const ssize_t n = send(fd_, data.data(), data.size(), MSG_NOSIGNAL);
      if (n <= 0) return false;
      data.remove_prefix(static_cast<std::size_t>(n));
    }
    return true;
  }

  // True when something (data, end of stream or a reset) can be read within `seconds`.
  bool Readable(double seconds) {
    pollfd p{fd_, POLLIN, 0};
    return poll(&p, 1, static_cast<int>(seconds * 1000)) == 1;
  }

  // What arrives within `seconds`, until the end of the stream or a complete reply (headers
  // and a Content-Length body).
  std::string ReadReply(double seconds) {
    const auto until = Clock::now() + std::chrono::duration<double>(seconds);
    std::string in;
    char buf[16384];
    while (!Complete(in)) {
      const double left = std::chrono::duration<double>(until - Clock::now()).count();
      if (left <= 0 || !Readable(left)) break;
      const ssize_t n = recv(fd_, buf, sizeof buf, 0);
      if (n <= 0) break;
      in.append(buf, static_cast<std::size_t>(n));
    }
    return in;
  }

  // What arrives until the server ends the connection (`closed` true) or `seconds` pass: every
  // reply it sends, to see that a refused request is the last one answered.
  std::string ReadToEnd(double seconds, bool& closed) {
    const auto until = Clock::now() + std::chrono::duration<double>(seconds);
    std::string in;
    char buf[16384];
    closed = false;
    for (;;) {
      const double left = std::chrono::duration<double>(until - Clock::now()).count();
      if (left <= 0 || !Readable(left)) return in;
      const ssize_t n = recv(fd_, buf, sizeof buf, 0);
      if (n <= 0) {
        closed = true;
        return in;
      }
      in.append(buf, static_cast<std::size_t>(n));
    }
  }

  // True when the server ends the connection (end of stream or reset) within `seconds`;
  // whatever it sends before that is read and dropped.
  bool ClosedWithin(double seconds) {
    const auto until = Clock::now() + std::chrono::duration<double>(seconds);
    char buf[16384];
    for (;;) {
      const double left = std::chrono::duration<double>(until - Clock::now()).count();
      if (left <= 0 || !Readable(left)) return false;
      if (recv(fd_, buf, sizeof buf, 0) <= 0) return true;
    }
  }

 private:
  using Clock = std::chrono::steady_clock;

  bool BindTo(const char* from) {
    // The port is chosen at connect(), per destination: thousands of sockets from one address
    // do not exhaust the ephemeral ports.
    const int yes = 1;
    setsockopt(fd_, IPPROTO_IP, IP_BIND_ADDRESS_NO_PORT, &yes, sizeof yes);
    sockaddr_in source{};
    source.sin_family = AF_INET;
    return inet_pton(AF_INET, from, &source.sin_addr) == 1 &&
           bind(fd_, reinterpret_cast<const sockaddr*>(&source), sizeof source) == 0;
  }

  static bool Complete(const std::string& in) {
    const std::size_t end = in.find("\r\n\r\n");
    if (end == std::string::npos) return false;
    std::size_t length = 0;
    for (std::size_t at = in.find("\r\n"); at < end; at = in.find("\r\n", at + 2)) {
      const std::string_view line = std::string_view(in).substr(at + 2, end - at);
      if (line.size() > 15 && strncasecmp(line.data(), "content-length:", 15) == 0) {
        length = std::strtoull(line.data() + 15, nullptr, 10);
      }
    }
    return in.size() >= end + 4 + length;
  }

  int fd_ = -1;
};

// 413 for "HTTP/1.1 413 Content Too Large\r\n...", 0 when `reply` is not a status line.
inline int StatusOf(const std::string& reply) {
  if (reply.rfind("HTTP/1.", 0) != 0 || reply.size() < 12) return 0;
  return std::atoi(reply.c_str() + 9);
}

inline std::string BodyOf(const std::string& reply) {
  const std::size_t end = reply.find("\r\n\r\n");
  return end == std::string::npos ? std::string() : reply.substr(end + 4);
}

// One chunk of a chunked body.
inline std::string Chunk(std::string_view data) {
  char size[32];
  std::snprintf(size, sizeof size, "%zx\r\n", data.size());
  return std::string(size) + std::string(data) + "\r\n";
}

// Hundreds of sockets in one test need more than the usual soft limit of 1024.
inline void RaiseOpenFileLimit() {
  rlimit limit{};
  if (getrlimit(RLIMIT_NOFILE, &limit) == 0 && limit.rlim_cur < limit.rlim_max) {
    limit.rlim_cur = limit.rlim_max;
    setrlimit(RLIMIT_NOFILE, &limit);
  }
}

// VmRSS of a process in MiB (0 if unknown).
inline double RssMiB(int pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  std::string key;
  while (in >> key) {
    if (key == "VmRSS:") {
      double kb = 0;
      in >> kb;
      return kb / 1024;
    }
  }
  return 0;
}

}  // namespace gs::testing
