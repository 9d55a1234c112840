// Runs an external program (sbatch, squeue, scancel, sacct) with a deadline and captures what it
// says. The program is looked up on PATH; its standard input is /dev/null.
//
// A program that does not finish in time is killed (SIGKILL to its process group) and the run
// is a kIOError saying so: a slow or unreachable controller never stalls the caller for longer
// than the deadline. A program that cannot be started is a kNotFound naming it. Otherwise the
// result holds the exit status, whatever it is: callers decide what a non-zero status means.
#pragma once

#include <chrono>
#include <string>
#include <string_view>
#include <vector>

#include "base/status.h"

namespace gs::slurm {

struct CommandOutput {
  int exit_code = 0;  // 128 + signal number when the program was killed by a signal
  std::string out, err;
};

base::Result<CommandOutput> RunCommand(const std::vector<std::string>& argv,
                                       std::chrono::milliseconds deadline);

// `text` as one word that a POSIX shell reads back byte for byte, with no expansion of any kind:
// as it is when it holds only letters, digits and `_-./:,+@` (and is not empty), otherwise
// single-quoted with each `'` written as `'\''`. The one place where anything meant for a shell
// is quoted.
std::string ShellQuote(std::string_view text);

// The words of `argv`, each ShellQuote()d, joined by spaces: a command line a shell runs as
// `argv` itself (the pilot's batch script), and that log lines and error messages show.
std::string CommandLine(const std::vector<std::string>& argv);

}  // namespace gs::slurm
