#include "runner/runner.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <optional>

#include "base/bytes.h"
#include "base/durable_file.h"
#include "base/sha256.h"
#include "dem/protocol.h"
#include "dem/version.h"
#include "hdf5_file.h"
#include "runner/job_output.h"
#include "spec/spec.h"

namespace gs {
namespace {

using Clock = std::chrono::steady_clock;
using nlohmann::json;

// Version 02 of both frames starts its payload with the key of the job (or preparation) that
// wrote it, so that a file of another job is never resumed.
constexpr char kCheckpointMagic[8] = {'G', 'S', 'C', 'K', 'P', 'T', '0', '2'};
constexpr char kPreparedMagic[8] = {'G', 'S', 'P', 'A', 'C', 'K', '0', '2'};
constexpr std::int64_t kChunkSteps = 20000;
// Preparation share of the whole job's progress bar.
constexpr double kPrepShare = 0.2;

void Notice(const RunControl& control, const std::string& text) {
  if (control.notice) control.notice(text);
}

std::string Percent(double fraction) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "%.0f%%", 100 * fraction);
  return buf;
}

// Bounds on what a damaged file may claim, checked before anything is allocated.
constexpr std::uint64_t kMaxKeyBytes = 256, kMaxStateBytes = std::uint64_t{1} << 34;

// A checkpoint payload (little-endian, base/bytes.h): the key of the job whose folder it is in, one
// byte of stage (0 preparation, 1 shear), the preparation's step counts, the engine's state (opaque
// bytes).
struct Checkpoint {
  std::string key;
  std::uint8_t stage = 0;
  PreparationInfo prep;
  std::string state;
};

std::string EncodeCheckpoint(const Checkpoint& c) {
  base::ByteWriter w;
  w.PutString(c.key);
  w.PutU8(c.stage);
  w.PutI64(c.prep.growth_steps);
  w.PutI64(c.prep.compression_steps);
  w.PutString(c.state);
  return std::move(w.buffer());
}

base::Result<Checkpoint> DecodeCheckpoint(const std::string& payload) {
  base::ByteReader r(payload);
  Checkpoint c;
  if (!r.GetString(&c.key, kMaxKeyBytes, "job key") || !r.GetU8(&c.stage) ||
      !r.GetI64(&c.prep.growth_steps) || !r.GetI64(&c.prep.compression_steps) ||
      !r.GetString(&c.state, kMaxStateBytes, "engine state") || !r.at_end()) {
    return base::Status::Corruption("checkpoint payload malformed: " + r.error());
  }
  if (c.stage > 1) return base::Status::Corruption("checkpoint: unknown stage");
  return c;
}

struct Paths {
  std::string dir, checkpoint, checkpoint_prev, result, h5, manifest, prepared_state, prepared_h5;
};

Paths MakePaths(const JobPaths& p, const std::string& prep_key) {
  const std::string d = p.job_dir + "/";
  const std::string pd = (p.prepared_dir.empty() ? p.job_dir : p.prepared_dir) + "/";
  return {p.job_dir,    d + "checkpoint", d + "checkpoint.prev",    d + "result.json",
          d + "job.h5", d + "manifest",   pd + prep_key + ".state", pd + prep_key + ".h5"};
}

std::string FileName(const std::string& path) {
  return std::filesystem::path(path).filename().string();
}

