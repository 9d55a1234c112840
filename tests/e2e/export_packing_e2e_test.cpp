// `grainsweep export-packing` as a user runs it: a job's prepared packing becomes a LAMMPS data
// file that reads back to the same grains, and that LAMMPS itself reads when it is installed.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

#include "common/temp_dir.h"
#include "dem/lammps_data.h"
#include "runner/runner.h"
#include "spec/spec.h"
#include "store/store.h"

namespace gs {
namespace {

std::string ReadText(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

int Shell(const std::string& cmd) {
  const int status = std::system(cmd.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

constexpr const char* kJob =
    R"({"N": 64, "seed": 4, "mu": 1.0, "pressure_hat": 2e-3, "gamma0_eff": 0.02,
        "omega_hat_over_2pi": 0.01})";

TEST(ExportPackingE2E, APreparedPackingRoundTripsThroughALammpsDataFile) {
  testing::TempDir tmp("gs-export-packing");
  {
    std::ofstream f(tmp.File("job.json"));
    f << kJob;
  }
  const auto job = ParseJobSpecText(kJob);
  ASSERT_TRUE(job.ok());
  const std::string data = tmp.File("data");
  auto prep = RunPreparation(job.value, {data + "/jobs/x", data + "/prepared"}, {}, {});
  ASSERT_TRUE(prep.ok()) << prep.status().ToString();
  const std::string state = data + "/prepared/" + PrepKey(job.value) + ".state";
  auto world = ReadStoredWorld(state);
  ASSERT_TRUE(world.ok()) << world.status().ToString();

  const std::string bin = GRAINSWEEP_BIN;
  ASSERT_EQ(Shell(bin + " export-packing " + tmp.File("job.json") + " --data " + data +
                  " --format lammps -o " + tmp.File("packing.data")),
            0);
  ASSERT_EQ(Shell(bin + " export-packing " + state + " > " + tmp.File("stdout.data")), 0);
  ASSERT_EQ(Shell(bin + " export-packing " + PrepKey(job.value) + " --data " + data + " --lammps " +
                  tmp.File("by_key.data")),
            0);
  EXPECT_EQ(
      ReadText(tmp.File("by_key.data")).substr(ReadText(tmp.File("by_key.data")).find('\n')),
      ReadText(tmp.File("packing.data")).substr(ReadText(tmp.File("packing.data")).find('\n')));
  auto parsed = dem::ParseLammpsData(ReadText(tmp.File("packing.data")));
  ASSERT_TRUE(parsed.ok()) << parsed.status().ToString();
  const auto grains = dem::GrainsOfLammpsData(*parsed);
  ASSERT_EQ(static_cast<int>(grains.size()), world->size());
  const double lx = world->params().lx;
  for (int k = 0; k < world->size(); ++k) {
    const dem::Particle a = world->ParticleById(static_cast<std::uint32_t>(k));
    EXPECT_EQ(grains[k].x, a.x - lx * std::floor(a.x / lx));
    EXPECT_EQ(grains[k].y, a.y);
    EXPECT_EQ(grains[k].vx, a.vx);
    EXPECT_EQ(grains[k].radius, a.radius);
    EXPECT_NEAR(grains[k].mass, a.mass, 1e-15 * a.mass);
  }
  const std::size_t walls = parsed->atoms.size() - grains.size();
  EXPECT_EQ(walls, 2u * static_cast<std::size_t>(world->params().wall_disks));
  // The file on standard output is the same packing (only its title names the source).
  auto other = dem::ParseLammpsData(ReadText(tmp.File("stdout.data")));
  ASSERT_TRUE(other.ok());
  ASSERT_EQ(other->atoms.size(), parsed->atoms.size());
  EXPECT_EQ(other->atoms.back().x, parsed->atoms.back().x);

  EXPECT_EQ(Shell(bin + " export-packing " + tmp.File("missing.state") + " 2>/dev/null"), 2);
  EXPECT_EQ(Shell(bin + " export-packing " + tmp.File("job.json") + " --format xyz 2>/dev/null"),
            2);

  if (std::system("command -v lmp > /dev/null 2>&1") != 0) {
    GTEST_SKIP() << "lmp is not installed (GS_WITH_LAMMPS=1 scripts/setup.sh): LAMMPS's own "
                    "read_data not checked";
  }
  {
    std::ofstream f(tmp.File("in.read"));
    f << "units lj\ndimension 2\natom_style sphere\nboundary p f p\ncomm_modify vel yes\n"
         "read_data packing.data\npair_style granular\n"
         "pair_coeff * * hooke 1 1 tangential linear_history 0.5 1 1 damping velocity\n"
         "thermo_style custom step atoms\nrun 0\n";
  }
  ASSERT_EQ(Shell("cd " + tmp.File("") + " && lmp -nocite -log log.txt -screen none -in in.read"),
            0)
      << ReadText(tmp.File("log.txt"));
  const std::string log = ReadText(tmp.File("log.txt"));
  EXPECT_NE(log.find(std::to_string(parsed->atoms.size()) + " atoms"), std::string::npos) << log;
}

// export-packing JOB_ID --db: the packing of a campaign's job, named by its id; before it is
// prepared, and for an id that is no job, a message that says so.
TEST(ExportPackingE2E, AJobIdNamesItsPackingThroughTheDatabase) {
  testing::TempDir tmp("gs-export-packing-id");
  {
    std::ofstream f(tmp.File("spec.json"));
    f << R"({"name": "by-id", "grid": {"pressure_hat": [2e-3], "gamma0_eff": [0.02],
             "omega_hat_over_2pi": [0.01], "mu": [1.0]}, "system": {"N": 64, "seeds": [4]}})";
  }
  const std::string bin = GRAINSWEEP_BIN;
  const std::string db = tmp.File("db"), data = tmp.File("data");
  ASSERT_EQ(Shell(bin + " submit " + tmp.File("spec.json") + " --db " + db + " > /dev/null"), 0);
  auto store = store::Store::Open(db);
  ASSERT_TRUE(store.ok()) << store.status().ToString();
  auto job = (*store)->GetJob(1);
  ASSERT_TRUE(job.ok()) << job.status().ToString();
  const auto params = ParseJobSpecText(job->params_json);
  ASSERT_TRUE(params.ok());
  const std::string err = tmp.File("err");

