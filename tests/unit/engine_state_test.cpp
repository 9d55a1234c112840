// State images (dem/state_format.h): the byte coding, the envelope, round trips of the world and
// of both protocol stages, and the LevelDB-style corruption cases, each rejected with the world
// untouched; and the health check on runaway spins.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "base/bytes.h"
#include "base/crc32.h"
#include "base/rng.h"
#include "common/tiny_stages.h"
#include "dem/protocol.h"
#include "dem/scenes.h"
#include "dem/state_format.h"
#include "dem/version.h"
#include "dem/world.h"
#include "state_image.h"

namespace dem {
namespace {

std::string Bytes(std::initializer_list<int> v) {
  std::string s;
  for (int b : v) s.push_back(static_cast<char>(b));
  return s;
}

// Recomputes the trailing CRC-32 of an image, as a writer with a bug (or a forger) would.
void RecomputeCrc(std::string* image) {
  image->resize(image->size() - 4);
  const std::uint32_t crc = base::Crc32(*image);
  for (int k = 0; k < 4; ++k) image->push_back(static_cast<char>(crc >> (8 * k)));
}

void PutU64At(std::string* image, std::size_t at, std::uint64_t v) {
  for (int k = 0; k < 8; ++k) (*image)[at + k] = static_cast<char>(v >> (8 * k));
}

// Offset of the first byte of the payload of section `tag` in a world image.
std::size_t SectionPayload(const std::string& image, const char* tag) {
  const std::size_t at = image.find(tag);
  EXPECT_NE(at, std::string::npos) << tag;
  return at + 4 + 8;
}

World SmallWorld(double mu = 0.5) {
  ContactParams c;
  c.mu = mu;
  auto w = MakePeriodicPacking(32, 0.84, 6, c);
  EXPECT_TRUE(w.ok()) << w.status().ToString();
  auto ps = w->ParticlesById();
  for (int k = 0; k < static_cast<int>(ps.size()); ++k) ps[k].vx = 0.03 * std::sin(0.7 * k);
  auto moving = World::Create(w->params(), ps);
  EXPECT_TRUE(moving.ok());
  moving->Step(300);
  return std::move(*moving);
}

// Every rejected image leaves a world exactly as it was.
void ExpectRejected(World& w, const std::string& image, const std::string& reason = "") {
  const std::string before = w.Save();
  const base::Status s = w.Restore(image);
  EXPECT_FALSE(s.ok());
  if (!reason.empty()) {
    EXPECT_NE(s.message().find(reason), std::string::npos) << s.message();
  }
  EXPECT_EQ(w.Save(), before);
}

// --- byte coding -----------------------------------------------------------------------------

TEST(ByteCoding, WritesLittleEndianBytesWhateverTheHost) {
  base::ByteWriter w;
  w.PutU32(0x01020304u);
  w.PutU64(0x0102030405060708ull);
  w.PutI32(-2);
  w.PutF64(1.0);
  w.PutBool(true);
  w.PutVector(std::vector<std::int8_t>{-1, 2});
  EXPECT_EQ(w.buffer(),
            Bytes({4, 3, 2, 1, 8,    7,    6, 5, 4, 3, 2, 1, 0xfe, 0xff, 0xff, 0xff, 0, 0,
                   0, 0, 0, 0, 0xf0, 0x3f, 1, 2, 0, 0, 0, 0, 0,    0,    0,    0xff, 2}));
  base::ByteReader r(w.buffer());
  std::uint32_t a = 0;
  std::uint64_t b = 0;
  std::int32_t c = 0;
  double d = 0;
  bool e = false;
  std::vector<std::int8_t> v;
  EXPECT_TRUE(r.GetU32(&a) && r.GetU64(&b) && r.GetI32(&c) && r.GetF64(&d) && r.GetBool(&e) &&
              r.GetVector(&v, 10, "v"));
  EXPECT_EQ(a, 0x01020304u);
  EXPECT_EQ(b, 0x0102030405060708ull);
  EXPECT_EQ(c, -2);
  EXPECT_EQ(d, 1.0);
  EXPECT_TRUE(e);
  EXPECT_EQ(v, (std::vector<std::int8_t>{-1, 2}));
  EXPECT_TRUE(r.at_end());
}

TEST(ByteCoding, ReaderErrorIsStickyAndNamesTheFirstFailure) {
  const std::string input = Bytes({2, 1, 2, 3});
  base::ByteReader r(input);
  bool flag = false;
  EXPECT_FALSE(r.GetBool(&flag));
  std::uint8_t x = 7;
  EXPECT_FALSE(r.GetU8(&x));  // would succeed on a fresh reader
  EXPECT_EQ(x, 7);
  EXPECT_NE(r.error().find("bool"), std::string::npos) << r.error();

  const std::string three = Bytes({1, 2, 3});
  base::ByteReader t(three);
  std::uint32_t y = 0;
  EXPECT_FALSE(t.GetU32(&y));
  EXPECT_NE(t.error().find("truncated"), std::string::npos) << t.error();
}

TEST(ByteCoding, CountsAreCheckedAgainstMaximumAndRemainingBytes) {
  base::ByteWriter w;
  w.PutU64(3);
  w.PutF64(1);
  w.PutF64(2);  // one element short
  std::vector<double> v;
  base::ByteReader short_input(w.buffer());
  EXPECT_FALSE(short_input.GetVector(&v, 100, "values"));
  EXPECT_NE(short_input.error().find("count of values"), std::string::npos);
  base::ByteReader over_max(w.buffer());
  EXPECT_FALSE(over_max.GetVector(&v, 2, "values"));
  EXPECT_NE(over_max.error().find("maximum 2"), std::string::npos) << over_max.error();
  EXPECT_TRUE(v.empty());
}

// --- the envelope ----------------------------------------------------------------------------

TEST(StateImage, HeaderNamesFormatKindAndEngine) {
  const std::string image = SmallWorld().Save();
  ASSERT_EQ(image.substr(0, 8), "GS-STATE");
  auto h = state::ReadHeader(image);
  ASSERT_TRUE(h.ok()) << h.status().ToString();
  EXPECT_EQ(h->format, kStateFormatVersion);
  EXPECT_EQ(h->kind, 1u);
  EXPECT_EQ(h->engine, EngineVersion());
  EXPECT_EQ(h->bytes + h->body_length + 4, image.size());
  // The sections in order, with the payload sizes dem/state_format.h gives.
  base::ByteReader r(std::string_view(image).substr(h->bytes, h->body_length));
  std::vector<std::pair<std::string, std::uint64_t>> sections;
  while (r.ok() && !r.at_end()) {
    std::string_view tag, payload;
    std::uint64_t length = 0;
    if (r.GetBytes(4, &tag) && r.GetU64(&length) && r.GetBytes(length, &payload)) {
      sections.emplace_back(tag, length);
    }
  }
  ASSERT_TRUE(r.ok()) << r.error();
  ASSERT_EQ(sections.size(), 5u);
  const char* tags[] = {"PARM", "GRNS", "NBRS", "WALL", "CLCK"};
  for (int k = 0; k < 5; ++k) EXPECT_EQ(sections[k].first, tags[k]);
  EXPECT_EQ(sections[0].second, 112u);
  EXPECT_EQ(sections[1].second, 8u + 68u * 32u);
  EXPECT_EQ(sections[4].second, 1u + 6 * 8);
}

// The payload of a preparation image's JOB_ section.
std::string JobSection(const std::string& image) {
  const std::size_t at = image.find("JOB_");
  if (at == std::string::npos) return "";
  base::ByteReader r(std::string_view(image).substr(at + 4, 8));
  std::uint64_t length = 0;
  if (!r.GetU64(&length)) return "";
  return image.substr(at + 12, length);
}

// Each field of the job, changed alone, changes the JOB_ section, and a loaded image saves the
// same section again: no field is left out of the image, none is lost by a load.
TEST(StateImage, JobSectionHoldsEveryJobField) {
  JobParams base;
  base.N = 16;
  const std::vector<std::pair<const char*, void (*)(JobParams&)>> changes = {
      {"N", [](JobParams& j) { j.N = 20; }},
      {"seed", [](JobParams& j) { j.seed = 2; }},
      {"mu", [](JobParams& j) { j.mu = 0.5; }},
      {"pressure_hat", [](JobParams& j) { j.pressure_hat = 3e-3; }},
      {"gamma0_eff", [](JobParams& j) { j.gamma0_eff = 2e-3; }},
      {"omega_hat_over_2pi", [](JobParams& j) { j.omega_hat_over_2pi = 2e-3; }},
      {"lever_arm", [](JobParams& j) { j.lever_arm = LeverArm::kContactPoint; }},
      {"prep.phi_ini", [](JobParams& j) { j.prep.phi_ini = 0.25; }},
      {"prep.growth_increment", [](JobParams& j) { j.prep.growth_increment = 0.03; }},
      {"prep.growth_vn_tol", [](JobParams& j) { j.prep.growth_vn_tol = 3e-7; }},
      {"prep.growth_relax_cap", [](JobParams& j) { j.prep.growth_relax_cap = 2'000'001; }},
      {"prep.compress_vn_rel_tol", [](JobParams& j) { j.prep.compress_vn_rel_tol = 2e-4; }},
      {"prep.compress_window", [](JobParams& j) { j.prep.compress_window = 10'001; }},
      {"prep.compress_wall_speed_tol", [](JobParams& j) { j.prep.compress_wall_speed_tol = 2e-6; }},
      {"prep.compress_step_cap", [](JobParams& j) { j.prep.compress_step_cap = 4'000'001; }},
      {"prep.mu_growth", [](JobParams& j) { j.prep.mu_growth = 0.1; }},
      {"prep.mu_compression", [](JobParams& j) { j.prep.mu_compression = 0.1; }},
      {"prep.dt", [](JobParams& j) { j.prep.dt = 0.04; }},
      {"shear.cycles_discard", [](JobParams& j) { j.shear.cycles_discard = 11; }},
      {"shear.cycles_average", [](JobParams& j) { j.shear.cycles_average = 11; }},
      {"shear.samples_per_cycle", [](JobParams& j) { j.shear.samples_per_cycle = 400; }},
      {"shear.dt", [](JobParams& j) { j.shear.dt = 0.04; }},
      {"shear.angular_bins", [](JobParams& j) { j.shear.angular_bins = 18; }},
      {"shear.snapshots", [](JobParams& j) { j.shear.snapshots = 0; }},
      {"shear.steady.on", [](JobParams& j) { j.shear.steady.on = true; }},
  };
  // min and max are in the image only when the steady discard is on (an optional tail).
  const std::vector<std::pair<const char*, void (*)(JobParams&)>> steady_changes = {
      {"shear.steady.min", [](JobParams& j) { j.shear.steady.min = 5; }},
      {"shear.steady.max", [](JobParams& j) { j.shear.steady.max = 11; }},
  };
  JobParams steady = base;
  steady.shear.steady.on = true;
  for (const auto& [from, list] : {std::pair{base, changes}, std::pair{steady, steady_changes}}) {
    auto from_prep = Preparation::Start(from);
    ASSERT_TRUE(from_prep.ok()) << from_prep.status().ToString();
    const std::string from_job = JobSection(from_prep->Save());
    ASSERT_FALSE(from_job.empty());
    for (const auto& [field, change] : list) {
      SCOPED_TRACE(field);
      JobParams job = from;
      change(job);
      auto prep = Preparation::Start(job);
      ASSERT_TRUE(prep.ok()) << prep.status().ToString();
      const std::string image = prep->Save();
      EXPECT_NE(JobSection(image), from_job) << "the field is not in the image";
      auto loaded = Preparation::Load(image);
      ASSERT_TRUE(loaded.ok()) << loaded.status().ToString();
      EXPECT_EQ(JobSection(loaded->Save()), JobSection(image)) << "the field is lost by a load";
    }
  }
}

TEST(Snapshot, SaveLoadSaveGivesTheSameBytes) {
  const World w = SmallWorld();
  const std::string image = w.Save();
  auto loaded = World::Load(image);
  ASSERT_TRUE(loaded.ok()) << loaded.status().ToString();
  EXPECT_EQ(loaded->Save(), image);
}

TEST(Snapshot, RestoreReplacesTheState) {
  World a = SmallWorld(0.5);
  World b = SmallWorld(0.2);
  ASSERT_NE(a.Save(), b.Save());
  ASSERT_TRUE(b.Restore(a.Save()).ok());
  EXPECT_EQ(b.Save(), a.Save());
}

TEST(Snapshot, RejectsEveryTruncation) {
  World w = SmallWorld();
  const std::string image = w.Save();
  for (std::size_t n = 0; n < image.size(); n += (n < 64 ? 1 : 37)) {
    ExpectRejected(w, image.substr(0, n));
  }
  ExpectRejected(w, image.substr(0, image.size() - 1), "truncated");
}

TEST(Snapshot, RejectsAFlippedByteAnywhere) {
  World w = SmallWorld();
  const std::string image = w.Save();
  for (std::size_t k = 0; k < image.size(); k += (k < 64 ? 1 : 29)) {
    std::string bad = image;
    bad[k] = static_cast<char>(bad[k] ^ 0x10);
    ExpectRejected(w, bad);
  }
  std::string payload = image;
  payload[image.size() / 2] = static_cast<char>(payload[image.size() / 2] ^ 0x01);
  ExpectRejected(w, payload, "checksum mismatch");
}

TEST(Snapshot, StructureChecksCatchDamageBehindARecomputedCrc) {
  World w = SmallWorld();
  const std::string image = w.Save();
  {
    std::string bad = image;  // an absurd grain count
    PutU64At(&bad, SectionPayload(bad, "GRNS"), std::uint64_t{1} << 40);
    RecomputeCrc(&bad);
    ExpectRejected(w, bad, "count of grains");
  }
  {
    std::string bad = image;  // one grain fewer than the records: the section has bytes left
    PutU64At(&bad, SectionPayload(bad, "GRNS"), static_cast<std::uint64_t>(w.size() - 1));
    RecomputeCrc(&bad);
    ExpectRejected(w, bad, "left over");
  }
  {
    std::string bad = image;  // two grains with the same id
    const std::size_t first = SectionPayload(bad, "GRNS") + 8;
    bad.replace(first + 68, 4, bad.substr(first, 4));
    RecomputeCrc(&bad);
    ExpectRejected(w, bad, "unique id");
  }
  {
    std::string bad = image;  // a bool that is neither 0 nor 1 (periodic_x)
    bad[SectionPayload(bad, "PARM") + 9 * 8] = 7;
    RecomputeCrc(&bad);
    ExpectRejected(w, bad, "bool");
  }
  {
    std::string bad = image;  // a dt the engine would refuse
    PutU64At(&bad, SectionPayload(bad, "PARM") + 5 * 8, 0);
    RecomputeCrc(&bad);
    ExpectRejected(w, bad, "dt");
  }
  {
    std::string bad = image;  // sections out of order
    const std::size_t at = bad.find("NBRS");
    bad.replace(at, 4, "NBRX");
    RecomputeCrc(&bad);
    ExpectRejected(w, bad, "expected section NBRS");
  }
}

TEST(Snapshot, RejectsAnotherFormatVersionNamingTheWriter) {
  World w = SmallWorld();
  std::string older = w.Save();
  older[8] = 1;  // format 1 in the header, CRC recomputed: a well-formed image of format 1
  RecomputeCrc(&older);
  ExpectRejected(w, older,
                 std::string("written by engine ") + EngineVersion() + " in format 1; this engine");
  EXPECT_EQ(World::Load(older).status().code(), base::StatusCode::kFailedPrecondition);

  state::ImageWriter newer(state::Kind::kWorld, kStateFormatVersion + 1, "grainsweep-dem-99");
  newer.Section("PARM", [](base::ByteWriter& bw) { bw.PutU64(0); });
  ExpectRejected(w, std::move(newer).Finish(),
                 "world state written by engine grainsweep-dem-99 in format " +
                     std::to_string(kStateFormatVersion + 1) + "; this engine (" + EngineVersion() +
                     ") reads format " + std::to_string(kStateFormatVersion));
}

TEST(Snapshot, RejectsTheRawStructImagesOfFormat1) {
  World w = SmallWorld();
  ExpectRejected(w, "GSWORLD2" + std::string(400, '\0'), "in format 1");
}

TEST(Snapshot, RejectsTrailingBytesAndAnotherKind) {
  World w = SmallWorld();
  ExpectRejected(w, w.Save() + "x", "trailing bytes after the checksum (1)");
  JobParams job;
  job.N = 16;
  auto prep = Preparation::Start(job);
  ASSERT_TRUE(prep.ok());
  ExpectRejected(w, prep->Save(), "holds a preparation state");
  ExpectRejected(w, "", "too short");
  ExpectRejected(w, "NOTSTATE" + std::string(100, 'x'), "magic");
}

// --- protocol stages -------------------------------------------------------------------------

using testing::TinyJob;

TEST(StageState, PreparationRoundTripContinuesBitIdentically) {
  auto a = Preparation::Start(TinyJob());
  ASSERT_TRUE(a.ok());
  bool done = false;
  ASSERT_TRUE(a->Advance(1234, &done).ok());
  const std::string image = a->Save();
  auto b = Preparation::Load(image);
  ASSERT_TRUE(b.ok()) << b.status().ToString();
  EXPECT_EQ(b->Save(), image);
  bool done_a = false, done_b = false;
  ASSERT_TRUE(a->Advance(2000, &done_a).ok());
  ASSERT_TRUE(b->Advance(2000, &done_b).ok());
  EXPECT_EQ(done_a, done_b);
  EXPECT_EQ(a->Save(), b->Save());
  std::string bad = image;
  bad[bad.size() / 3] = static_cast<char>(bad[bad.size() / 3] ^ 4);
  EXPECT_EQ(Preparation::Load(bad).status().code(), base::StatusCode::kCorruption);
  EXPECT_FALSE(Preparation::Load(image.substr(0, image.size() - 3)).ok());
  EXPECT_FALSE(Preparation::Load(SmallWorld().Save()).ok());
}

TEST(StageState, ShearRoundTripContinuesBitIdentically) {
  auto a = testing::StartShear(TinyJob());
  ASSERT_TRUE(a.ok()) << a.status().ToString();
  bool done = false;
  // Into the last cycle, so that samples, angular sums and snapshots are all non-empty.
  ASSERT_TRUE(a->Advance(a->steps_total() - a->steps_total() / 8, &done).ok());
  ASSERT_FALSE(done);
  const std::string image = a->Save();
  auto b = Shear::Load(image);
  ASSERT_TRUE(b.ok()) << b.status().ToString();
  EXPECT_EQ(b->Save(), image);
  bool done_a = false, done_b = false;
  ASSERT_TRUE(a->Advance(a->steps_total(), &done_a).ok());
  ASSERT_TRUE(b->Advance(b->steps_total(), &done_b).ok());
  EXPECT_TRUE(done_a && done_b);
  EXPECT_EQ(a->Save(), b->Save());
  EXPECT_EQ(a->Measurements().snapshots.size(), 4u);
  std::string bad = image;
  bad[8] = 7;
  RecomputeCrc(&bad);
  const base::Status s = Shear::Load(bad).status();
  EXPECT_EQ(s.code(), base::StatusCode::kFailedPrecondition);
  EXPECT_NE(s.message().find("shear state written by engine"), std::string::npos) << s.message();
  EXPECT_FALSE(Shear::Load(image + "\n").ok());
}

// --- health ----------------------------------------------------------------------------------

// A compressed triangular crystal of 0.7 grains (z = 6, m = d^2): its uniform spin mode decays
// at the rate 4 z eta_t / m = 49, which symplectic Euler follows only while 49 dt < 2. With the
// Coulomb cap out of reach (mu huge) the spins grow by 1.45 per step at dt = 0.05 while the
// centres barely move.
World SpinCrystal(double dt) {
  constexpr int kSide = 8;
  const double d = 0.7, a = d * 0.9;
  WorldParams p;
  p.contact.mu = 1e6;
  p.dt = dt;
  p.lx = kSide * a;
  p.ly = kSide * a * std::sqrt(3.0) / 2;
  p.periodic_x = p.periodic_y = true;
  base::Rng rng(5);
  std::vector<Particle> ps;
  for (int row = 0; row < kSide; ++row) {
    for (int col = 0; col < kSide; ++col) {
      Particle q;
      q.radius = d / 2;
      q.mass = d * d;
      q.x = (col + 0.5 * (row % 2)) * a;
      q.y = row * a * std::sqrt(3.0) / 2;
      q.omega = rng.Uniform(-1e-3, 1e-3);
      ps.push_back(q);
    }
  }
  auto w = World::Create(p, ps);
  EXPECT_TRUE(w.ok()) << w.status().ToString();
  return std::move(*w);
}

TEST(Health, SpinningUpCrystalFailsNamingTheParticleAndSpin) {
  World w = SpinCrystal(0.05);
  base::Status health;
  for (int chunk = 0; chunk < 20 && health.ok(); ++chunk) {
    w.Step(5);
    health = w.CheckHealth();
  }
  ASSERT_FALSE(health.ok());
  EXPECT_EQ(health.code(), base::StatusCode::kInternal);
  EXPECT_NE(health.message().find("particle "), std::string::npos) << health.message();
  EXPECT_NE(health.message().find("spins at |omega| r ="), std::string::npos) << health.message();
  // The speed bound alone would not have caught it: the centres are still slow.
  for (const Particle& q : w.ParticlesById()) EXPECT_LT(std::hypot(q.vx, q.vy), 1.0);

  World stable = SpinCrystal(0.04);  // 49 dt = 1.96 < 2
  stable.Step(200);
  EXPECT_TRUE(stable.CheckHealth().ok()) << stable.CheckHealth().ToString();
}

}  // namespace
}  // namespace dem