// Sets `path` aside; returns a phrase for a notice ("set aside as NAME" or why not).
std::string SetAsidePhrase(const std::string& path) {
  auto moved = SetAside(path);
  if (!moved.ok()) return "could not be set aside (" + moved.status().message() + ")";
  if (moved->empty()) return "gone";
  return "set aside as " + FileName(*moved);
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

std::string ForeignMessage(const std::string& dir, const std::string& what,
                           const std::string& theirs, const std::string& ours) {
  return dir + " holds " + what + " of job " + theirs + ", but this is job " + ours +
         ": refusing to continue another job (choose another --out)";
}

// Where a job stands, for notices.
std::string Where(const dem::Shear& s) {
  return "shear cycle " + std::to_string(s.cycle()) + " of " +
         (s.cycles_discarded() < 0 ? "at most " : "") + std::to_string(s.cycles_total()) + " (" +
         Percent(kPrepShare + (1 - kPrepShare) * s.progress()) + ")";
}
std::string Where(const dem::Preparation& p) {
  return std::string(p.stage_name()) + " (" + Percent(kPrepShare * p.progress()) + ")";
}

// A restart point from the job's checkpoints.
struct Restart {
  std::optional<dem::Preparation> prep;
  std::optional<dem::Shear> shear;
  PreparationInfo info;
};

// The latest usable checkpoint of job `key`, else the previous one, else none. A checkpoint
// that is damaged, of an unknown format, of another job or of the wrong stage is set aside,
// and a notice says which one was used instead. kInvalidArgument only with refuse_foreign.
base::Result<Restart> LoadRestart(const Paths& paths, const std::string& key,
                                  const RunControl& control, bool allow_shear) {
  Restart out;
  std::vector<std::string> problems;
  for (const std::string& path : {paths.checkpoint, paths.checkpoint_prev}) {
    const std::string name = FileName(path);
    auto raw = base::ReadFramedFile(path, std::string_view(kCheckpointMagic, 8));
    if (!raw.ok() && raw.status().code() == base::StatusCode::kNotFound) continue;
    std::string problem;
    std::optional<Checkpoint> c;
    if (!raw.ok()) {
      problem = name + " damaged (" + raw.status().message() + ")";
    } else if (auto decoded = DecodeCheckpoint(*raw); !decoded.ok()) {
      problem = name + " damaged (" + decoded.status().message() + ")";
    } else {
      c = std::move(*decoded);
    }
    if (c && c->key != key) {
      if (control.refuse_foreign) {
        return base::Status::InvalidArgument(
            ForeignMessage(paths.dir, "a checkpoint (" + name + ")", c->key, key));
      }
      problem = name + " belongs to job " + c->key;
    } else if (c && c->stage == 1 && !allow_shear) {
      problem = name + " is a shear checkpoint in a preparation's folder";
    } else if (c && c->stage == 1) {
      auto sh = dem::Shear::Load(c->state);
      if (sh.ok()) {
        out.shear = std::move(*sh);
      } else {
        problem = name + " unreadable by this engine (" + sh.status().message() + ")";
      }
    } else if (c) {
      auto p = dem::Preparation::Load(c->state);
      if (p.ok()) {
        out.prep = std::move(*p);
      } else {
        problem = name + " unreadable by this engine (" + p.status().message() + ")";
      }
    }
    if (!problem.empty()) {
      problems.push_back(problem + ", " + SetAsidePhrase(path));
      continue;
    }
    out.info = c->prep;
    const std::string where = out.shear ? Where(*out.shear) : Where(*out.prep);
    std::string text;
    for (const std::string& p : problems) text += p + "; ";
    Notice(control, text + "resumed from " + name + " at " + where);
    return out;
  }
  if (!problems.empty()) {
    std::string text;
    for (const std::string& p : problems) text += p + "; ";
    Notice(control, text + "no usable checkpoint left: starting from the beginning");
  }
  return out;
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

// The prepared state: the preparation's key, the box length, the step counts and the engine's
// exact state, so that every job sharing it starts bit-identically.
std::string EncodePrepared(const std::string& prep_key, double l0, const PreparationInfo& info,
                           const dem::World& w) {
  base::ByteWriter out;
  out.PutString(prep_key);
  out.PutF64(l0);
  out.PutI64(info.growth_steps);
  out.PutI64(info.compression_steps);
  out.PutString(w.Save());
  return std::move(out.buffer());
}

base::Status Prepare(const dem::JobParams& job, const Paths& paths, const std::string& ckpt_key,
                     const std::string& prep_key, std::optional<dem::Preparation> resumed,
                     Reporter& rep, dem::World* world_out, PreparationInfo* info) {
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
    if (rep.checkpoint_due() || rep.cancelled()) {
      GS_RETURN_IF_ERROR(SaveCheckpoint(paths, {ckpt_key, 0, *info, prep.Save()}));
      rep.checkpointed();
    }
    if (rep.cancelled()) return base::Status::Aborted("cancelled during the preparation");
  }
  GS_RETURN_IF_ERROR(
      base::MakeDirectories(std::filesystem::path(paths.prepared_state).parent_path()));
  GS_RETURN_IF_ERROR(
      base::WriteFramedFile(paths.prepared_state, std::string_view(kPreparedMagic, 8),
                            EncodePrepared(prep_key, prep.box_length(), *info, prep.world())));
  GS_RETURN_IF_ERROR(
      WritePreparedH5(paths.prepared_h5, job, prep_key, prep.world(), prep.box_length(), *info));
  *world_out = std::move(prep.world());
  return base::Status::Ok();
}

// Loads DATA/prepared/<key>.state: kNotFound if absent, kCorruption if damaged, of an older
// format or of another preparation.
base::Status LoadPrepared(const Paths& paths, const std::string& prep_key, dem::World* world,
                          double* l0, PreparationInfo* info) {
  auto raw = base::ReadFramedFile(paths.prepared_state, std::string_view(kPreparedMagic, 8));
  if (!raw.ok()) return raw.status();
  base::ByteReader r(*raw);
  std::string key, state;
  PreparationInfo read;
  if (!r.GetString(&key, kMaxKeyBytes, "preparation key") || !r.GetF64(l0) ||
      !r.GetI64(&read.growth_steps) || !r.GetI64(&read.compression_steps) ||
      !r.GetString(&state, kMaxStateBytes, "engine state") || !r.at_end()) {
    return base::Status::Corruption(paths.prepared_state + ": malformed: " + r.error());
  }
  if (key != prep_key) {
    return base::Status::Corruption(paths.prepared_state + " belongs to preparation " + key);
  }
  auto w = dem::World::Load(state);
  if (!w.ok()) {
    return base::Status::Corruption(paths.prepared_state +
                                    " unreadable by this engine: " + w.status().message());
  }
  *world = std::move(*w);
  info->growth_steps = read.growth_steps;
  info->compression_steps = read.compression_steps;
  return base::Status::Ok();
}

// LoadPrepared, setting a damaged state aside (with a notice) so that it is prepared again.
base::Status LoadPreparedOrSetAside(const Paths& paths, const std::string& prep_key,
                                    const RunControl& control, dem::World* world, double* l0,
                                    PreparationInfo* info) {
  base::Status s = LoadPrepared(paths, prep_key, world, l0, info);
  if (s.ok() || s.code() == base::StatusCode::kNotFound) return s;
  Notice(control, "prepared state " + FileName(paths.prepared_state) + " rejected (" + s.message() +
                      "), " + SetAsidePhrase(paths.prepared_state) + ": preparing again");
  return base::Status::NotFound("prepared state set aside");
}

base::Result<JobOutput> PreparedOutput(const Paths& paths) {
  JobOutput out;
  for (const auto& [name, path] :
       {std::pair<std::string, std::string>{"prepared.state", paths.prepared_state},
        {"prepared.h5", paths.prepared_h5}}) {
    auto d = DigestFile(name, path);
    if (!d.ok()) return d.status();
    out.files.push_back(std::move(*d));
  }
  return out;
}

base::Result<JobOutput> Finish(const dem::JobParams& job, const std::string& key,
                               const Paths& paths, const PreparationInfo& info,
                               const dem::Shear& shear) {
  const dem::ShearResult r = shear.Measurements();
  JobOutput out;
  out.result = ResultJson(job, key, info, r);
  const std::string text = out.result.dump(2) + "\n";
  GS_RETURN_IF_ERROR(WriteJobH5(paths.h5, job, key, info, r, out.result));
  GS_RETURN_IF_ERROR(base::WriteFileAtomically(paths.result, text));
  auto h5 = DigestFile("job.h5", paths.h5);
  if (!h5.ok()) return h5.status();
  Manifest m{key, dem::EngineVersion(), {}};
  m.files.push_back({"result.json", paths.result, base::Sha256Hex(text), text.size()});
  m.files.push_back(*h5);
  // Written last: a job stopped before this line left no trusted result.
  GS_RETURN_IF_ERROR(WriteManifest(paths.manifest, m));
  auto manifest = DigestFile("manifest", paths.manifest);
  if (!manifest.ok()) return manifest.status();
  out.files = m.files;
  out.files.push_back(*manifest);
  std::error_code ec;
  std::filesystem::remove(paths.checkpoint, ec);
  std::filesystem::remove(paths.checkpoint_prev, ec);
  return out;
}

// Why the finished files in the job's folder cannot be trusted ("" when they can), filling
// `out` when they can. kInvalidArgument only with refuse_foreign.
base::Result<std::string> CheckFinished(const Paths& paths, const std::string& key,
                                        const RunControl& control, JobOutput* out) {
  auto manifest = ReadManifest(paths.manifest);
  if (!manifest.ok()) {
    // Without a manifest, result.json may still say whose it is.
    auto raw = base::ReadWholeFile(paths.result);
    const json doc = raw.ok() ? json::parse(*raw, nullptr, false) : json();
    if (control.refuse_foreign && doc.is_object() && doc.value("job_key", key) != key) {
      return base::Status::InvalidArgument(
          ForeignMessage(paths.dir, "a result", doc.value("job_key", ""), key));
    }
    if (manifest.status().code() == base::StatusCode::kNotFound) {
      return std::string("no manifest (the job stopped before its result was complete)");
    }
    return "manifest damaged (" + manifest.status().message() + ")";
  }
  if (manifest->job_key != key) {
    if (control.refuse_foreign) {
      return base::Status::InvalidArgument(
          ForeignMessage(paths.dir, "a result", manifest->job_key, key));
    }
    return "the manifest belongs to job " + manifest->job_key;
  }
  if (manifest->engine_version != dem::EngineVersion()) {
    return "written by engine " + manifest->engine_version + ", not " + dem::EngineVersion();
  }
  for (const auto& [name, path] :
       {std::pair<std::string, std::string>{"result.json", paths.result}, {"job.h5", paths.h5}}) {
    const OutputFile* recorded = FindInManifest(*manifest, name);
    if (!recorded) return "the manifest lists no " + name;
    auto found = DigestFile(name, path);
    if (!found.ok()) return name + " unreadable (" + found.status().message() + ")";
    if (found->sha256 != recorded->sha256 || found->bytes != recorded->bytes) {
      return name + " does not match its manifest (sha256 " + found->sha256.substr(0, 12) + "…, " +
             std::to_string(found->bytes) + " bytes; recorded " + recorded->sha256.substr(0, 12) +
             "…, " + std::to_string(recorded->bytes) + " bytes)";
    }
    out->files.push_back(std::move(*found));
  }
  auto raw = base::ReadWholeFile(paths.result);
  if (!raw.ok()) return "result.json unreadable (" + raw.status().message() + ")";
  out->result = json::parse(*raw, nullptr, false);
  if (!out->result.is_object()) return std::string("result.json is not a JSON object");
  if (out->result.value("job_key", "") != key) {
    return "result.json names job " + out->result.value("job_key", std::string("(none)"));
  }
  {
    auto f = dem::h5::File::Open(paths.h5);
    if (!f.ok()) return "job.h5 unreadable (" + f.status().message() + ")";
    auto h5_key = f->ReadAttributeString("/", "job_key");
    if (!h5_key.ok() || *h5_key != key) {
      return "job.h5 names job " + (h5_key.ok() ? *h5_key : std::string("(none)"));
    }
  }
  auto m = DigestFile("manifest", paths.manifest);
  if (!m.ok()) return "manifest unreadable (" + m.status().message() + ")";
  out->files.push_back(std::move(*m));
  return std::string();
}

// The finished result in the job's folder when it can be trusted; nullopt when there is none
// or it was set aside.
base::Result<std::optional<JobOutput>> ExistingResult(const Paths& paths, const std::string& key,
                                                      const RunControl& control) {
  const std::string files[] = {paths.result, paths.h5, paths.manifest};
  bool any = false;
  for (const std::string& f : files) any = any || base::FileExists(f);
  if (!any) return std::optional<JobOutput>();
  JobOutput out;
  auto problem = CheckFinished(paths, key, control, &out);
  if (!problem.ok()) return problem.status();
  if (problem->empty()) {
    Notice(control,
           "its finished result was found on disk and matches its manifest: not "
           "computed again");
    return std::optional<JobOutput>(std::move(out));
  }
  std::string names, suffix, failures;
  bool same_suffix = true;
  for (const std::string& f : files) {
    auto moved = SetAside(f);
    if (!moved.ok()) {
      failures += "; " + FileName(f) + " could not be set aside (" + moved.status().message() + ")";
      continue;
    }
    if (moved->empty()) continue;
    const std::string s = moved->substr(f.size());
    same_suffix = same_suffix && (suffix.empty() || s == suffix);
    suffix = s;
    names += (names.empty() ? "" : ", ") + FileName(f);
  }
  Notice(control, "finished files rejected: " + *problem + "; " + names + " set aside (" +
                      (same_suffix ? "*" + suffix : "*.rejected.*") + ")" + failures +
                      "; computing it again");
  return std::optional<JobOutput>();
}

}  // namespace

