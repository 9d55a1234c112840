#include "slurm/slurm.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cstring>

#include "base/durable_file.h"

namespace gs::slurm {
namespace {

std::vector<std::string_view> Split(std::string_view text, char sep) {
  std::vector<std::string_view> parts;
  for (std::size_t start = 0;;) {
    const std::size_t end = text.find(sep, start);
    parts.push_back(text.substr(start, end == std::string_view::npos ? end : end - start));
    if (end == std::string_view::npos) return parts;
    start = end + 1;
  }
}

std::string_view Trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t' || s.front() == '\r'))
    s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r'))
    s.remove_suffix(1);
  return s;
}

std::optional<std::int64_t> Integer(std::string_view s) {
  std::int64_t v = 0;
  if (s.empty()) return std::nullopt;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || end != s.data() + s.size() || v < 0) return std::nullopt;
  return v;
}

// The state's first word: sacct prints "CANCELLED by 0".
std::string_view StateWord(std::string_view state) {
  state = Trim(state);
  return state.substr(0, state.find(' '));
}

bool SafeValue(const std::string& v) {
  return v.empty() || (v.front() != '-' && v.find_first_of(" \t\n\r") == std::string::npos);
}

// A command's own words on one line: its non-empty lines trimmed and joined by "; ".
std::string Words(const CommandOutput& o) {
  std::string words;
  for (std::string_view line : Split(o.err.empty() ? o.out : o.err, '\n')) {
    line = Trim(line);
    if (line.empty()) continue;
    if (!words.empty()) words += "; ";
    words += line;
  }
  if (words.size() > 500) words.resize(500);
  return words.empty() ? "exit status " + std::to_string(o.exit_code) : words;
}

// "FLAG: 'VALUE' WHAT", appended piecewise: GCC 12 misreports "'" + string as overlapping.
std::string Quoted(const char* flag, const std::string& value, const char* what) {
  std::string m = flag;
  m.append(": '").append(value).append("' ").append(what);
  return m;
}

}  // namespace

std::optional<std::int64_t> ParseTimeLimit(std::string_view text) {
  text = Trim(text);
  std::int64_t days = 0;
  std::string_view rest = text;
  const std::size_t dash = text.find('-');
  if (dash != std::string_view::npos) {
    const auto d = Integer(text.substr(0, dash));
    if (!d) return std::nullopt;
    days = *d;
    rest = text.substr(dash + 1);
  }
  std::vector<std::int64_t> f;
  for (std::string_view p : Split(rest, ':')) {
    const auto v = Integer(p);
    if (!v) return std::nullopt;
    f.push_back(*v);
  }
  std::int64_t s = 0;
  if (dash != std::string_view::npos) {  // D-H, D-H:M, D-H:M:S
    if (f.size() > 3) return std::nullopt;
    const std::int64_t h = f[0], m = f.size() > 1 ? f[1] : 0, sec = f.size() > 2 ? f[2] : 0;
    s = ((days * 24 + h) * 60 + m) * 60 + sec;
  } else if (f.size() == 1) {  // M
    s = f[0] * 60;
  } else if (f.size() == 2) {  // M:S
    s = f[0] * 60 + f[1];
  } else if (f.size() == 3) {  // H:M:S
    s = (f[0] * 60 + f[1]) * 60 + f[2];
  } else {
    return std::nullopt;
  }
  return s;
}

base::Result<std::vector<std::string>> SplitArguments(std::string_view text) {
  std::vector<std::string> args;
  std::string cur;
  bool in_word = false;
  char quote = 0;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (quote == '\'') {
      if (c == '\'') {
        quote = 0;
      } else {
        cur += c;
      }
    } else if (quote == '"') {
      if (c == '"') {
        quote = 0;
      } else if (c == '\\' && i + 1 < text.size() &&
                 std::string_view("\"\\$`").find(text[i + 1]) != std::string_view::npos) {
        cur += text[++i];
      } else {
        cur += c;
      }
    } else if (c == '\'' || c == '"') {
      quote = c;
      in_word = true;
    } else if (c == '\\' && i + 1 < text.size()) {
      cur += text[++i];
      in_word = true;
    } else if (c == ' ' || c == '\t' || c == '\n') {
      if (in_word) args.push_back(std::move(cur));
      cur.clear();
      in_word = false;
    } else {
      cur += c;
      in_word = true;
    }
  }
  if (quote != 0) {
    return base::Status::InvalidArgument(std::string("--slurm-extra: unterminated ") +
                                         (quote == '"' ? "double" : "single") + " quote");
  }
  if (in_word) args.push_back(std::move(cur));
  return args;
}

