// Events and metrics: the append-only event log every state change writes to, and the counts
// and queue views that monitoring and executors poll.
#include "store/store.h"
#include "store/store_internal.h"

namespace gs::store {

base::Status AddEvent(Store::Connection& c, double at, std::optional<std::int64_t> job_id,
                      std::optional<std::int64_t> campaign_id, const char* from, const char* to,
                      const std::string& reason, const std::string& owner) {
  Stmt s(c,
         "INSERT INTO events (at, job_id, campaign_id, from_state, to_state, reason, owner) "
         "VALUES (?, ?, ?, ?, ?, ?, ?)");
  s.Bind(at).Bind(job_id).Bind(campaign_id);
  if (from) {
    s.Bind(from);
  } else {
    s.Null();
  }
  s.Bind(to).Bind(reason);
  if (owner.empty()) {
    s.Null();
  } else {
    s.Bind(owner);
  }
  return s.Run();
}

namespace {

#define GS_EVENT_COLUMNS \
  "e.id, e.at, e.job_id, e.campaign_id, e.from_state, e.to_state, e.reason, e.owner"

// The columns in the order of GS_EVENT_COLUMNS, which is Event's.
Event ReadEvent(const Stmt& q) {
  return Event{q.Int(0),  q.Real(1), q.OptInt(2), q.OptInt(3),
               q.Text(4), q.Text(5), q.Text(6),   q.Text(7)};
}

}  // namespace

base::Result<std::vector<Event>> Store::JobEvents(std::int64_t job_id) {
  return impl_->Read([&](Connection& c) {
    Stmt q(c, "SELECT " GS_EVENT_COLUMNS " FROM events e WHERE e.job_id = ? ORDER BY e.id");
    return q.Bind(job_id).Rows(ReadEvent);
  });
}

base::Result<std::vector<Event>> Store::CampaignEvents(std::int64_t campaign_id,
                                                       std::int64_t limit) {
  return impl_->Read([&](Connection& c) {
    Stmt q(c, "SELECT " GS_EVENT_COLUMNS
              " FROM events e WHERE e.campaign_id = ? ORDER BY e.id DESC LIMIT ?");
    return q.Bind(campaign_id).Bind(limit).Rows(ReadEvent);
  });
}

base::Result<std::vector<Event>> Store::CampaignNotices(std::int64_t campaign_id,
                                                        std::int64_t limit) {
  return impl_->Read([&](Connection& c) {
    Stmt q(c, "SELECT " GS_EVENT_COLUMNS
              " FROM events e INDEXED BY events_notices WHERE e.to_state = 'notice' AND "
              "EXISTS (SELECT 1 FROM campaign_jobs cj WHERE cj.campaign_id = ? "
              "AND cj.job_id = e.job_id) ORDER BY e.id DESC LIMIT ?");
    return q.Bind(campaign_id).Bind(limit).Rows(ReadEvent);
  });
}

// ---------------------------------------------------------------------------------------------
// Metrics

base::Result<JobCounts> Store::CountAllJobs() {
  return impl_->Read([&](Connection& c) -> base::Result<JobCounts> {
    JobCounts out;
    Stmt q(c, "SELECT state, COUNT(*) FROM jobs GROUP BY state");
    while (q.Step()) AddToCounts(out, q.Text(0), q.Int(1));
    GS_RETURN_IF_ERROR(q.status());
    return out;
  });
}

base::Result<std::int64_t> Store::QueueDepth() {
  return impl_->Read([&](Connection& c) {
    Stmt q(c,
           "SELECT (SELECT COUNT(*) FROM jobs WHERE state = 'pending' AND kind = 'prep') + "
           "(SELECT COUNT(*) FROM jobs p JOIN jobs s INDEXED BY jobs_by_prep_state "
           "ON s.prep_job_id = p.id AND s.state = 'pending' "
           "WHERE p.kind = 'prep' AND p.state = 'done')");
    return q.IntOr(0);
  });
}

base::Result<std::vector<CampaignQueue>> Store::QueueByCampaign() {
  return impl_->Read([&](Connection& c) {
    Stmt q(
        c,
        "SELECT cj.campaign_id, "
        "SUM(j.state = 'pending' AND (j.kind = 'prep' OR EXISTS (SELECT 1 FROM jobs p "
        "WHERE p.id = j.prep_job_id AND p.state = 'done'))), "
        "SUM(j.state = 'running'), (SELECT cancelled FROM campaigns WHERE id = cj.campaign_id) "
        "FROM campaign_jobs cj JOIN jobs j ON j.id = cj.job_id "
        "WHERE j.state IN ('pending', 'running') GROUP BY cj.campaign_id ORDER BY cj.campaign_id");
    return q.Rows([](const Stmt& r) {
      return CampaignQueue{r.Int(0), r.Int(1), r.Int(2), r.Int(3) != 0};
    });
  });
}

base::Result<std::vector<std::pair<std::int64_t, std::string>>> Store::RunningOwners() {
  return impl_->Read([&](Connection& c) {
    Stmt q(c, "SELECT id, lease_owner FROM jobs WHERE state = 'running' ORDER BY id");
    return q.Rows([](const Stmt& r) { return std::make_pair(r.Int(0), r.Text(1)); });
  });
}

base::Result<double> Store::TotalStepsPerSecond() {
  return impl_->Read([&](Connection& c) -> base::Result<double> {
    Stmt q(c, "SELECT TOTAL(steps_per_s) FROM jobs WHERE state = 'running'");
    const double out = q.Step() ? q.Real(0) : 0;
    GS_RETURN_IF_ERROR(q.status());
    return out;
  });
}

}  // namespace gs::store