base::Result<JobOutput> RunPreparation(const dem::JobParams& job, const JobPaths& jp,
                                       const CheckpointPolicy& policy, const RunControl& control) {
  const std::string prep_key = PrepKey(job);
  const Paths paths = MakePaths(jp, prep_key);
  dem::World world;
  double l0 = 0;
  PreparationInfo info{prep_key};
  base::Status loaded = LoadPreparedOrSetAside(paths, prep_key, control, &world, &l0, &info);
  if (loaded.ok()) {
    if (!base::FileExists(paths.prepared_h5)) {
      GS_RETURN_IF_ERROR(WritePreparedH5(paths.prepared_h5, job, prep_key, world, l0, info));
    }
    return PreparedOutput(paths);
  }
  if (loaded.code() != base::StatusCode::kNotFound) return loaded;
  GS_RETURN_IF_ERROR(base::MakeDirectories(jp.job_dir));
  Reporter rep(control, policy);
  std::optional<dem::Preparation> resumed;
  if (control.resume) {
    auto restart = LoadRestart(paths, prep_key, control, /*allow_shear=*/false);
    if (!restart.ok()) return restart.status();
    if (restart->prep) {
      resumed = std::move(restart->prep);
      info.growth_steps = restart->info.growth_steps;
      info.compression_steps = restart->info.compression_steps;
    }
  }
  GS_RETURN_IF_ERROR(
      Prepare(job, paths, prep_key, prep_key, std::move(resumed), rep, &world, &info));
  std::error_code ec;
  std::filesystem::remove(paths.checkpoint, ec);
  std::filesystem::remove(paths.checkpoint_prev, ec);
  return PreparedOutput(paths);
}

