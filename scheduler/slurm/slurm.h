// What grainsweep says to Slurm and reads back: the batch script and the sbatch line of a pilot,
// one squeue call for
// every pilot of a daemon, sacct where accounting exists, and what their states mean. No
// database and no HTTP: the executor (which decides when to submit, give back and cancel) sits
// above this; the commands themselves run through slurm/command.h with a deadline.
//
// Rules learnt from other workflow systems' Slurm backends, kept here:
// * One squeue (and at most one sacct) call for all of a daemon's pilots, found by job name
//   (`gs-<tag>-c<campaign>`), never one call per job.
// * An answer that is missing, late or an error means "unknown", never "failed": only a state
//   that Slurm reports makes a pilot pending, running or ended.
// * PREEMPTED, REQUEUED, REQUEUE_HOLD, REQUEUE_FED and RESIZING mean the pilot will run again:
//   pending, not ended. Array tasks are named `JOBID_TASKID`, and acted on by that name.
// * sacct's text output (-P) is read, not --json, whose exit codes are wrong in Slurm 22.05.
// * A pilot is a batch script file, `<log_dir>/<job name>.sh`, written (atomically, mode 0700) at
//   each submission: `#!/bin/bash`, the --slurm-setup lines, then `exec` of the worker's argv,
//   every word through ShellQuote(). No `--wrap`, no `#SBATCH` lines: sbatch's options are all on
//   its command line. What an operator passes (--data, paths with `[ ] { } * $ '`) reaches the
//   worker byte for byte.
// * The time limit's warning goes to the batch shell (`--signal=B:USR1@T`); the pilot's batch
//   script `exec`s the worker, so the worker itself gets it.
#pragma once

#include <chrono>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "base/status.h"
#include "slurm/command.h"

