// libFuzzer target for the state images of dem/state_format.h: World::Restore,
// Preparation::Load and Shear::Load on arbitrary bytes.
//
// Each input is tried twice: as it is, and "repaired" (body lengths and CRC-32s of the image and
// of an image nested in it recomputed), so that mutations get past the checksum to the
// structural checks behind it. Asserted, beyond the sanitizers' own checks:
//  - a rejected image leaves the world it was restored into exactly as it was;
//  - an accepted image loads to a state that saves to the same bytes (the coding is canonical;
//    images naming another engine version are re-saved under this one, so compared after one
//    round) and that loads again.
//
// Built and run with the others by scripts/fuzz.sh (--only state); its seed corpus is
// tests/fuzz/corpus/state, made by tests/fuzz/make_state_corpus.cpp.
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <string_view>
#include <vector>

#include "base/crc32.h"
#include "dem/protocol.h"
#include "dem/state_format.h"
#include "dem/version.h"
#include "dem/world.h"
#include "state_image.h"

namespace {

void Check(bool ok, const char* what) {
  if (!ok) {
    std::fprintf(stderr, "state_fuzz: %s\n", what);
    std::abort();
  }
}

// A small frictional world with walls: the one every input is restored into.
const dem::World& Target() {
  static const dem::World world = [] {
    dem::WorldParams p;
    p.contact.mu = 0.5;
    p.lx = 4;
    p.walls = dem::WallMode::kPressure;
    p.wall_disks = 4;
    p.wall_mass = 4;
    p.pressure = 1e-2;
    std::vector<dem::Particle> ps;
    for (int k = 0; k < 8; ++k) {
      dem::Particle q;
      q.x = 0.5 + k % 4;
      q.y = k < 4 ? -0.6 : 0.6;
      q.radius = 0.45;
      q.vx = 0.01 * (k - 4);
      ps.push_back(q);
    }
    auto w = dem::World::Create(p, ps, -1.5, 1.5);
    Check(w.ok(), "the target world cannot be created");
    w->Step(50);
    return std::move(*w);
  }();
  return world;
}

void PutU64At(std::string* s, std::size_t at, std::uint64_t v) {
  for (int k = 0; k < 8; ++k) (*s)[at + k] = static_cast<char>(v >> (8 * k));
}
void PutU32At(std::string* s, std::size_t at, std::uint32_t v) {
  for (int k = 0; k < 4; ++k) (*s)[at + k] = static_cast<char>(v >> (8 * k));
}

// Makes [begin, end) of s a well-framed image: body length to fit, CRC recomputed.
void Repair(std::string* s, std::size_t begin, std::size_t end) {
  auto h = dem::state::ReadHeader(std::string_view(*s).substr(begin, end - begin));
  if (!h.ok() || h->bytes + 4 > end - begin) return;
  PutU64At(s, begin + h->bytes - 8, end - begin - h->bytes - 4);
  PutU32At(s, end - 4, base::Crc32(std::string_view(*s).substr(begin, end - begin - 4)));
}

std::string Repaired(std::string_view in) {
  std::string s(in);
  if (s.size() < 4) return s;
  // An image nested in a WRLD section ends where its parent's body ends.
  const std::size_t inner = s.rfind(std::string_view(dem::kStateMagic, 8));
  if (inner != std::string::npos && inner > 0 && inner + 4 < s.size()) {
    Repair(&s, inner, s.size() - 4);
  }
  Repair(&s, 0, s.size());
  return s;
}

// The image and the one nested in it (if any) name this engine.
bool WrittenByThisEngine(std::string_view image) {
  auto outer = dem::state::ReadHeader(image);
  if (!outer.ok() || outer->engine != dem::EngineVersion()) return false;
  const std::size_t inner = image.rfind(std::string_view(dem::kStateMagic, 8));
  if (inner == 0 || inner == std::string_view::npos) return true;
  auto nested = dem::state::ReadHeader(image.substr(inner));
  return nested.ok() && nested->engine == dem::EngineVersion();
}

template <class T>
void CheckCanonical(std::string_view in, const T& loaded) {
  const std::string again = loaded.Save();
  if (WrittenByThisEngine(in)) Check(again == in, "an accepted image re-saves differently");
  auto reloaded = T::Load(again);
  Check(reloaded.ok(), "a re-saved image is rejected");
  Check(reloaded->Save() == again, "a re-saved image is not stable");
}

void TryAll(std::string_view in) {
  dem::World w = Target();
  const std::string before = w.Save();
  if (w.Restore(in).ok()) {
    CheckCanonical(in, w);
  } else {
    Check(w.Save() == before, "a rejected image changed the world");
  }
  if (auto p = dem::Preparation::Load(in); p.ok()) CheckCanonical(in, *p);
  if (auto s = dem::Shear::Load(in); s.ok()) CheckCanonical(in, *s);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view in(reinterpret_cast<const char*>(data), size);
  TryAll(in);
  const std::string repaired = Repaired(in);
  if (repaired != in) TryAll(repaired);
  return 0;
}