base::Result<JobOutput> RunJob(const dem::JobParams& job, const JobPaths& jp,
                               const CheckpointPolicy& policy, const RunControl& control) {
  const std::string key = JobKey(job);
  const std::string prep_key = PrepKey(job);
  const Paths paths = MakePaths(jp, prep_key);
  auto existing = ExistingResult(paths, key, control);
  if (!existing.ok()) return existing.status();
  if (existing->has_value()) return std::move(**existing);
  GS_RETURN_IF_ERROR(base::MakeDirectories(jp.job_dir));
  Reporter rep(control, policy);
  PreparationInfo info{prep_key};

  std::optional<dem::Shear> shear;
  std::optional<dem::Preparation> resumed_prep;
  if (control.resume) {
    auto restart = LoadRestart(paths, key, control, /*allow_shear=*/true);
    if (!restart.ok()) return restart.status();
    shear = std::move(restart->shear);
    resumed_prep = std::move(restart->prep);
    if (shear || resumed_prep) {
      info.growth_steps = restart->info.growth_steps;
      info.compression_steps = restart->info.compression_steps;
    }
  }
  if (!shear) {
    dem::World world;
    double l0 = 0;
    base::Status loaded = LoadPreparedOrSetAside(paths, prep_key, control, &world, &l0, &info);
    if (!loaded.ok()) {
      GS_RETURN_IF_ERROR(
          Prepare(job, paths, key, prep_key, std::move(resumed_prep), rep, &world, &info));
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
      GS_RETURN_IF_ERROR(SaveCheckpoint(paths, {key, 1, info, shear->Save()}));
      rep.checkpointed();
    }
    if (rep.cancelled())
      return base::Status::Aborted("cancelled at shear cycle " + std::to_string(shear->cycle()));
  }
  return Finish(job, key, paths, info, *shear);
}