namespace gs::slurm {

struct SlurmOptions {
  std::string partition;   // --partition; "" = the cluster's default
  std::string account;     // --account; ""  = none
  std::string time_limit;  // --time in Slurm's syntax ("02:00:00", "1-0", "90"); "" = default
  std::string mem;         // --mem of a pilot ("4G", "500M"); "" = the partition's default
  std::string qos;         // --qos; "" = none
  std::string constraint;  // --constraint (node features, "skylake&ib"); "" = none
  std::string gres;        // --gres ("gpu:1"); "" = none
  int cpus_per_pilot = 1;  // --cpus-per-task: the worker loops of one pilot
  bool exclusive = false;  // --exclusive: whole nodes, a loop per CPU of the allocation
  int max_jobs = 16;       // pilots queued or running at once for one daemon
  std::vector<std::string> extra;             // more sbatch arguments, as given (--slurm-extra)
  std::chrono::seconds warn_before_end{120};  // USR1 this long before the time limit
  std::string log_dir;  // each pilot's script (<log_dir>/<name>.sh) and output (<name>-<id>.out)
  std::string setup;    // shell lines the pilot runs before the worker, verbatim (--slurm-setup)
  std::chrono::milliseconds command_deadline{30000};  // per sbatch/squeue/scancel/sacct call
};

// Checks every option; the message names the flag (e.g. "--slurm-time: ...").
base::Status ValidateOptions(const SlurmOptions& options);

// Seconds of a Slurm time limit: "M", "M:S", "H:M:S", "D-H", "D-H:M", "D-H:M:S"; nullopt when it
// is not one of those ("UNLIMITED", "INFINITE" are nullopt too: no limit).
std::optional<std::int64_t> ParseTimeLimit(std::string_view text);

// --slurm-extra "..." split into arguments like a POSIX shell would (quotes, backslashes; no
// expansion). An unterminated quote is an error.
base::Result<std::vector<std::string>> SplitArguments(std::string_view text);

// The job name of a daemon's pilots for one campaign, and the prefix of all of them.
std::string PilotName(std::string_view daemon_tag, std::int64_t campaign_id);
std::string PilotPrefix(std::string_view daemon_tag);
// The campaign of a pilot's job name; nullopt when the name is not one of this daemon's.
std::optional<std::int64_t> CampaignOfPilot(std::string_view daemon_tag, std::string_view name);

// The batch script of a pilot: `#!/bin/bash`, `setup` (a newline added if it lacks one), then
// `exec` of `worker_argv` (whose first word is the program, not an option of exec).
std::string PilotScript(const std::vector<std::string>& worker_argv, std::string_view setup);
// Where the pilots of `job_name` find their script: beside their output files.
std::string PilotScriptPath(const SlurmOptions& options, const std::string& job_name);
// `text` at `path`, mode 0700, through a temporary file and a rename: sbatch (which copies the
// script when it submits) reads the old script or the whole new one, never a part.
base::Status WritePilotScript(const std::string& path, std::string_view text);

// sbatch --parsable for `count` pilots of one name (an array with a throttle of `count` when
// count > 1), each running the batch script at `script_path`.
std::vector<std::string> SbatchArgv(const SlurmOptions& options, const std::string& job_name,
                                    const std::string& script_path, int count = 1);
// The job id that `sbatch --parsable` printed ("123" or "123;cluster" → "123"); an error
// with sbatch's own words otherwise.
base::Result<std::string> ParseSbatch(const CommandOutput& output);

struct QueueEntry {
  std::string job_id;          // "123", or "123_4" for an array task
  std::string state;           // PENDING, RUNNING, ... as squeue prints it
  std::string reason;          // squeue's %r
  std::int64_t elapsed_s = 0;  // squeue's %M: how long it has run (0 while pending)
  std::string name;
  std::string node;  // "" while pending
};
// squeue -h -r for this user, one line per job or array task: id|state|reason|elapsed|name|node.
std::vector<std::string> SqueueArgv();
base::Result<std::vector<QueueEntry>> ParseSqueue(const CommandOutput& output);

struct AccountingEntry {
  std::string job_id, state, exit_code;  // "FAILED", "3:0"
};
// sacct -n -P -X -j ids -o JobID,State,ExitCode. kFailedPrecondition when accounting is off.
std::vector<std::string> SacctArgv(const std::vector<std::string>& job_ids);
base::Result<std::vector<AccountingEntry>> ParseSacct(const CommandOutput& output);

enum class Phase { kPending, kRunning, kEnded, kUnknown };
Phase PhaseOf(std::string_view state);
// Why a pilot ended without finishing its job, in words, from a Slurm state ("TIMEOUT" → "the
// Slurm job reached its time limit"); "" for COMPLETED.
std::string EndReason(std::string_view state, std::string_view exit_code = "");

// What `sbatch --test-only` answered: Ok when it would take the job; kInvalidArgument with
// sbatch's words when it refuses the options; kIOError when the controller could not be asked
// (a refusal of nothing: the options are judged later, by the pilots' own submission).
base::Status ParseTestOnly(const CommandOutput& output);

// The flag of ours that Slurm's refusal of a pilot's options (sbatch's own words) points at
// ("invalid partition" → "--slurm-partition"); "" when the words name none of them.
std::string FlagOfRefusal(std::string_view words);

// The Slurm commands, behind an interface: CommandSlurmClient runs the programs; tests hold a
// fake that answers from tables.
class SlurmClient {
 public:
  virtual ~SlurmClient() = default;
  virtual const SlurmOptions& options() const = 0;
  // Writes the pilot script of `job_name` (PilotScriptPath) for `worker_argv`, then sbatch.
  virtual base::Result<std::string> Submit(const std::string& job_name,
                                           const std::vector<std::string>& worker_argv,
                                           int count = 1) = 0;
  // `sbatch --test-only` with a pilot's options: what Slurm thinks of them, nothing submitted.
  // kInvalidArgument with Slurm's words when it refuses them; kNotFound without sbatch.
  virtual base::Status TestSubmit(const std::string& job_name,
                                  const std::vector<std::string>& worker_argv) = 0;
  virtual base::Result<std::vector<QueueEntry>> Queue() = 0;
  virtual base::Status Cancel(const std::vector<std::string>& job_ids) = 0;
  virtual base::Result<std::vector<AccountingEntry>> Accounting(
      const std::vector<std::string>& job_ids) = 0;
};

// The commands themselves, each with the options' deadline.
class CommandSlurmClient final : public SlurmClient {
 public:
  explicit CommandSlurmClient(SlurmOptions options) : options_(std::move(options)) {}
  const SlurmOptions& options() const override { return options_; }
  base::Result<std::string> Submit(const std::string& job_name,
                                   const std::vector<std::string>& worker_argv,
                                   int count = 1) override;
  base::Status TestSubmit(const std::string& job_name,
                          const std::vector<std::string>& worker_argv) override;
  base::Result<std::vector<QueueEntry>> Queue() override;
  base::Status Cancel(const std::vector<std::string>& job_ids) override;
  base::Result<std::vector<AccountingEntry>> Accounting(
      const std::vector<std::string>& job_ids) override;

 private:
  SlurmOptions options_;
};

}  // namespace gs::slurm
