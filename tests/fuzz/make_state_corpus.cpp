// Writes the seed corpus of state_fuzz: small real images of a world, a preparation and a shear
// stage (16 grains, walls, friction), into the directory given as the argument.
//
//   g++ -std=c++20 -O2 -ffp-contract=off -DGS_GIT_COMMIT='"corpus"' -Iengine/include \
//     -Ibase/include -Itests tests/fuzz/make_state_corpus.cpp engine/src/{world,state_image,\
//     neighbor_list,protocol,moduli,angular,version,scenes,steady_state}.cpp \
//     base/src/{status,crc32,rng}.cpp -o make_state_corpus
//   ./make_state_corpus tests/fuzz/corpus/state
//
// Regenerate after a change of the state format (kStateFormatVersion).
#include <cstdio>
#include <fstream>
#include <string>

#include "common/tiny_stages.h"

namespace {

bool Write(const std::string& path, const std::string& bytes) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  return static_cast<bool>(f);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s DIR\n", argv[0]);
    return 2;
  }
  const std::string dir = argv[1];
  dem::JobParams job = dem::testing::TinyJob();
  job.shear.samples_per_cycle = 8;
  job.shear.angular_bins = 4;
  job.shear.snapshots = 2;

  auto prep = dem::Preparation::Start(job);
  bool done = false;
  if (!prep.ok() || !prep->Advance(700, &done).ok()) return 1;
  auto shear = dem::testing::StartShear(job);
  if (!shear.ok() || !shear->Advance(shear->steps_total() - 3, &done).ok()) return 1;

  bool ok = Write(dir + "/world", shear->world().Save());
  ok = Write(dir + "/preparation", prep->Save()) && ok;
  ok = Write(dir + "/shear", shear->Save()) && ok;
  return ok ? 0 : 1;
}
