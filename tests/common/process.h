// Child processes for end-to-end tests: a program run with extra environment, stdout and stderr
// in files, in its own process group (Chromium forks helpers) that is killed if the Process is
// destroyed before the program exited; plus the file and port helpers such tests share.
#pragma once

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <fstream>
#include <sstream>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

extern char** environ;

namespace gs::testing {

inline std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

inline void WriteFile(const std::string& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
}

// A loopback port that was free a moment ago.
inline int FreePort() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  addr.sin_port = 0;
  bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr);
  socklen_t len = sizeof addr;
  getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len);
  const int port = ntohs(addr.sin_port);
  close(fd);
  return port;
}

class Process {
 public:
  // args[0] is the program's path. Output is appended, so a restarted server keeps one log.
  Process(std::vector<std::string> args, const std::vector<std::string>& env, std::string out,
          std::string err)
      : out_(std::move(out)), err_(std::move(err)) {
    // `env`'s NAME=value entries replace the inherited ones of the same name.
    std::vector<std::string> envs(env.begin(), env.end());
    for (char** e = environ; *e; ++e) {
      const std::string_view inherited(*e);
      const bool replaced = std::any_of(env.begin(), env.end(), [&](const std::string& v) {
        const auto eq = v.find('=');
        return eq != std::string::npos && inherited.substr(0, eq + 1) == v.substr(0, eq + 1);
      });
      if (!replaced) envs.emplace_back(inherited);
    }
    pid_ = fork();
    if (pid_ == 0) {
      setpgid(0, 0);
      const int o = open(out_.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
      const int e = open(err_.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
      const int in = open("/dev/null", O_RDONLY);
      dup2(o, 1);
      dup2(e, 2);
      dup2(in, 0);
      std::vector<char*> argv, envp;
      for (auto& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      for (auto& v : envs) envp.push_back(v.data());
      envp.push_back(nullptr);
      execve(argv[0], argv.data(), envp.data());
      _exit(127);
    }
    if (pid_ > 0) setpgid(pid_, pid_);
  }
  Process(const Process&) = delete;
  Process& operator=(const Process&) = delete;
  ~Process() {
    if (pid_ > 0 && !exited_) {
      kill(-pid_, SIGKILL);
      Wait();
    }
  }

  void Signal(int sig) { kill(pid_, sig); }
  pid_t pid() const { return pid_; }
  // Exit status, or 128 + signal.
  int Wait() {
    if (exited_) return status_;
    int st = 0;
    waitpid(pid_, &st, 0);
    Reaped(st);
    return status_;
  }
  // True, with the status, if the program exited within `seconds` (0: has it exited by now?).
  bool WaitFor(double seconds, int& status) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    for (;;) {
      int st = 0;
      if (exited_ || waitpid(pid_, &st, WNOHANG) == pid_) {
        if (!exited_) Reaped(st);
        status = status_;
        return true;
      }
      if (std::chrono::steady_clock::now() >= until) return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  }
  // The exit status within `seconds`, else -1; either way the process group is killed after,
  // so that no helper outlives the program.
  int WaitOrKill(double seconds) {
    int status = -1;
    const bool exited = WaitFor(seconds, status);
    kill(-pid_, SIGKILL);
    if (!exited) Wait();
    return exited ? status : -1;
  }
  std::string Stdout() const { return ReadFile(out_); }
  std::string Stderr() const { return ReadFile(err_); }

 private:
  void Reaped(int st) {
    exited_ = true;
    status_ = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
  }
  std::string out_, err_;
  pid_t pid_ = -1;
  bool exited_ = false;
  int status_ = -1;
};

}  // namespace gs::testing
