#include "runner/runner.h"

#include <chrono>
#include <cmath>
#include <filesystem>

#include "base/durable_file.h"
#include "dem/protocol.h"
#include "runner/job_output.h"
#include "spec/spec.h"

namespace gs {
namespace {

using Clock = std::chrono::steady_clock;
using nlohmann::json;

constexpr char kCheckpointMagic[8] = {'G', 'S', 'C', 'K', 'P', 'T', '0', '1'};
constexpr char kPreparedMagic[8] = {'G', 'S', 'P', 'A', 'C', 'K', '0', '1'};
constexpr std::int64_t kChunkSteps = 20000;

// A checkpoint payload: one byte of stage (0 preparation, 1 shear), the prep info, the state.
struct Checkpoint {
  std::uint8_t stage = 0;
  PreparationInfo prep;
  std::string state;
};

std::string EncodeCheckpoint(const Checkpoint& c) {
  std::string out(1, static_cast<char>(c.stage));
  const std::int64_t v[2] = {c.prep.growth_steps, c.prep.compression_steps};
  out.append(reinterpret_cast<const char*>(v), sizeof v);
  out.append(c.state);
  return out;
}

base::Result<Checkpoint> DecodeCheckpoint(const std::string& payload) {
  if (payload.size() < 1 + 16) return base::Status::Corruption("checkpoint payload too short");
  Checkpoint c;
  c.stage = static_cast<std::uint8_t>(payload[0]);
  if (c.stage > 1) return base::Status::Corruption("checkpoint: unknown stage");
  std::int64_t v[2];
  std::memcpy(v, payload.data() + 1, sizeof v);
  c.prep.growth_steps = v[0];
  c.prep.compression_steps = v[1];
  c.state = payload.substr(17);
  return c;
}

struct Paths {
  std::string checkpoint, checkpoint_prev, result, h5, prepared_state, prepared_h5;
};

Paths MakePaths(const JobPaths& p, const std::string& prep_key) {
  const std::string d = p.job_dir + "/";
  const std::string pd = (p.prepared_dir.empty() ? p.job_dir : p.prepared_dir) + "/";
  return {d + "checkpoint", d + "checkpoint.prev",    d + "result.json",
          d + "job.h5",     pd + prep_key + ".state", pd + prep_key + ".h5"};
}

base::Status SaveCheckpoint(const Paths& paths, const Checkpoint& c) {
  // Keep the previous good checkpoint as a fallback before replacing the latest.
  if (base::FileExists(paths.checkpoint)) {
    std::error_code ec;
    std::filesystem::rename(paths.checkpoint, paths.checkpoint_prev, ec);
  }
  return base::WriteFramedFile(paths.checkpoint, std::string_view(kCheckpointMagic, 8),
                               EncodeCheckpoint(c));
}

// The latest good checkpoint, falling back to the previous one; note says what happened.
std::optional<Checkpoint> LoadCheckpoint(const Paths& paths, std::string* note) {
  for (const std::string& path : {paths.checkpoint, paths.checkpoint_prev}) {
    auto raw = base::ReadFramedFile(path, std::string_view(kCheckpointMagic, 8));
    if (!raw.ok()) {
      if (raw.status().code() != base::StatusCode::kNotFound) {
        *note += raw.status().message() + "; ";
      }
      continue;
    }
    auto c = DecodeCheckpoint(*raw);
    if (!c.ok()) {
      *note += path + ": " + c.status().message() + "; ";
      continue;
    }
    return *c;
  }
  return std::nullopt;
}

class Reporter {
 public:
  Reporter(const RunControl& control, const CheckpointPolicy& policy)
      : control_(control),
        policy_(policy),
        start_(Clock::now()),
        last_ckpt_(start_),
        last_report_(start_) {}

  bool cancelled() const { return control_.cancel && control_.cancel->load(); }
  bool checkpoint_due() const {
    return std::chrono::duration<double>(Clock::now() - last_ckpt_).count() >=
           policy_.every_seconds;
  }
  void checkpointed() { last_ckpt_ = Clock::now(); }