base::Status ValidateOptions(const SlurmOptions& o) {
  if (!SafeValue(o.partition)) {
    return base::Status::InvalidArgument(Quoted(
        "--slurm-partition", o.partition, "is not a partition name (no spaces, no leading '-')"));
  }
  if (!SafeValue(o.account)) {
    return base::Status::InvalidArgument(
        Quoted("--slurm-account", o.account, "is not an account name (no spaces, no leading '-')"));
  }
  for (const auto& [flag, value] :
       {std::pair<const char*, const std::string&>{"--slurm-mem", o.mem},
        {"--slurm-qos", o.qos},
        {"--slurm-constraint", o.constraint},
        {"--slurm-gres", o.gres}}) {
    if (!SafeValue(value)) {
      return base::Status::InvalidArgument(
          Quoted(flag, value, "is not one word for sbatch (no spaces, no leading '-')"));
    }
  }
  if (o.cpus_per_pilot < 1 || o.cpus_per_pilot > 4096) {
    return base::Status::InvalidArgument("--slurm-cpus-per-pilot: must be an integer in 1..4096");
  }
  if (!o.time_limit.empty()) {
    const auto s = ParseTimeLimit(o.time_limit);
    if (!s || *s <= 0) {
      return base::Status::InvalidArgument(Quoted(
          "--slurm-time", o.time_limit,
          "is not a Slurm time limit (minutes, MM:SS, HH:MM:SS, D-HH, D-HH:MM or D-HH:MM:SS)"));
    }
    if (*s <= o.warn_before_end.count()) {
      return base::Status::InvalidArgument(
          "--slurm-time: " + o.time_limit + " leaves no time to work: a pilot is warned " +
          std::to_string(o.warn_before_end.count()) + " s before its limit to checkpoint");
    }
  }
  if (o.max_jobs < 1 || o.max_jobs > 100000) {
    return base::Status::InvalidArgument("--slurm-max-jobs: must be an integer in 1..100000");
  }
  if (o.warn_before_end.count() < 10 || o.warn_before_end.count() > 65535) {
    return base::Status::InvalidArgument("the time-limit warning must lie in 10..65535 s");
  }
  for (const std::string& a : o.extra) {
    if (a == "--wrap" || a.rfind("--wrap=", 0) == 0) {
      return base::Status::InvalidArgument(
          "--slurm-extra: --wrap cannot be given: a pilot runs grainsweep's batch script (lines "
          "to run before the worker go in --slurm-setup FILE)");
    }
    for (const char* owned :
         {"--parsable", "--job-name", "-J", "--output", "-o", "--signal", "--array", "-a"}) {
      const std::string flag = owned;
      if (a == flag || a.rfind(flag + "=", 0) == 0) {
        return base::Status::InvalidArgument("--slurm-extra: " + flag +
                                             " is set by grainsweep itself and cannot be given");
      }
    }
  }
  if (o.log_dir.empty()) return base::Status::InvalidArgument("no directory for the pilots' logs");
  return base::Status::Ok();
}

std::string PilotPrefix(std::string_view daemon_tag) {
  return "gs-" + std::string(daemon_tag) + "-c";
}

std::string PilotName(std::string_view daemon_tag, std::int64_t campaign_id) {
  return PilotPrefix(daemon_tag) + std::to_string(campaign_id);
}

std::optional<std::int64_t> CampaignOfPilot(std::string_view daemon_tag, std::string_view name) {
  const std::string prefix = PilotPrefix(daemon_tag);
  if (name.substr(0, prefix.size()) != prefix) return std::nullopt;
  return Integer(name.substr(prefix.size()));
}

