// A Slurm that answers from a table the test writes (slurm::SlurmClient): squeue lists
// `queue`, sbatch appends its pilots to it as PENDING (an array as JOBID_TASK), scancel records
// its ids (and marks them CANCELLED unless the test keeps them as they were), sbatch
// --test-only refuses with `refusal` when that is set. Each command fails with the message in
// `fail[command]` while it is set. Shared between the executor's thread and the test.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "base/thread_annotations.h"
#include "slurm/slurm.h"

namespace gs::testing {

struct FakeSlurm {
  struct Submission {
    std::string name;
    std::vector<std::string> argv;
    int count = 0;
  };
  base::Mutex mu;
  std::vector<slurm::QueueEntry> queue GS_GUARDED_BY(mu);
  std::vector<Submission> submissions GS_GUARDED_BY(mu);
  std::vector<std::vector<std::string>> cancels GS_GUARDED_BY(mu);  // one row per scancel
  std::map<std::string, std::string> fail GS_GUARDED_BY(mu);        // command → error message
  std::string refusal GS_GUARDED_BY(mu);  // what sbatch --test-only says, "" = accepted
  bool cancel_ends_pilots GS_GUARDED_BY(mu) = true;
  int next_id GS_GUARDED_BY(mu) = 100;

  // The state of `job_id` in the queue, "" when it is not listed.
  std::string StateOf(const std::string& job_id) {
    base::MutexLock lock(mu);
    for (const slurm::QueueEntry& e : queue) {
      if (e.job_id == job_id) return e.state;
    }
    return "";
  }
  void Set(const std::string& job_id, const std::string& state, const std::string& reason = "",
           std::int64_t elapsed_s = 0) {
    base::MutexLock lock(mu);
    for (slurm::QueueEntry& e : queue) {
      if (e.job_id != job_id) continue;
      e.state = state;
      e.reason = reason;
      e.elapsed_s = elapsed_s;
    }
  }
  std::vector<std::string> Ids() {
    base::MutexLock lock(mu);
    std::vector<std::string> ids;
    for (const slurm::QueueEntry& e : queue) ids.push_back(e.job_id);
    return ids;
  }
  int Submitted() {
    base::MutexLock lock(mu);
    int n = 0;
    for (const Submission& s : submissions) n += s.count;
    return n;
  }
  std::vector<std::string> Cancelled() {
    base::MutexLock lock(mu);
    std::vector<std::string> all;
    for (const auto& row : cancels) all.insert(all.end(), row.begin(), row.end());
    return all;
  }
};

class FakeSlurmClient final : public slurm::SlurmClient {
 public:
  FakeSlurmClient(FakeSlurm& slurm, slurm::SlurmOptions options)
      : slurm_(slurm), options_(std::move(options)) {}
  const slurm::SlurmOptions& options() const override { return options_; }

  base::Result<std::string> Submit(const std::string& job_name,
                                   const std::vector<std::string>& worker_argv,
                                   int count) override {
    base::MutexLock lock(slurm_.mu);
    if (auto it = slurm_.fail.find("sbatch"); it != slurm_.fail.end()) {
      return base::Status::IOError(it->second);
    }
    const std::string id = std::to_string(slurm_.next_id++);
    for (int k = 0; k < count; ++k) {
      slurm::QueueEntry e;
      e.job_id = count > 1 ? id + "_" + std::to_string(k) : id;
      e.state = "PENDING";
      e.reason = "Resources";
      e.name = job_name;
      slurm_.queue.push_back(e);
    }
    slurm_.submissions.push_back({job_name, worker_argv, count});
    return id;
  }
  base::Status TestSubmit(const std::string&, const std::vector<std::string>&) override {
    base::MutexLock lock(slurm_.mu);
    if (!slurm_.refusal.empty()) return base::Status::InvalidArgument(slurm_.refusal);
    if (auto it = slurm_.fail.find("sbatch"); it != slurm_.fail.end()) {
      return base::Status::NotFound(it->second);
    }
    return base::Status::Ok();
  }
  base::Result<std::vector<slurm::QueueEntry>> Queue() override {
    base::MutexLock lock(slurm_.mu);
    if (auto it = slurm_.fail.find("squeue"); it != slurm_.fail.end()) {
      return base::Status::IOError(it->second);
    }
    return slurm_.queue;
  }
  base::Status Cancel(const std::vector<std::string>& job_ids) override {
    base::MutexLock lock(slurm_.mu);
    if (auto it = slurm_.fail.find("scancel"); it != slurm_.fail.end()) {
      return base::Status::IOError(it->second);
    }
    slurm_.cancels.push_back(job_ids);
    if (!slurm_.cancel_ends_pilots) return base::Status::Ok();
    for (slurm::QueueEntry& e : slurm_.queue) {
      for (const std::string& id : job_ids) {
        if (e.job_id == id) e.state = "CANCELLED";
      }
    }
    return base::Status::Ok();
  }
  base::Result<std::vector<slurm::AccountingEntry>> Accounting(
      const std::vector<std::string>&) override {
    return base::Status::FailedPrecondition("Slurm accounting is not enabled on this cluster");
  }

 private:
  FakeSlurm& slurm_;
  slurm::SlurmOptions options_;
};

}  // namespace gs::testing
