#include "cli/executor_options.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <linux/magic.h>
#include <sys/vfs.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <thread>

#include "base/durable_file.h"
#include "cli/shared.h"
#include "graph/graph.h"

namespace gs::cli {

namespace fs = std::filesystem;

void AddExecutorOptions(CLI::App* cmd, ExecutorFlags& f) {
  cmd->add_option("--executor", f.executor, "where jobs run: threads of this process, or slurm")
      ->check(CLI::IsMember({"threads", "slurm"}))
      ->capture_default_str();
  const char* g = "Slurm executor";
  cmd->add_option("--slurm-partition", f.partition, "sbatch --partition of the pilots")->group(g);
  cmd->add_option("--slurm-account", f.account, "sbatch --account of the pilots")->group(g);
  cmd->add_option("--slurm-time", f.time_limit, "time limit of a pilot (e.g. 02:00:00)")->group(g);
  cmd->add_option("--slurm-max-jobs", f.max_jobs, "pilots queued or running at once")
      ->check(IntegerIn(1, 100000))
      ->capture_default_str()
      ->group(g);
  cmd->add_option("--slurm-extra", f.extra, "more sbatch arguments, quoted as for a shell")
      ->group(g);
  cmd->add_option("--slurm-log-dir", f.log_dir,
                  "pilots' batch scripts and output files (default DATA/slurm-logs)")
      ->group(g);
  cmd->add_option("--slurm-setup", f.setup,
                  "a file of shell lines (module load ...) each pilot's batch script runs before "
                  "the worker, copied verbatim when the daemon starts")
      ->group(g);
  cmd->add_option("--slurm-warn-before", f.warn_before_end_seconds,
                  "seconds before the time limit a pilot checkpoints and gives its job back")
      ->check(RealIn(10, 86400))
      ->capture_default_str()
      ->group(g);
  cmd->add_option("--worker-idle-exit", f.worker_idle_exit_seconds,
                  "a pilot exits after this many seconds with nothing to claim")
      ->check(RealIn(0, 86400))
      ->capture_default_str()
      ->group(g);
  cmd->add_option("--advertise", f.advertise,
                  "the URL the nodes reach this daemon at (default http://HOST:PORT)")
      ->group(g);
}

bool IsLoopback(const std::string& bind) {
  in_addr v4{};
  in6_addr v6{};
  return bind == "localhost" ||
         (inet_pton(AF_INET, bind.c_str(), &v4) == 1 && (ntohl(v4.s_addr) >> 24) == 127) ||
         (inet_pton(AF_INET6, bind.c_str(), &v6) == 1 && IN6_IS_ADDR_LOOPBACK(&v6));
}

base::Status CheckExposure(const std::string& bind, bool has_token) {
  if (has_token || IsLoopback(bind)) return base::Status::Ok();
  return base::Status::InvalidArgument(
      "--bind " + bind +
      ": an address other than loopback needs --token-file; without a "
      "token anyone who reaches the port could submit, cancel, or report results as a worker");
}

std::string NetworkFileSystemWarning(const std::string& path) {
  fs::path p = fs::absolute(path);
  std::error_code ec;
  while (!fs::exists(p, ec) && p.has_parent_path() && p != p.parent_path()) p = p.parent_path();
  struct statfs st {};
  if (statfs(p.c_str(), &st) != 0) return "";
  const auto type = static_cast<unsigned long>(st.f_type);
  const char* name = nullptr;
  switch (type) {
    case NFS_SUPER_MAGIC:
      name = "NFS";
      break;
    case 0x0BD00BD0UL:
      name = "Lustre";
      break;
    case 0x47504653UL:
      name = "GPFS";
      break;
    case 0xFF534D42UL:
    case SMB_SUPER_MAGIC:
      name = "CIFS/SMB";
      break;
    case 0x65735546UL:
      name = "FUSE";
      break;
    case 0x6B414653UL:
      name = "AFS";
      break;
    case 0x013111A8UL:
      name = "IBRIX";
      break;
    case 0x19830326UL:
      name = "BeeGFS";
      break;
    default:
      return "";
  }
  return std::string("--db ") + path + " is on a network file system (" + name +
         "): SQLite's locks are unreliable there; keep the database on the daemon's local disk "
         "(only --data must be shared with the nodes)";
}

base::Status CheckDataDir(const std::string& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return base::Status::IOError("--data " + dir + ": cannot create it: " + ec.message());
  const std::string probe = base::UniqueTempPath((fs::path(dir) / ".write-check").string());
  const int fd = ::open(probe.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) {
    return base::Status::IOError("--data " + dir + ": cannot write there: " + std::strerror(errno));
  }
  const bool ok = ::write(fd, "x", 1) == 1 && ::fsync(fd) == 0;
  const int saved = errno;
  ::close(fd);
  ::unlink(probe.c_str());
  if (!ok) {
    return base::Status::IOError("--data " + dir +
                                 ": writing there failed: " + std::strerror(saved));
  }
  return base::Status::Ok();
}

namespace {

std::string HostName() {
  char buf[256] = {};
  if (gethostname(buf, sizeof buf - 1) != 0) return "localhost";
  return buf;
}

}  // namespace

base::Result<std::unique_ptr<executor::SlurmExecutor>> MakeSlurmExecutor(
    store::Store& store, const ExecutorFlags& f, const ExecutorContext& ctx) {
  executor::SlurmExecutorOptions o;
  o.slurm.partition = f.partition;
  o.slurm.account = f.account;
  o.slurm.time_limit = f.time_limit;
  o.slurm.max_jobs = f.max_jobs;
  if (!f.extra.empty()) {
    auto extra = slurm::SplitArguments(f.extra);
    if (!extra.ok()) {
      return base::Status::InvalidArgument("--slurm-extra: " + extra.status().message());
    }
    o.slurm.extra = *extra;
  }
  if (!f.setup.empty()) {
    auto setup = base::ReadWholeFile(f.setup);
    if (!setup.ok())
      return base::Status::InvalidArgument("--slurm-setup: " + setup.status().message());
    o.slurm.setup = *setup;
  }
  o.slurm.warn_before_end = std::chrono::seconds(static_cast<long>(f.warn_before_end_seconds));
  const fs::path data = fs::absolute(ctx.data);
  o.slurm.log_dir = f.log_dir.empty() ? (data / "slurm-logs").string() : f.log_dir;
  o.daemon_tag = executor::DaemonTag(ctx.db);

  std::string url = f.advertise;
  if (url.empty()) {
    const bool any = ctx.bind == "0.0.0.0" || ctx.bind == "::";
    url = "http://" + (any ? HostName() : ctx.bind) + ":" + std::to_string(ctx.port);
  }
  if (url.rfind("http://", 0) != 0) {
    return base::Status::InvalidArgument("--advertise " + url + ": write it as http://host:port");
  }
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  if (ec) return base::Status::IOError("cannot find this binary: " + ec.message());
  o.worker_argv = {
      self.string(), "worker",      "--server",    url,
      "--data",      data.string(), "--idle-exit", std::to_string(f.worker_idle_exit_seconds)};
  if (!ctx.token_file.empty()) {
    o.worker_argv.push_back("--token-file");
    o.worker_argv.push_back(fs::absolute(ctx.token_file).string());
  }
  if (ctx.checkpoint_seconds > 0) {
    o.worker_argv.push_back("--checkpoint-seconds");
    o.worker_argv.push_back(std::to_string(ctx.checkpoint_seconds));
  }
  GS_RETURN_IF_ERROR(slurm::ValidateOptions(o.slurm));
  return std::make_unique<executor::SlurmExecutor>(store, std::move(o));
}

namespace {

// The runner version that keys are made under (a test binary's fake runner) is the engine
// version its workers' manifests name; "" for the engine's own.
pool::RemoteOptions RemoteOptionsFor(std::string data) {
  pool::RemoteOptions o;
  o.data_dir = std::move(data);
  o.engine_version = graph::KeyNamespace();
  return o;
}

}  // namespace

DaemonApi::DaemonApi(store::Store& store, pool::WorkerPool& pool, pool::Fitter fitter,
                     std::string data)
    : store_(store),
      pool_(pool),
      remote_(
          store, std::move(fitter), RemoteOptionsFor(std::move(data)),
          [this] {
            pool_.Notify();
            Notify();
          },
          [](const std::string& line) { std::cerr << "grainsweep: " << line << std::endl; }) {}

DaemonApi::~DaemonApi() {
  StopExecutor();
  Stop();
}

void DaemonApi::Notify() {
  if (executor::SlurmExecutor* e = live_executor_.load()) e->Notify();
}

base::Status DaemonApi::Start(api::ApiOptions options, const ExecutorFlags* slurm,
                              ExecutorContext ctx) {
  options.remote = &remote_;
  options.notify = [this] { Notify(); };
  if (slurm != nullptr) {
    options.executor_state = [this]() -> nlohmann::json {
      executor::SlurmExecutor* e = live_executor_.load();
      // After the executor stopped: the state of one that knows nothing.
      return executor::SnapshotJson(e ? e->Snapshot() : executor::ExecutorSnapshot{});
    };
  }
  server_ = std::make_unique<api::ApiServer>(store_, &pool_, std::move(options));
  GS_RETURN_IF_ERROR(server_->Start());
  if (slurm == nullptr) return base::Status::Ok();
  ctx.port = server_->port();
  auto made = MakeSlurmExecutor(store_, *slurm, ctx);
  if (!made.ok()) return made.status();
  executor_ = std::move(*made);
  // Live before its first cycle, which may wait for a cluster that does not answer: the
  // health route shows that wait, and a Notify() meanwhile only asks for an early cycle.
  live_executor_.store(executor_.get());
  if (base::Status s = executor_->Start(); !s.ok()) {
    live_executor_.store(nullptr);
    return s;
  }
  return base::Status::Ok();
}

int DaemonApi::port() const {
  return server_ ? server_->port() : 0;
}

void DaemonApi::StopExecutor() {
  live_executor_.store(nullptr);
  if (executor_) executor_->Stop();
}

void DaemonApi::CancelPilots(double grace_seconds) {
  StopExecutor();
  if (!executor_) return;
  if (base::Status s = executor_->CancelPilots(); !s.ok()) {
    std::cerr << "grainsweep: cancelling the pilots: " << s.message() << std::endl;
    return;
  }
  const auto until = std::chrono::steady_clock::now() +
                     std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                         std::chrono::duration<double>(grace_seconds));
  while (std::chrono::steady_clock::now() < until) {
    auto running = store_.RunningOwners();
    bool any = false;
    if (running.ok()) {
      for (const auto& entry : *running) {
        if (entry.second.rfind("slurm:", 0) == 0) any = true;
      }
    }
    if (!any) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
}

void DaemonApi::Stop() {
  if (server_) server_->Stop();
}

}  // namespace gs::cli