std::string PilotScript(const std::vector<std::string>& worker_argv, std::string_view setup) {
  std::string script =
      "#!/bin/bash\n"
      "# A grainsweep pilot, written again by the daemon at each submission; the sbatch options\n"
      "# are on sbatch's command line, not here.\n";
  script += setup;
  if (!setup.empty() && setup.back() != '\n') script += '\n';
  script += "exec " + CommandLine(worker_argv) + "\n";
  return script;
}

std::string PilotScriptPath(const SlurmOptions& o, const std::string& job_name) {
  return o.log_dir + "/" + job_name + ".sh";
}

base::Status WritePilotScript(const std::string& path, std::string_view text) {
  const std::string tmp = base::UniqueTempPath(path);
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0700);
  if (fd < 0) {
    return base::Status::IOError("cannot create the pilot script " + tmp + ": " +
                                 std::strerror(errno));
  }
  bool ok = ::fchmod(fd, 0700) == 0;  // exactly 0700, whatever the umask
  for (std::size_t off = 0; ok && off < text.size();) {
    const ssize_t n = ::write(fd, text.data() + off, text.size() - off);
    if (n < 0 && errno == EINTR) continue;
    ok = n > 0;
    if (ok) off += static_cast<std::size_t>(n);
  }
  const int saved = errno;
  ::close(fd);
  if (!ok) {
    ::unlink(tmp.c_str());
    return base::Status::IOError("cannot write the pilot script " + tmp + ": " +
                                 std::strerror(saved));
  }
  base::Status renamed = base::RenameDurably(tmp, path);
  if (!renamed.ok()) ::unlink(tmp.c_str());
  return renamed;
}

std::vector<std::string> SbatchArgv(const SlurmOptions& o, const std::string& job_name,
                                    const std::string& script_path, int count) {
  std::vector<std::string> argv = {
      "sbatch",
      "--parsable",
      "--job-name=" + job_name,
      "--requeue",
      "--signal=B:USR1@" + std::to_string(o.warn_before_end.count()),
      "--output=" + o.log_dir + (count > 1 ? "/%x-%A_%a.out" : "/%x-%j.out"),
  };
  if (!o.partition.empty()) argv.push_back("--partition=" + o.partition);
  if (!o.account.empty()) argv.push_back("--account=" + o.account);
  if (!o.time_limit.empty()) argv.push_back("--time=" + o.time_limit);
  if (!o.mem.empty()) argv.push_back("--mem=" + o.mem);
  if (!o.qos.empty()) argv.push_back("--qos=" + o.qos);
  if (!o.constraint.empty()) argv.push_back("--constraint=" + o.constraint);
  if (!o.gres.empty()) argv.push_back("--gres=" + o.gres);
  if (o.exclusive) {
    argv.push_back("--exclusive");
  } else if (o.cpus_per_pilot > 1) {
    argv.push_back("--cpus-per-task=" + std::to_string(o.cpus_per_pilot));
  }
  if (count > 1) {
    argv.push_back("--array=0-" + std::to_string(count - 1) + "%" + std::to_string(count));
  }
  argv.insert(argv.end(), o.extra.begin(), o.extra.end());
  argv.push_back(script_path);
  return argv;
}

base::Result<std::string> ParseSbatch(const CommandOutput& output) {
  if (output.exit_code != 0) {
    return base::Status::IOError("sbatch refused the pilot: " + Words(output));
  }
  std::string_view id = Trim(output.out);
  if (const std::size_t nl = id.find('\n'); nl != std::string_view::npos)
    id = Trim(id.substr(0, nl));
  id = id.substr(0, id.find(';'));
  if (!Integer(id)) {
    return base::Status::IOError(
        Quoted("sbatch", std::string(Trim(output.out)), "is not a job id"));
  }
  return std::string(id);
}

std::vector<std::string> SqueueArgv() {
  return {"squeue", "--me", "-h", "-r", "-o", "%i|%T|%r|%M|%j|%N"};
}