  EXPECT_EQ(Shell(bin + " export-packing 1 --db " + db + " --data " + data + " 2> " + err), 2);
  EXPECT_NE(ReadText(err).find("1: its packing is not prepared yet (no " + data + "/prepared/" +
                               PrepKey(params.value) + ".state): run or simulate it first"),
            std::string::npos)
      << ReadText(err);
  EXPECT_EQ(Shell(bin + " export-packing 999 --db " + db + " 2> " + err), 2);
  EXPECT_NE(ReadText(err).find("job 999 does not exist in " + db), std::string::npos)
      << ReadText(err);
  EXPECT_EQ(Shell(bin + " export-packing 1 --db " + tmp.File("none.db") + " 2> " + err), 2);
  EXPECT_NE(ReadText(err).find("no database at"), std::string::npos) << ReadText(err);

  auto prep = RunPreparation(params.value, {data + "/jobs/x", data + "/prepared"}, {}, {});
  ASSERT_TRUE(prep.ok()) << prep.status().ToString();
  ASSERT_EQ(Shell(bin + " export-packing 1 --db " + db + " --data " + data + " -o " +
                  tmp.File("by_id.data")),
            0);
  ASSERT_EQ(Shell(bin + " export-packing " + PrepKey(params.value) + " --data " + data + " -o " +
                  tmp.File("by_key.data")),
            0);
  const std::string by_id = ReadText(tmp.File("by_id.data"));
  const std::string by_key = ReadText(tmp.File("by_key.data"));
  ASSERT_FALSE(by_id.empty());
  EXPECT_EQ(by_id.substr(by_id.find('\n')), by_key.substr(by_key.find('\n')));
}

}  // namespace
}  // namespace gs
