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
#include <vector>

#include "base/status.h"

namespace gs::slurm {

struct CommandOutput {
  int exit_code = 0;  // 128 + signal number when the program was killed by a signal
  std::string out, err;
};

base::Result<CommandOutput> RunCommand(const std::vector<std::string>& argv,
                                       std::chrono::milliseconds deadline);

// "sbatch --parsable ..." with shell-like quoting, for log lines and error messages.
std::string CommandLine(const std::vector<std::string>& argv);

}  // namespace gs::slurm