base::Result<std::vector<QueueEntry>> ParseSqueue(const CommandOutput& output) {
  if (output.exit_code != 0) {
    return base::Status::IOError("squeue failed: " + Words(output));
  }
  std::vector<QueueEntry> entries;
  for (std::string_view line : Split(output.out, '\n')) {
    line = Trim(line);
    if (line.empty()) continue;
    const std::vector<std::string_view> f = Split(line, '|');
    if (f.size() < 6) {
      return base::Status::IOError(
          Quoted("squeue", std::string(line.substr(0, 200)), "is not a line of 6 fields"));
    }
    QueueEntry e;
    e.job_id = std::string(f[0]);
    e.state = std::string(f[1]);
    e.reason = std::string(f[2]);
    // %M: "0:00" pending, "M:SS", "H:MM:SS", "D-HH:MM:SS"; "INVALID" counts as not started.
    e.elapsed_s = ParseTimeLimit(f[3]).value_or(0);
    std::string name(f[4]);  // a name holding '|' spans several fields
    for (std::size_t k = 5; k + 1 < f.size(); ++k) name.append(1, '|').append(f[k]);
    e.name = std::move(name);
    e.node = std::string(f.back());
    if (e.node == "(null)" || e.node == "n/a") e.node.clear();
    entries.push_back(std::move(e));
  }
  return entries;
}

std::vector<std::string> SacctArgv(const std::vector<std::string>& job_ids) {
  std::string list;
  for (const std::string& id : job_ids) list += (list.empty() ? "" : ",") + id;
  return {"sacct", "-n", "-P", "-X", "-j", list, "-o", "JobID,State,ExitCode"};
}

base::Result<std::vector<AccountingEntry>> ParseSacct(const CommandOutput& output) {
  if (output.exit_code != 0) {
    const std::string words = Words(output);
    if (words.find("accounting storage is disabled") != std::string::npos) {
      return base::Status::FailedPrecondition("Slurm accounting is not enabled on this cluster");
    }
    return base::Status::IOError("sacct failed: " + words);
  }
  std::vector<AccountingEntry> entries;
  for (std::string_view line : Split(output.out, '\n')) {
    line = Trim(line);
    if (line.empty()) continue;
    const std::vector<std::string_view> f = Split(line, '|');
    if (f.size() != 3) {
      return base::Status::IOError(
          Quoted("sacct", std::string(line.substr(0, 200)), "is not a line of 3 fields"));
    }
    entries.push_back({std::string(f[0]), std::string(f[1]), std::string(f[2])});
  }
  return entries;
}

Phase PhaseOf(std::string_view state) {
  static constexpr std::array<std::string_view, 8> kPending = {
      "PENDING",     "CONFIGURING", "REQUEUED", "REQUEUE_HOLD",
      "REQUEUE_FED", "PREEMPTED",   "RESIZING", "RESV_DEL_HOLD"};
  static constexpr std::array<std::string_view, 6> kRunning = {
      "RUNNING", "COMPLETING", "SIGNALING", "STAGE_OUT", "SUSPENDED", "STOPPED"};
  static constexpr std::array<std::string_view, 10> kEnded = {
      "COMPLETED",     "FAILED",    "CANCELLED", "TIMEOUT", "NODE_FAIL",
      "OUT_OF_MEMORY", "BOOT_FAIL", "DEADLINE",  "REVOKED", "SPECIAL_EXIT"};
  const std::string_view w = StateWord(state);
  auto in = [&](const auto& list) { return std::find(list.begin(), list.end(), w) != list.end(); };
  if (in(kPending)) return Phase::kPending;
  if (in(kRunning)) return Phase::kRunning;
  if (in(kEnded)) return Phase::kEnded;
  return Phase::kUnknown;
}

std::string EndReason(std::string_view state, std::string_view exit_code) {
  const std::string_view w = StateWord(state);
  if (w == "COMPLETED") return "";
  if (w == "TIMEOUT") return "the Slurm job reached its time limit";
  if (w == "NODE_FAIL") return "the Slurm job's node failed";
  if (w == "OUT_OF_MEMORY") return "the Slurm job ran out of memory";
  if (w == "CANCELLED") return "the Slurm job was cancelled";
  if (w == "BOOT_FAIL") return "the Slurm job's node failed to boot";
  if (w == "DEADLINE") return "the Slurm job missed its deadline";
  if (w == "PREEMPTED") return "the Slurm job was preempted";
  std::string why = "the Slurm job ended in state " + std::string(w);
  if (!exit_code.empty()) why += " (exit code " + std::string(exit_code) + ")";
  return why;
}

