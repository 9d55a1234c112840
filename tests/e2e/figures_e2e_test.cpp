// `grainsweep figures ID` as a user runs it (grainsweep-fake, whose fake jobs finish at once):
// from a database and from a real `serve` on loopback it writes every figure in the formats
// asked, names without '=', the JSON of what each drew with the campaign's fitted window; and it
// refuses plainly a format it does not know, an unknown campaign, one without results, a Python
// that is not there and one without matplotlib.
#include <sys/stat.h>

#include <set>

#include "e2e/e2e_common.h"

namespace gs::e2e {
namespace {

struct Ran {
  int code = -1;
  std::string out, err;
};

Ran Cli(const TempDir& dir, std::vector<std::string> args, std::vector<std::string> env = {}) {
  static int n = 0;
  const std::string out = dir.File("cli" + std::to_string(++n) + ".out");
  const std::string err = dir.File("cli" + std::to_string(n) + ".err");
  env.push_back("GRAINSWEEP_FAKE_RUNNER_MS=20");
  Grainsweep p(std::move(args), env, out, err, true);
  Ran r;
  r.code = p.WaitOrKill(300);
  r.out = ReadFile(out);
  r.err = ReadFile(err);
  return r;
}

std::string Spec() {
  return R"({"name": "figures", "grid": {"pressure_hat": [1e-3, 2e-3, 4e-3],
    "gamma0_eff": {"logspace": {"from": 1e-5, "to": 1e-1, "num": 8}},
    "omega_hat_over_2pi": [1e-3], "mu": [1.0]}, "system": {"N": 64, "seeds": [1]},
    "protocol": {"cycles_discard": 1, "cycles_average": 1}})";
}

const std::vector<std::string> kFigures = {"storage_modulus", "loss_modulus", "storage_collapse",
                                           "loss_collapse", "residual_modulus"};
constexpr const char* kGroup = "_omega1e-3_mu1_N64";

std::set<std::string> Lines(const std::string& text) {
  std::set<std::string> out;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) out.insert(line);
  return out;
}

// Every figure in `formats` and its JSON, listed on stdout and on disk, and the collapse drawn
// with the fit's window over the campaign's three pressures.
void ExpectFigures(const Ran& ran, const std::string& out,
                   const std::vector<std::string>& formats) {
  ASSERT_EQ(ran.code, 0) << ran.err;
  std::set<std::string> expected;
  for (const std::string& name : kFigures) {
    for (const std::string& ext : formats) expected.insert(out + "/" + name + kGroup + "." + ext);
    expected.insert(out + "/" + name + kGroup + ".json");
  }
  EXPECT_EQ(Lines(ran.out), expected) << ran.err;
  for (const std::string& path : expected) {
    EXPECT_GT(fs::exists(path) ? fs::file_size(path) : 0, 1000u) << path;
    EXPECT_EQ(fs::path(path).filename().string().find('='), std::string::npos) << path;
  }
  const json drawn = json::parse(ReadFile(out + "/storage_collapse" + kGroup + ".json"));
  EXPECT_EQ(drawn["series"].size(), 3u);
  EXPECT_TRUE(drawn["window"].is_object()) << drawn.dump();
  EXPECT_TRUE(drawn["master_curve"].is_object());
  EXPECT_EQ(drawn["xlabel"], "$\\gamma_{0,\\mathrm{eff}}/\\hat P^{\\beta'}$");
}

TEST(FiguresCommand, DrawsACampaignFromItsDatabase) {
  TempDir dir;
  WriteFile(dir.File("s.json"), Spec());
  const Ran run = Cli(dir, {"run", dir.File("s.json"), "--db", dir.File("db"), "--data",
                            dir.File("data"), "--workers", "2"});
  ASSERT_EQ(run.code, 0) << run.err;
  const std::string out = dir.File("figs"), scratch = dir.File("tmp");
  fs::create_directory(scratch);
  ExpectFigures(
      Cli(dir, {"figures", "1", "--db", dir.File("db"), "--out", out, "--format", "png,svg"},
          {"TMPDIR=" + scratch}),
      out, {"png", "svg"});
  EXPECT_TRUE(fs::is_empty(scratch)) << "the scratch copies of the table and fits are left";
}

TEST(FiguresCommand, DrawsACampaignFromAServer) {
  TempDir dir;
  Server server(dir, 2, 20);
  api::ApiClient client(server.Url());
  const std::int64_t id = SubmitOk(client, Spec());
  ASSERT_GT(id, 0);
  WaitCampaign(client, id, Finished, 120);
  const std::string out = dir.File("figs");
  ExpectFigures(Cli(dir, {"figures", std::to_string(id), "--server", server.Url(), "--out", out,
                          "--format", "pdf"}),
                out, {"pdf"});
}

TEST(FiguresCommand, RefusesWhatItCannotDoPlainly) {
  TempDir dir;
  WriteFile(dir.File("s.json"), Spec());
  ASSERT_EQ(Cli(dir, {"run", dir.File("s.json"), "--db", dir.File("db"), "--data", dir.File("data"),
                      "--workers", "2"})
                .code,
            0);
  const std::vector<std::string> figures = {"figures",      "1",     "--db",
                                            dir.File("db"), "--out", dir.File("figs")};
  auto with = [&](std::vector<std::string> extra) {
    std::vector<std::string> args = figures;
    args.insert(args.end(), extra.begin(), extra.end());
    return args;
  };
  const Ran gif = Cli(dir, with({"--format", "png,gif"}));
  EXPECT_EQ(gif.code, 2);
  EXPECT_NE(gif.err.find("'gif' is not one of pdf, svg, png"), std::string::npos) << gif.err;

  const Ran unknown = Cli(dir, {"figures", "7", "--db", dir.File("db"), "--out", dir.File("x")});
  EXPECT_EQ(unknown.code, 2) << unknown.err;
  EXPECT_NE(unknown.err.find("grainsweep figures: "), std::string::npos) << unknown.err;

  ASSERT_EQ(Cli(dir, {"submit", dir.File("s.json"), "--db", dir.File("pending.db")}).code, 0);
  const Ran pending = Cli(dir, {"figures", "1", "--db", dir.File("pending.db"), "--out",
                                dir.File("none"), "--format", "png"});
  EXPECT_EQ(pending.code, 1);
  EXPECT_NE(pending.err.find("campaign 1: no finished job"), std::string::npos) << pending.err;

  const std::string missing =
      "figures needs python3-matplotlib: apt-get install python3-matplotlib";
  const Ran nowhere = Cli(dir, figures, {"GS_PYTHON=" + dir.File("no-such-python")});
  EXPECT_EQ(nowhere.code, 1);
  EXPECT_NE(nowhere.err.find("no Python at " + dir.File("no-such-python")), std::string::npos)
      << nowhere.err;
  EXPECT_NE(nowhere.err.find(missing), std::string::npos) << nowhere.err;

  // A Python without Debian's dist-packages, as a system without python3-matplotlib.
  const std::string bare = dir.File("bare-python");
  WriteFile(bare, "#!/bin/sh\nexec /usr/bin/python3 -S \"$@\"\n");
  ASSERT_EQ(chmod(bare.c_str(), 0755), 0);
  const Ran without = Cli(dir, figures, {"GS_PYTHON=" + bare});
  EXPECT_EQ(without.code, 1);
  EXPECT_NE(without.err.find(missing), std::string::npos) << without.err;
  EXPECT_EQ(without.err.find("Traceback"), std::string::npos) << without.err;
  EXPECT_FALSE(fs::exists(dir.File("figs")));
}

}  // namespace
}  // namespace gs::e2e