base::Status ReplacePreparedWorld(const dem::JobParams& job, const JobPaths& jp,
                                  const dem::World& world) {
  const std::string prep_key = PrepKey(job);
  const Paths paths = MakePaths(jp, prep_key);
  dem::World old;
  double l0 = 0;
  PreparationInfo info{prep_key};
  GS_RETURN_IF_ERROR(LoadPrepared(paths, prep_key, &old, &l0, &info));
  return base::WriteFramedFile(paths.prepared_state, std::string_view(kPreparedMagic, 8),
                               EncodePrepared(prep_key, l0, info, world));
}

base::Result<dem::World> ReadStoredWorld(const std::string& path) {
  if (auto packed = base::ReadFramedFile(path, std::string_view(kPreparedMagic, 8)); packed.ok()) {
    base::ByteReader r(*packed);
    std::string key, state;
    double l0 = 0;
    std::int64_t growth = 0, compression = 0;
    if (!r.GetString(&key, kMaxKeyBytes, "preparation key") || !r.GetF64(&l0) ||
        !r.GetI64(&growth) || !r.GetI64(&compression) ||
        !r.GetString(&state, kMaxStateBytes, "engine state") || !r.at_end()) {
      return base::Status::Corruption(path + ": malformed: " + r.error());
    }
    return dem::World::Load(state);
  } else if (packed.status().code() == base::StatusCode::kNotFound) {
    return packed.status();
  }
  auto raw = base::ReadFramedFile(path, std::string_view(kCheckpointMagic, 8));
  if (!raw.ok()) {
    return base::Status::Corruption(path + " is neither a prepared packing nor a checkpoint (" +
                                    raw.status().message() + ")");
  }
  auto c = DecodeCheckpoint(*raw);
  if (!c.ok()) return c.status();
  if (c->stage == 1) {
    auto sh = dem::Shear::Load(c->state);
    if (!sh.ok()) return sh.status();
    return sh->world();
  }
  auto p = dem::Preparation::Load(c->state);
  if (!p.ok()) return p.status();
  return p->world();
}

}  // namespace gs