base::Status ParseTestOnly(const CommandOutput& output) {
  // --test-only says where and when the job would start on stderr, exit status 0.
  if (output.exit_code == 0) return base::Status::Ok();
  const std::string words = Words(output);
  for (const char* unreachable : {"Unable to contact slurm controller", "Socket timed out",
                                  "connect failure", "temporarily unable", "Zero Bytes were"}) {
    if (words.find(unreachable) != std::string::npos) {
      return base::Status::IOError("sbatch --test-only: " + words);
    }
  }
  return base::Status::InvalidArgument(words);
}

std::string FlagOfRefusal(std::string_view words) {
  std::string w(words);
  std::transform(w.begin(), w.end(), w.begin(), [](unsigned char c) { return std::tolower(c); });
  static constexpr std::pair<std::string_view, std::string_view> kFlags[] = {
      {"account", "--slurm-account"},
      {"partition", "--slurm-partition"},
      {"qos", "--slurm-qos"},
      {"time limit", "--slurm-time"},
      {"gres", "--slurm-gres"},
      {"generic resource", "--slurm-gres"},
      {"feature", "--slurm-constraint"},
      {"constraint", "--slurm-constraint"},
      {"memory", "--slurm-mem"},
      {"cpu", "--slurm-cpus-per-pilot"},
      {"node configuration", "--slurm-cpus-per-pilot"}};
  for (const auto& [word, flag] : kFlags) {
    if (w.find(word) != std::string::npos) return std::string(flag);
  }
  return "";
}

base::Result<std::string> CommandSlurmClient::Submit(const std::string& job_name,
                                                     const std::vector<std::string>& worker_argv,
                                                     int count) {
  const std::string script = PilotScriptPath(options_, job_name);
  GS_RETURN_IF_ERROR(WritePilotScript(script, PilotScript(worker_argv, options_.setup)));
  auto out = RunCommand(SbatchArgv(options_, job_name, script, count), options_.command_deadline);
  if (!out.ok()) return out.status();
  return ParseSbatch(*out);
}

base::Status CommandSlurmClient::TestSubmit(const std::string& job_name,
                                            const std::vector<std::string>& worker_argv) {
  const std::string script = PilotScriptPath(options_, job_name);
  GS_RETURN_IF_ERROR(WritePilotScript(script, PilotScript(worker_argv, options_.setup)));
  std::vector<std::string> argv = SbatchArgv(options_, job_name, script);
  argv.insert(argv.begin() + 1, "--test-only");
  // At start-up, before serve says it listens: a controller that answers says yes or no within
  // a second, and one that does not answer is no refusal (the executor retries), so waiting the
  // whole command deadline for it would only delay the start.
  constexpr std::chrono::milliseconds kTestOnlyDeadline{5000};
  auto out = RunCommand(argv, std::min(options_.command_deadline, kTestOnlyDeadline));
  ::unlink(script.c_str());
  if (!out.ok()) return out.status();
  return ParseTestOnly(*out);
}

base::Result<std::vector<QueueEntry>> CommandSlurmClient::Queue() {
  auto out = RunCommand(SqueueArgv(), options_.command_deadline);
  if (!out.ok()) return out.status();
  return ParseSqueue(*out);
}

base::Status CommandSlurmClient::Cancel(const std::vector<std::string>& job_ids) {
  if (job_ids.empty()) return base::Status::Ok();
  std::vector<std::string> argv = {"scancel"};
  argv.insert(argv.end(), job_ids.begin(), job_ids.end());
  auto out = RunCommand(argv, options_.command_deadline);
  if (!out.ok()) return out.status();
  // scancel of a job that has just ended says "Invalid job id"; that job is gone either way.
  if (out->exit_code != 0 && out->err.find("Invalid job id") == std::string::npos) {
    return base::Status::IOError("scancel failed: " + Words(*out));
  }
  return base::Status::Ok();
}

base::Result<std::vector<AccountingEntry>> CommandSlurmClient::Accounting(
    const std::vector<std::string>& job_ids) {
  if (job_ids.empty()) return std::vector<AccountingEntry>{};
  auto out = RunCommand(SacctArgv(job_ids), options_.command_deadline);
  if (!out.ok()) return out.status();
  return ParseSacct(*out);
}

}  // namespace gs::slurm