  void Report(const std::string& stage, double fraction, int cycle, std::int64_t steps) {
    const auto now = Clock::now();
    const double since = std::chrono::duration<double>(now - last_report_).count();
    if (!control_.progress || since < 1.0) return;
    JobProgress p;
    p.stage = stage;
    p.fraction = fraction;
    p.cycle = cycle;
    p.steps_per_s = static_cast<double>(steps - last_steps_) / since;
    const double elapsed = std::chrono::duration<double>(now - start_).count();
    p.eta_s = fraction > fraction0_ ? elapsed * (1 - fraction) / (fraction - fraction0_) : 0;
    if (!started_) {
      fraction0_ = fraction;
      started_ = true;
    }
    last_steps_ = steps;
    last_report_ = now;
    control_.progress(p);
  }

 private:
  const RunControl& control_;
  const CheckpointPolicy& policy_;
  Clock::time_point start_, last_ckpt_, last_report_;
  std::int64_t last_steps_ = 0;
  double fraction0_ = 0;
  bool started_ = false;
};

// Preparation share of the whole job's progress bar.
constexpr double kPrepShare = 0.2;

base::Status Prepare(const dem::JobParams& job, const Paths& paths, const std::string& prep_key,
                     std::optional<dem::Preparation> resumed, Reporter& rep, dem::World* world_out,
                     PreparationInfo* info, bool write_checkpoints) {
  dem::Preparation prep;
  if (resumed) {
    prep = std::move(*resumed);
  } else {
    auto started = dem::Preparation::Start(job);
    if (!started.ok()) return started.status();
    prep = std::move(*started);
  }
  bool done = false;
  std::int64_t steps = 0;
  while (!done) {
    GS_RETURN_IF_ERROR(prep.Advance(kChunkSteps, &done));
    steps += kChunkSteps;
    rep.Report(prep.stage_name(), kPrepShare * prep.progress(), 0, steps);
    info->growth_steps = prep.growth_steps();
    info->compression_steps = prep.compression_steps();
    if (done) break;
    if (write_checkpoints && (rep.checkpoint_due() || rep.cancelled())) {
      GS_RETURN_IF_ERROR(SaveCheckpoint(paths, {0, *info, prep.Save()}));
      rep.checkpointed();
    }
    if (rep.cancelled()) return base::Status::Aborted("cancelled during the preparation");
  }
  // The prepared packing: the exact state (for a bit-identical shear) and a readable HDF5.
  std::string state;
  {
    const dem::World& w = prep.world();
    const double l0 = prep.box_length();
    state.append(reinterpret_cast<const char*>(&l0), sizeof l0);
    const std::int64_t v[2] = {info->growth_steps, info->compression_steps};
    state.append(reinterpret_cast<const char*>(v), sizeof v);
    state.append(w.Save());
  }
  GS_RETURN_IF_ERROR(
      base::MakeDirectories(std::filesystem::path(paths.prepared_state).parent_path()));
  GS_RETURN_IF_ERROR(
      base::WriteFramedFile(paths.prepared_state, std::string_view(kPreparedMagic, 8), state));
  GS_RETURN_IF_ERROR(
      WritePreparedH5(paths.prepared_h5, job, prep_key, prep.world(), prep.box_length(), *info));
  *world_out = std::move(prep.world());
  return base::Status::Ok();
}

// Loads DATA/prepared/<key>.state; kNotFound if absent.
base::Status LoadPrepared(const Paths& paths, dem::World* world, double* l0,
                          PreparationInfo* info) {
  auto raw = base::ReadFramedFile(paths.prepared_state, std::string_view(kPreparedMagic, 8));
  if (!raw.ok()) return raw.status();
  const std::string& s = *raw;
  if (s.size() < 24) return base::Status::Corruption(paths.prepared_state + ": too short");
  std::memcpy(l0, s.data(), 8);
  std::int64_t v[2];
  std::memcpy(v, s.data() + 8, 16);
  info->growth_steps = v[0];
  info->compression_steps = v[1];
  auto w = dem::World::Load(std::string_view(s).substr(24));
  if (!w.ok()) return w.status();
  *world = std::move(*w);
  return base::Status::Ok();
}

base::Result<json> Finish(const dem::JobParams& job, const std::string& key, const Paths& paths,
                          const PreparationInfo& info, const dem::Shear& shear) {
  const dem::ShearResult r = shear.Measurements();
  json result = ResultJson(job, key, info, r);
  GS_RETURN_IF_ERROR(WriteJobH5(paths.h5, job, key, info, r, result));
  GS_RETURN_IF_ERROR(base::WriteFileAtomically(paths.result, result.dump(2) + "\n"));
  std::error_code ec;
  std::filesystem::remove(paths.checkpoint, ec);
  std::filesystem::remove(paths.checkpoint_prev, ec);
  return result;
}

base::Result<json> ExistingResult(const Paths& paths) {
  if (!base::FileExists(paths.result) || !base::FileExists(paths.h5))
    return base::Status::NotFound("no result");
  auto raw = base::ReadWholeFile(paths.result);
  if (!raw.ok()) return raw.status();
  json j = json::parse(*raw, nullptr, false);
  if (j.is_discarded()) return base::Status::Corruption(paths.result + " is not valid JSON");
  return j;
}

}  // namespace

base::Status RunPreparation(const dem::JobParams& job, const JobPaths& jp,
                            const CheckpointPolicy& policy, const RunControl& control) {
  const std::string prep_key = PrepKey(job);
  const Paths paths = MakePaths(jp, prep_key);
  dem::World world;
  double l0 = 0;
  PreparationInfo info{prep_key};
  if (LoadPrepared(paths, &world, &l0, &info).ok()) return base::Status::Ok();
  GS_RETURN_IF_ERROR(base::MakeDirectories(jp.job_dir));
  Reporter rep(control, policy);
  std::optional<dem::Preparation> resumed;
  if (control.resume) {
    std::string note;
    if (auto c = LoadCheckpoint(paths, &note); c && c->stage == 0) {
      auto p = dem::Preparation::Load(c->state);
      if (p.ok()) {
        resumed = std::move(*p);
        info = c->prep;
        info.prep_key = prep_key;
      }
    }
  }
  GS_RETURN_IF_ERROR(Prepare(job, paths, prep_key, std::move(resumed), rep, &world, &info, true));
  std::error_code ec;
  std::filesystem::remove(paths.checkpoint, ec);
  std::filesystem::remove(paths.checkpoint_prev, ec);
  return base::Status::Ok();
}

base::Result<json> RunJob(const dem::JobParams& job, const JobPaths& jp,
                          const CheckpointPolicy& policy, const RunControl& control) {
  const std::string key = JobKey(job);
  const std::string prep_key = PrepKey(job);
  const Paths paths = MakePaths(jp, prep_key);
  if (auto done = ExistingResult(paths); done.ok()) return done;
  GS_RETURN_IF_ERROR(base::MakeDirectories(jp.job_dir));
  Reporter rep(control, policy);
  PreparationInfo info{prep_key};

  std::optional<dem::Shear> shear;
  std::optional<dem::Preparation> resumed_prep;
  if (control.resume) {
    std::string note;
    if (auto c = LoadCheckpoint(paths, &note)) {
      if (c->stage == 1) {
        auto s = dem::Shear::Load(c->state);
        if (s.ok()) shear = std::move(*s);
      } else {
        auto p = dem::Preparation::Load(c->state);
        if (p.ok()) resumed_prep = std::move(*p);
      }
      info = c->prep;
      info.prep_key = prep_key;
    }
  }
  if (!shear) {
    dem::World world;
    double l0 = 0;
    base::Status loaded = LoadPrepared(paths, &world, &l0, &info);
    if (!loaded.ok()) {
      GS_RETURN_IF_ERROR(
          Prepare(job, paths, prep_key, std::move(resumed_prep), rep, &world, &info, true));
      l0 = dem::BoxLengthForN(job.N);
    }
    auto s = dem::Shear::Start(job, std::move(world), l0);
    if (!s.ok()) return s.status();
    shear = std::move(*s);
  }
  bool done = false;
  while (!done) {
    GS_RETURN_IF_ERROR(shear->Advance(kChunkSteps, &done));
    rep.Report("shear", kPrepShare + (1 - kPrepShare) * shear->progress(), shear->cycle(),
               shear->steps_done());
    if (done) break;
    if (rep.checkpoint_due() || rep.cancelled()) {
      GS_RETURN_IF_ERROR(SaveCheckpoint(paths, {1, info, shear->Save()}));
      rep.checkpointed();
    }
    if (rep.cancelled())
      return base::Status::Aborted("cancelled at shear cycle " + std::to_string(shear->cycle()));
  }
  return Finish(job, key, paths, info, *shear);
}

}  // namespace gs
