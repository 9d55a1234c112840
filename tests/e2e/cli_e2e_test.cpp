// The command line as a user meets it, each test against the real binary: `export` (CSV that
// pandas and `grainsweep fit` read, JSON, HDF5 that h5py and h5dump read), `extend`, and the
// messages, headers and confirmations of the other subcommands. Tests named ...WithFakeRunner
// run grainsweep-fake (the same command line with the test-only fake runner).
#include <cstdlib>
#include <sstream>

#include "common/hand_plan_spec.h"
#include "dem/version.h"
#include "e2e/e2e_common.h"

#ifndef GS_SOURCE_DIR
#error "GS_SOURCE_DIR must name the source tree"
#endif

namespace gs::e2e {
namespace {

struct Ran {
  int code = -1;
  std::string out, err;
};

// One grainsweep command to its end (fake: grainsweep-fake with fake jobs of 20 ms).
Ran Cli(const TempDir& dir, std::vector<std::string> args, bool fake = true) {
  static int n = 0;
  const std::string out = dir.File("cli" + std::to_string(++n) + ".out");
  const std::string err = dir.File("cli" + std::to_string(n) + ".err");
  Grainsweep p(std::move(args), {"GRAINSWEEP_FAKE_RUNNER_MS=20"}, out, err, fake);
  Ran r;
  r.code = p.WaitOrKill(120);
  r.out = ReadFile(out);
  r.err = ReadFile(err);
  return r;
}

// A shell command's exit status and standard output.
Ran Shell(const std::string& command) {
  Ran r;
  FILE* pipe = popen((command + " 2>&1").c_str(), "r");
  if (pipe == nullptr) return r;
  char buf[4096];
  std::size_t got = 0;
  while ((got = fread(buf, 1, sizeof buf, pipe)) > 0) r.out.append(buf, got);
  const int status = pclose(pipe);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) out.push_back(line);
  return out;
}

std::vector<std::string> Cells(const std::string& line) {
  std::vector<std::string> out;
  std::string cell;
  std::istringstream in(line);
  while (std::getline(in, cell, ',')) out.push_back(cell);
  if (!line.empty() && line.back() == ',') out.emplace_back();
  return out;
}

std::size_t Column(const std::vector<std::string>& header, const std::string& name) {
  for (std::size_t i = 0; i < header.size(); ++i) {
    if (header[i] == name) return i;
  }
  ADD_FAILURE() << "no column " << name;
  return 0;
}

// A campaign of 3 pressures x 8 amplitudes (24 shear jobs, 3 preparations), run to its end.
std::string RunSmallCampaign(const TempDir& dir, const std::string& name = "cli-export") {
  const std::string spec = dir.File(name + ".json");
  WriteFile(spec, SpecText(name, 8, "[1e-3, 2e-3, 4e-3]"));
  Ran run =
      Cli(dir, {"run", spec, "--db", dir.File("db"), "--data", dir.File("data"), "--workers", "2"});
  EXPECT_EQ(run.code, 0) << run.err;
  return spec;
}

TEST(ExportE2E, CsvHasARowPerJobAndFeedsFitToTheSameExponentsWithFakeRunner) {
  TempDir dir;
  RunSmallCampaign(dir);
  Ran csv = Cli(dir, {"export", "1", "--db", dir.File("db"), "--out", dir.File("t.csv")});
  ASSERT_EQ(csv.code, 0) << csv.err;
  const auto lines = Lines(ReadFile(dir.File("t.csv")));
  ASSERT_EQ(lines.size(), 25u);  // the header and one row per shear job, not per preparation
  const auto header = Cells(lines[0]);
  for (const char* name :
       {"job_id", "key", "state", "N", "seed", "mu", "pressure_hat", "gamma0_eff",
        "omega_hat_over_2pi", "storage_modulus", "storage_modulus_err", "loss_modulus",
        "loss_modulus_err", "phi_mean", "phi_mean_err", "zeta_t_c_strain_max_err"}) {
    Column(header, name);
  }
  for (std::size_t i = 1; i < lines.size(); ++i) {
    const auto row = Cells(lines[i]);
    ASSERT_EQ(row.size(), header.size()) << lines[i];
    EXPECT_EQ(row[Column(header, "state")], "done");
    EXPECT_EQ(row[Column(header, "key")].size(), 64u);
    EXPECT_FALSE(row[Column(header, "storage_modulus")].empty());
  }
  // Job ids ascend as numbers.
  EXPECT_LT(std::stoll(Cells(lines[1])[0]), std::stoll(Cells(lines[24])[0]));

  Ran fits = Cli(dir, {"fits", "1", "--db", dir.File("db"), "--json"});
  ASSERT_EQ(fits.code, 0) << fits.err;
  Ran fit = Cli(dir, {"fit", dir.File("t.csv"), "--json"});
  ASSERT_EQ(fit.code, 0) << fit.err;
  const json a = json::parse(fits.out), b = json::parse(fit.out);
  ASSERT_EQ(a.size(), 1u);
  ASSERT_EQ(b.size(), 1u);
  for (const char* q : {"beta_prime", "beta_double_prime"}) {
    ASSERT_TRUE(a[0][q]["value"].is_number()) << a[0][q];
    EXPECT_DOUBLE_EQ(a[0][q]["value"].get<double>(), b[0][q]["value"].get<double>()) << q;
  }
  EXPECT_DOUBLE_EQ(a[0]["g_res"]["offset"]["value"].get<double>(),
                   b[0]["g_res"]["offset"]["value"].get<double>());
  EXPECT_EQ(b[0]["mu"], 1.0);  // the export says mu, Omega and N: the group is not "unknown"
  EXPECT_EQ(b[0]["N"], 64);

  // pandas reads it as it is, with numbers as numbers.
  Ran pandas =
      Shell("/usr/bin/python3 -c \"import pandas as pd; t = pd.read_csv('" + dir.File("t.csv") +
            "'); print(len(t), t.storage_modulus.dtype, t.state.iloc[0], "
            "int(t.groupby('pressure_hat').size().min()))\"");
  EXPECT_EQ(pandas.code, 0) << pandas.out;
  EXPECT_EQ(pandas.out, "24 float64 done 8\n");

  // The lines of docs/files.md that plot G'(gamma0) from an export run as they are.
  const std::string readme = ReadFile(GS_SOURCE_DIR "/docs/files.md");
  const std::size_t from = readme.find("```python\nimport pandas");
  ASSERT_NE(from, std::string::npos);
  const std::size_t begin = readme.find('\n', from) + 1;
  std::string snippet = readme.substr(begin, readme.find("```", begin) - begin);
  snippet.replace(snippet.find("plt.show()"), 10, "plt.savefig('g.png')");
  WriteFile(dir.File("plot.py"), snippet);
  Ran plot = Shell("cd " + dir.File("") + " && MPLBACKEND=Agg /usr/bin/python3 plot.py");
  EXPECT_EQ(plot.code, 0) << plot.out;
  EXPECT_GT(fs::file_size(dir.File("g.png")), 1000u);

  // scripts/figures.py draws from the export.
  Ran figures = Shell("/usr/bin/python3 " GS_SOURCE_DIR "/scripts/figures.py " + dir.File("t.csv") +
                      " --out " + dir.File("figs"));
  EXPECT_EQ(figures.code, 0) << figures.out;
  EXPECT_TRUE(fs::exists(dir.File("figs/storage_modulus_omega1e-3_mu1_N64.png"))) << figures.out;
}

TEST(ExportE2E, JsonAndHdf5HoldTheSameTableWithFakeRunner) {
  TempDir dir;
  RunSmallCampaign(dir);
  Ran csv = Cli(dir, {"export", "1", "--db", dir.File("db")});
  ASSERT_EQ(csv.code, 0) << csv.err;
  Ran js = Cli(dir, {"export", "1", "--db", dir.File("db"), "--format", "json"});
  ASSERT_EQ(js.code, 0) << js.err;
  const json doc = json::parse(js.out);
  ASSERT_EQ(doc["rows"].size(), 24u);
  EXPECT_EQ(doc["columns"].size(), Cells(Lines(csv.out)[0]).size());
  const json& first = doc["rows"][0];
  EXPECT_EQ(first["state"], "done");
  EXPECT_TRUE(first["storage_modulus"].is_number());
  EXPECT_TRUE(first["storage_modulus_m"].is_null());  // the fake runner does not measure it

  Ran h5 = Cli(dir, {"export", "1", "--db", dir.File("db"), "--out", dir.File("t.h5")});
  ASSERT_EQ(h5.code, 0) << h5.err;
  Ran dump = Shell("h5dump -d /storage_modulus " + dir.File("t.h5"));
  EXPECT_EQ(dump.code, 0) << dump.out;
  EXPECT_NE(dump.out.find("DATASPACE  SIMPLE { ( 24 ) / ( 24 ) }"), std::string::npos) << dump.out;
  Ran py = Shell("/usr/bin/python3 -c \"import h5py; f = h5py.File('" + dir.File("t.h5") +
                 "', 'r'); c = list(f.attrs['columns']); print(len(f['job_id']), "
                 "f['state'].asstr()[0], '%.17g' % f['storage_modulus'][0], c[0], "
                 "type(c[0]).__name__, len(c), type(f.attrs['name']).__name__)\"");
  EXPECT_EQ(py.code, 0) << py.out;
  // The column names are an array of str (not one comma-joined string), in the table's order.
  char expected[160];
  std::snprintf(expected, sizeof expected, "24 done %.17g job_id str %zu str\n",
                first["storage_modulus"].get<double>(), doc["columns"].size());
  EXPECT_EQ(py.out, expected);
  Ran attrs = Shell("h5dump -a /columns -a /name " + dir.File("t.h5"));
  EXPECT_NE(attrs.out.find("CSET H5T_CSET_UTF8"), std::string::npos) << attrs.out;
  EXPECT_NE(attrs.out.find("DATASPACE  SIMPLE { ( " + std::to_string(doc["columns"].size())),
            std::string::npos)
      << attrs.out;

  Ran no_out = Cli(dir, {"export", "1", "--db", dir.File("db"), "--format", "hdf5"});
  EXPECT_EQ(no_out.code, 2);
  EXPECT_NE(no_out.err.find("--out"), std::string::npos) << no_out.err;
}

TEST(ExportE2E, JobsNotDoneHaveEmptyResultCellsAndFitSaysSoWithFakeRunner) {
  TempDir dir;
  const std::string spec = dir.File("s.json");
  WriteFile(spec, SpecText("cli-pending", 3));
  Ran submit = Cli(dir, {"submit", spec, "--db", dir.File("db")});
  ASSERT_EQ(submit.code, 0) << submit.err;
  Ran csv = Cli(dir, {"export", "1", "--db", dir.File("db"), "--out", dir.File("t.csv")});
  ASSERT_EQ(csv.code, 0) << csv.err;
  const auto lines = Lines(ReadFile(dir.File("t.csv")));
  ASSERT_EQ(lines.size(), 7u);
  const auto header = Cells(lines[0]);
  const auto row = Cells(lines[1]);
  EXPECT_EQ(row[Column(header, "state")], "pending");
  EXPECT_EQ(row[Column(header, "pressure_hat")], "0.001");
  EXPECT_EQ(row[Column(header, "storage_modulus")], "");
  EXPECT_EQ(row[Column(header, "storage_modulus_err")], "");
  Ran fit = Cli(dir, {"fit", dir.File("t.csv")});
  EXPECT_EQ(fit.code, 2);
  EXPECT_NE(fit.err.find("no done job with moduli in this export"), std::string::npos) << fit.err;
  Ran missing = Cli(dir, {"export", "7", "--db", dir.File("db")});
  EXPECT_EQ(missing.code, 2) << missing.err;
}

TEST(ExportE2E, ServerRoutesGiveTheSameTableAsTheDatabaseWithFakeRunner) {
  TempDir dir;
  Server server(dir, 2, 30);
  api::ApiClient client(server.Url());
  const auto id = SubmitOk(client, SpecText("cli-route", 4));
  WaitCampaign(client, id, Finished);
  auto csv = client.Get("/api/campaigns/" + std::to_string(id) + "/results?format=csv");
  ASSERT_TRUE(csv.ok());
  EXPECT_EQ(csv->status, 200);
  EXPECT_EQ(Lines(csv->body).size(), 9u);
  Ran via_server =
      Cli(dir, {"export", std::to_string(id), "--server", server.Url(), "--format", "csv"});
  ASSERT_EQ(via_server.code, 0) << via_server.err;
  EXPECT_EQ(via_server.out, csv->body);
  json doc = GetJson(client, "/api/campaigns/" + std::to_string(id) + "/results?format=json");
  EXPECT_EQ(doc["rows"].size(), 8u);
  auto bad = client.Get("/api/campaigns/" + std::to_string(id) + "/results?format=xls");
  ASSERT_TRUE(bad.ok());
  EXPECT_EQ(bad->status, 400);
  // Without a format the route keeps its former shape.
  EXPECT_EQ(GetJson(client, "/api/campaigns/" + std::to_string(id) + "/results")["results"].size(),
            8u);
  server.Terminate();
  Ran via_db = Cli(dir, {"export", std::to_string(id), "--db", dir.File("db")});
  EXPECT_EQ(via_db.out, csv->body);
}

// The spec of SpecText with other pressures and the same amplitudes.
std::string Pressures(const std::string& name, const std::string& pressures) {
  return SpecText(name, 5, pressures);
}

TEST(ExtendE2E, AddsTheSpecsPointsReusingDoneJobsAndFitsAgainWithFakeRunner) {
  TempDir dir;
  WriteFile(dir.File("a.json"), Pressures("grow", "[1e-3, 2e-3]"));
  WriteFile(dir.File("other.json"), Pressures("other", "[4e-3]"));
  WriteFile(dir.File("b.json"), Pressures("grow", "[1e-3, 2e-3, 4e-3]"));
  const std::vector<std::string> db = {"--db", dir.File("db"), "--data", dir.File("data")};
  auto with_db = [&](std::vector<std::string> args) {
    args.insert(args.end(), db.begin(), db.end());
    return args;
  };
  ASSERT_EQ(Cli(dir, with_db({"run", dir.File("a.json")})).code, 0);
  ASSERT_EQ(Cli(dir, with_db({"run", dir.File("other.json")})).code, 0);  // campaign 2: P = 4e-3
  const std::string jobs_before = Sql(dir.File("db"), "SELECT COUNT(*) FROM jobs");
  ASSERT_EQ(jobs_before, "18");
  Ran fits_before = Cli(dir, {"fits", "1", "--db", dir.File("db"), "--json"});
  ASSERT_EQ(json::parse(fits_before.out)[0]["job_ids"].size(), 10u);

  Ran extend = Cli(dir, {"extend", "1", dir.File("b.json"), "--db", dir.File("db"), "--json"});
  ASSERT_EQ(extend.code, 0) << extend.err;
  const json r = json::parse(extend.out);
  EXPECT_EQ(r["id"], 1);
  EXPECT_EQ(r["jobs"], 18);
  EXPECT_EQ(r["jobs_added"], 6);  // the preparation and 5 shear jobs of campaign 2, linked
  EXPECT_EQ(r["jobs_new"], 0);
  EXPECT_EQ(r["shear_jobs_done_already"], 5);
  EXPECT_EQ(Sql(dir.File("db"), "SELECT COUNT(*) FROM jobs"), jobs_before);  // nothing to run
  EXPECT_EQ(Sql(dir.File("db"), "SELECT COUNT(*) FROM campaigns"), "2");
  EXPECT_EQ(Sql(dir.File("db"),
                "SELECT COUNT(*) FROM events WHERE campaign_id = 1 AND "
                "to_state = 'extended'"),
            "1");
  // Every added job was done already: the group's fit is final again, from all 15 jobs.
  Ran fits = Cli(dir, {"fits", "1", "--db", dir.File("db"), "--json"});
  const json f = json::parse(fits.out);
  EXPECT_EQ(f[0]["status"], "final") << f[0].dump();
  EXPECT_EQ(f[0]["job_ids"].size(), 15u);
  EXPECT_EQ(f[0]["pressures"], 3) << f[0].dump();
  // The grown campaign is the spec's campaign: running the spec finds it, nothing runs again.
  Ran again = Cli(dir, with_db({"run", dir.File("b.json")}));
  EXPECT_EQ(again.code, 0) << again.err;
  EXPECT_NE(again.err.find("campaign 1 (grow): already done"), std::string::npos) << again.err;
  EXPECT_EQ(Sql(dir.File("db"), "SELECT COUNT(*) FROM campaigns"), "2");
}

TEST(ExtendE2E, ASpecThatDiffersInMoreThanItsGridIsRefusedNamingTheFieldWithFakeRunner) {
  TempDir dir;
  WriteFile(dir.File("a.json"), Pressures("grow", "[1e-3, 2e-3]"));
  ASSERT_EQ(Cli(dir, {"submit", dir.File("a.json"), "--db", dir.File("db")}).code, 0);
  const std::string spec_before = Sql(dir.File("db"), "SELECT spec_json FROM campaigns");
  struct Case {
    std::string spec, expected;
  };
  std::string protocol = Pressures("grow", "[1e-3, 2e-3, 4e-3]");
  const std::string one = "\"cycles_average\": 1";
  protocol.replace(protocol.find(one), one.size(), "\"cycles_average\": 2");
  const Case cases[] = {
      {protocol, "protocol.cycles_average: 1 in campaign 1, 2 in the spec"},
      {Pressures("grow", "[2e-3, 4e-3]"),
       "grid.pressure_hat: 0.001 of campaign 1 is not in the spec"},
      {Pressures("renamed", "[1e-3, 2e-3, 4e-3]"),
       "name: \"grow\" in campaign 1, \"renamed\" in the spec"},
      {SpecText("grow", 4, "[1e-3, 2e-3]"), "grid.gamma0_eff: "},  // other amplitudes
  };
  for (const Case& c : cases) {
    WriteFile(dir.File("b.json"), c.spec);
    Ran r = Cli(dir, {"extend", "1", dir.File("b.json"), "--db", dir.File("db")});
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_NE(r.err.find(c.expected), std::string::npos) << r.err;
  }
  EXPECT_EQ(Sql(dir.File("db"), "SELECT spec_json FROM campaigns"), spec_before);
  EXPECT_EQ(Sql(dir.File("db"), "SELECT COUNT(*) FROM campaign_jobs"), "12");
  Ran unknown = Cli(dir, {"extend", "9", dir.File("a.json"), "--db", dir.File("db")});
  EXPECT_EQ(unknown.code, 2) << unknown.err;
}

TEST(ExtendE2E, TheHttpRouteGrowsACampaignThatThenFinishesAndFitsWithFakeRunner) {
  TempDir dir;
  WriteFile(dir.File("token"), "s3cret\n");
  Server server(dir, 2, 30, dir.File("token"));
  api::ApiClient client(server.Url(), "s3cret");
  const auto id = SubmitOk(client, Pressures("grow-http", "[1e-3, 2e-3]"));
  WaitCampaign(client, id, Finished);
  const std::string path = "/api/campaigns/" + std::to_string(id) + "/extend";
  api::ApiClient anonymous(server.Url());
  auto refused = anonymous.Post(path, Pressures("grow-http", "[1e-3, 2e-3, 4e-3]"));
  ASSERT_TRUE(refused.ok());
  EXPECT_EQ(refused->status, 401);
  auto bad = client.Post(path, Pressures("grow-http", "[4e-3]"));
  ASSERT_TRUE(bad.ok());
  EXPECT_EQ(bad->status, 422) << bad->body;
  EXPECT_NE(bad->body.find("grid.pressure_hat"), std::string::npos) << bad->body;
  auto grown = client.Post(path, Pressures("grow-http", "[1e-3, 2e-3, 4e-3]"));
  ASSERT_TRUE(grown.ok());
  EXPECT_EQ(grown->status, 200) << grown->body;
  EXPECT_EQ(grown->json["jobs_new"], 6);
  json s = WaitCampaign(client, id, Finished);
  EXPECT_EQ(s["jobs"]["done"], 18);
  // The fit follows the last new job; poll briefly for it.
  json fits;
  for (int i = 0; i < 200; ++i) {
    fits = GetJson(client, "/api/campaigns/" + std::to_string(id) + "/fits");
    if (fits[0]["status"] == "final" && fits[0]["job_ids"].size() == 15u) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(25));
  }
  EXPECT_EQ(fits[0]["status"], "final") << fits[0].dump();
  EXPECT_EQ(fits[0]["job_ids"].size(), 15u);
  // The CLI through the server: a grid that is there already adds nothing.
  Ran same = Cli(dir, {"extend", std::to_string(id), dir.File("none"), "--server", server.Url(),
                       "--token-file", dir.File("token")});
  EXPECT_EQ(same.code, 2);  // no such file
  WriteFile(dir.File("b.json"), Pressures("grow-http", "[1e-3, 2e-3, 4e-3]"));
  Ran again = Cli(dir, {"extend", std::to_string(id), dir.File("b.json"), "--server", server.Url(),
                        "--token-file", dir.File("token")});
  EXPECT_EQ(again.code, 0) << again.err;
  EXPECT_NE(again.out.find("0 jobs added"), std::string::npos) << again.out;
}

// The .state files (prepared packings) anywhere under `root`.
std::vector<std::string> StateFiles(const std::string& root) {
  std::vector<std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(root)) {
    if (e.path().extension() == ".state") out.push_back(e.path().string());
  }
  return out;
}

TEST(SimulateE2E, AJobRunWithDataOfAnotherJobsOutReusesItsOnePreparedPacking) {
  TempDir dir;
  const std::string job = R"({"N": 16, "seed": 2, "mu": 1.0, "pressure_hat": 2e-3,
    "omega_hat_over_2pi": 0.05, "protocol": {"cycles_discard": 1, "cycles_average": 1,
    "snapshots": 0}, "gamma0_eff": )";
  WriteFile(dir.File("a.json"), job + "1e-3}");
  WriteFile(dir.File("b.json"), job + "2e-3}");
  Ran a = Cli(dir, {"simulate", dir.File("a.json"), "--out", dir.File("A")}, false);
  ASSERT_EQ(a.code, 0) << a.err;
  const auto first = StateFiles(dir.File("A"));
  ASSERT_EQ(first.size(), 1u);
  EXPECT_EQ(fs::path(first[0]).parent_path(), fs::path(dir.File("A/prepared")));
  const auto written = fs::last_write_time(first[0]);
  Ran b =
      Cli(dir, {"simulate", dir.File("b.json"), "--out", dir.File("B"), "--data", dir.File("A")},
          false);
  ASSERT_EQ(b.code, 0) << b.err;
  EXPECT_EQ(StateFiles(dir.File("A")), first);  // the same one file, not a second copy
  EXPECT_EQ(fs::last_write_time(first[0]), written);
  EXPECT_TRUE(StateFiles(dir.File("B")).empty());
}

bool Has(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

TEST(CommandLineE2E, AnUnknownCommandIsNamedWithTheNearestOne) {
  TempDir dir;
  for (const auto& [word, near] : std::vector<std::pair<std::string, std::string>>{
           {"runn", "run"}, {"stauts", "status"}, {"exprot", "export"}}) {
    Ran r = Cli(dir, {word, "x.json"}, false);
    EXPECT_EQ(r.code, 2);
    EXPECT_TRUE(Has(r.err, "unknown command '" + word + "'; did you mean '" + near + "'?"))
        << r.err;
  }
  Ran far = Cli(dir, {"xyzzy"}, false);
  EXPECT_EQ(far.code, 2);
  EXPECT_TRUE(Has(far.err, "unknown command 'xyzzy'")) << far.err;
  EXPECT_FALSE(Has(far.err, "did you mean")) << far.err;
  EXPECT_TRUE(Has(far.err, "status")) << "the commands are listed: " << far.err;
}

TEST(CommandLineE2E, HelpAndVersionAnswer) {
  TempDir dir;
  Ran help = Cli(dir, {"help"}, false);
  EXPECT_EQ(help.code, 0) << help.err;
  EXPECT_TRUE(Has(help.out, "Usage: grainsweep")) << help.out;
  EXPECT_TRUE(Has(help.out, "export")) << help.out;
  Ran help_status = Cli(dir, {"help", "status"}, false);
  EXPECT_EQ(help_status.code, 0);
  EXPECT_TRUE(Has(help_status.out, "--json")) << help_status.out;
  Ran version = Cli(dir, {"--version"}, false);
  EXPECT_EQ(version.code, 0) << version.err;
  EXPECT_TRUE(Has(version.out, "grainsweep ")) << version.out;
  EXPECT_TRUE(Has(version.out, std::string("engine ") + dem::kEngineVersion)) << version.out;
}

TEST(CommandLineE2E, RangesArePlainIntegersAndAMisspeltOptionGetsTheNearestOne) {
  TempDir dir;
  Ran workers = Cli(dir, {"run", "x.json", "--workers", "abc"}, false);
  EXPECT_EQ(workers.code, 2);
  EXPECT_TRUE(Has(workers.err, "--workers: 'abc' is not an integer in 0..1024")) << workers.err;
  EXPECT_FALSE(Has(workers.err, "179769")) << workers.err;
  Ran steps = Cli(dir, {"bench", "--steps", "0"}, false);
  EXPECT_EQ(steps.code, 2);
  EXPECT_TRUE(Has(steps.err, "--steps: '0' is not an integer in 1..")) << steps.err;
  EXPECT_FALSE(Has(steps.err, "0.000000")) << steps.err;
  Ran worker = Cli(dir, {"run", "x.json", "--worker", "1"}, false);
  EXPECT_EQ(worker.code, 2);
  EXPECT_TRUE(Has(worker.err, "unknown option --worker; did you mean --workers?")) << worker.err;
}

TEST(CommandLineE2E, CommandsThatOnlyReadNeverCreateADatabase) {
  TempDir dir;
  const std::string db = dir.File("nothere.db");
  WriteFile(dir.File("s.json"), SpecText("ro", 3));
  const std::vector<std::vector<std::string>> commands = {
      {"status", "--db", db},      {"status", "1", "--db", db},
      {"fits", "1", "--db", db},   {"verify", "--db", db},
      {"export", "1", "--db", db}, {"cancel", "1", "--db", db},
      {"resume", "1", "--db", db}, {"extend", "1", dir.File("s.json"), "--db", db}};
  for (const auto& c : commands) {
    Ran r = Cli(dir, c, false);
    EXPECT_EQ(r.code, 2) << c[0] << ": " << r.err;
    EXPECT_TRUE(Has(r.err, "no database at " + db)) << c[0] << ": " << r.err;
    EXPECT_FALSE(fs::exists(db)) << c[0] << " created it";
  }
}

TEST(CommandLineE2E, AServerUrlWithoutSchemeOrServerSaysWhy) {
  TempDir dir;
  WriteFile(dir.File("s.json"), SpecText("url", 3));
  const std::string port = std::to_string(FreePort());
  Ran bare = Cli(dir, {"submit", dir.File("s.json"), "--server", "127.0.0.1:" + port}, false);
  EXPECT_EQ(bare.code, 2);
  EXPECT_TRUE(Has(bare.err, "the URL needs its scheme, e.g. http://127.0.0.1:" + port)) << bare.err;
  Ran nobody = Cli(dir, {"status", "--server", "http://127.0.0.1:" + port}, false);
  EXPECT_EQ(nobody.code, 1);
  EXPECT_TRUE(Has(nobody.err, "the connection was refused or failed (is grainsweep serve running"))
      << nobody.err;
}

TEST(CommandLineE2E, StatusHasHeadersAndSubmitCancelResumeConfirmWithFakeRunner) {
  TempDir dir;
  const std::string db = dir.File("db");
  WriteFile(dir.File("s.json"), SpecText("confirm", 3));
  Ran submit = Cli(dir, {"submit", dir.File("s.json"), "--db", db});
  EXPECT_EQ(submit.code, 0) << submit.err;
  EXPECT_EQ(Lines(submit.out).at(0),
            "campaign 1 submitted: 8 jobs, 8 new (grainsweep status 1 follows it)");
  EXPECT_EQ(Lines(submit.out).at(1).rfind("estimate: 6 jobs, ", 0), 0u) << submit.out;
  Ran again = Cli(dir, {"submit", dir.File("s.json"), "--db", db, "--json"});
  json reply = json::parse(again.out);
  EXPECT_EQ(reply["estimate"]["jobs"], 6);
  reply.erase("estimate");
  EXPECT_EQ(reply, json::parse(R"({"id": 1, "created": false, "jobs": 8, "jobs_new": 0})"));
  Ran status = Cli(dir, {"status", "--db", db});
  const auto lines = Lines(status.out);
  ASSERT_EQ(lines.size(), 2u) << status.out;
  EXPECT_EQ(lines[0].substr(0, 9), "ID    NAM");
  EXPECT_TRUE(Has(lines[0], "DONE/TOTAL") && Has(lines[0], "ETA")) << lines[0];
  EXPECT_TRUE(Has(lines[1], "confirm") && Has(lines[1], "0/8")) << lines[1];
  Ran cancel = Cli(dir, {"cancel", "1", "--db", db});
  EXPECT_EQ(cancel.code, 0) << cancel.err;
  EXPECT_TRUE(Has(cancel.out, "campaign 1 (confirm) cancelled: its pending jobs will not run"))
      << cancel.out;
  EXPECT_TRUE(Has(cancel.out, "cancelled 8")) << cancel.out;
  Ran resume = Cli(dir, {"resume", "1", "--db", db, "--json"});
  EXPECT_EQ(resume.code, 0) << resume.err;
  const json r = json::parse(resume.out);
  EXPECT_EQ(r["jobs"]["pending"], 8);
  EXPECT_TRUE(r["eta_s"].is_null()) << "nothing runs: no ETA";
  Ran run = Cli(dir, {"run", dir.File("s.json"), "--db", db, "--data", dir.File("data")});
  EXPECT_EQ(run.code, 0) << run.err;
  EXPECT_TRUE(Has(run.err, "preparations 2/2 · shear 6/6 · 100% · ETA")) << run.err;
}

TEST(CommandLineE2E, AfterAKillOfServeStatusSaysNoLiveProcessHoldsItsRunningJobsWithFakeRunner) {
  TempDir dir;
  // Shear jobs held running at the fake runner's gate, which this test never opens.
  setenv("GRAINSWEEP_FAKE_GATE", dir.File("gate-never-opened").c_str(), 1);
  auto server = std::make_unique<Server>(dir, 2, 300);
  unsetenv("GRAINSWEEP_FAKE_GATE");
  api::ApiClient client(server->Url());
  const auto id = SubmitOk(client, SpecText("killed", 3));
  WaitCampaign(client, id, [](const json& s) { return s["jobs"]["running"].get<int>() > 0; });
  Ran alive = Cli(dir, {"status", std::to_string(id), "--db", dir.File("db"), "--json"});
  EXPECT_EQ(json::parse(alive.out)["running_unheld"], 0) << alive.out;
  server->Kill9();
  Ran dead = Cli(dir, {"status", std::to_string(id), "--db", dir.File("db"), "--json"});
  const json d = json::parse(dead.out);
  EXPECT_GT(d["jobs"]["running"].get<int>(), 0) << dead.out;
  EXPECT_EQ(d["running_unheld"], d["jobs"]["running"]) << dead.out;
  EXPECT_TRUE(d["eta_s"].is_null()) << dead.out;
  Ran text = Cli(dir, {"status", std::to_string(id), "--db", dir.File("db")});
  EXPECT_TRUE(Has(text.out, "of its running jobs are held by no live process")) << text.out;
  EXPECT_TRUE(Has(Lines(text.out)[1], "  -")) << "no ETA: " << text.out;
}

TEST(CommandLineE2E, TheSameSpecAgainIsItsCampaignAndAnotherSpecUnderItsNameWarnsWithFakeRunner) {
  TempDir dir;
  const std::string db = dir.File("db");
  WriteFile(dir.File("s.json"), SpecText("twice", 3));
  ASSERT_EQ(Cli(dir, {"submit", dir.File("s.json"), "--db", db}).code, 0);
  Ran again = Cli(dir, {"submit", dir.File("s.json"), "--db", db});
  EXPECT_EQ(again.code, 0) << again.err;
  EXPECT_EQ(again.out,
            "campaign 1 was submitted before with this spec: it is that campaign, nothing is "
            "added (8 jobs; grainsweep status 1 follows it)\n");
  EXPECT_TRUE(again.err.empty()) << again.err;
  EXPECT_EQ(Lines(Cli(dir, {"status", "--db", db}).out).size(), 2u) << "one campaign";

  WriteFile(dir.File("other.json"), SpecText("twice", 4));
  Ran other = Cli(dir, {"submit", dir.File("other.json"), "--db", db});
  EXPECT_EQ(other.code, 0) << other.err;
  EXPECT_TRUE(Has(other.out, "campaign 2 submitted")) << other.out;
  EXPECT_TRUE(Has(other.err,
                  "grainsweep submit: warning: campaign 1 is named twice too, with another "
                  "spec; this one is new (to add grid points to campaign 1 instead: grainsweep "
                  "extend 1 SPEC.json)"))
      << other.err;
  // Through the API the reply carries the warning.
  Server server(dir);
  WriteFile(dir.File("third.json"), SpecText("twice", 5));
  Ran third = Cli(dir, {"submit", dir.File("third.json"), "--server", server.Url(), "--json"});
  EXPECT_EQ(third.code, 0) << third.err;
  const json reply = json::parse(third.out);
  EXPECT_EQ(reply["id"], 3);
  EXPECT_TRUE(Has(reply.value("warning", ""), "campaigns 1, 2 are named twice too")) << reply;
  Ran same = Cli(dir, {"submit", dir.File("third.json"), "--server", server.Url(), "--json"});
  EXPECT_FALSE(json::parse(same.out).contains("warning")) << same.out;
}

TEST(CommandLineE2E, ArchiveHidesACampaignAndKeepsTheResultsItSharesWithFakeRunner) {
  TempDir dir;
  const std::string db = dir.File("db");
  RunSmallCampaign(dir, "first");
  // The same grid under another name: every job is campaign 1's too.
  WriteFile(dir.File("second.json"), SpecText("second", 8, "[1e-3, 2e-3, 4e-3]"));
  Ran second = Cli(dir, {"run", dir.File("second.json"), "--db", db, "--data", dir.File("data")});
  ASSERT_EQ(second.code, 0) << second.err;

  Ran archive = Cli(dir, {"archive", "1", "--db", db});
  EXPECT_EQ(archive.code, 0) << archive.err;
  EXPECT_TRUE(Has(archive.out,
                  "campaign 1 (first) archived: status and the status page no "
                  "longer list it; its jobs and results are kept"))
      << archive.out;
  Ran listed = Cli(dir, {"status", "--db", db, "--json"});
  ASSERT_EQ(listed.code, 0) << listed.err;
  const json campaigns = json::parse(listed.out)["campaigns"];
  ASSERT_EQ(campaigns.size(), 1u) << listed.out;
  EXPECT_EQ(campaigns[0]["id"], 2);
  Ran archived = Cli(dir, {"status", "--db", db, "--archived"});
  EXPECT_TRUE(Has(archived.out, "first")) << archived.out;
  EXPECT_FALSE(Has(archived.out, "second")) << archived.out;
  // Campaign 2's results, which are campaign 1's too, are all there; so are campaign 1's.
  for (const char* id : {"1", "2"}) {
    Ran csv = Cli(dir, {"export", id, "--db", db});
    EXPECT_EQ(csv.code, 0) << csv.err;
    EXPECT_EQ(Lines(csv.out).size(), 25u) << id;
    EXPECT_FALSE(Has(csv.out, ",pending,")) << id;
  }
  Ran twice = Cli(dir, {"archive", "1", "--db", db});
  EXPECT_EQ(twice.code, 1);
  EXPECT_TRUE(Has(twice.err, "grainsweep archive: campaign 1 is archived already")) << twice.err;

  // Through the API: the list omits it (so the page does), ?archived=1 lists it, unarchive
  // brings it back.
  Server server(dir);
  api::ApiClient client(server.Url());
  EXPECT_EQ(GetJson(client, "/api/campaigns")["campaigns"].size(), 1u);
  const json only = GetJson(client, "/api/campaigns?archived=1")["campaigns"];
  ASSERT_EQ(only.size(), 1u);
  EXPECT_EQ(only[0]["archived"], true);
  auto bad = client.Get("/api/campaigns?archived=yes");
  ASSERT_TRUE(bad.ok());
  EXPECT_EQ(bad->status, 400);
  Ran back = Cli(dir, {"unarchive", "1", "--server", server.Url()});
  EXPECT_EQ(back.code, 0) << back.err;
  EXPECT_TRUE(Has(back.out, "campaign 1 (first) unarchived")) << back.out;
  EXPECT_EQ(GetJson(client, "/api/campaigns")["campaigns"].size(), 2u);
  auto again = client.Post("/api/campaigns/1/unarchive", "");
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(again->status, 409) << again->body;
  auto none = client.Post("/api/campaigns/99/archive", "");
  ASSERT_TRUE(none.ok());
  EXPECT_EQ(none->status, 404) << none->body;
}

TEST(CommandLineE2E, ArchiveThroughTheApiNeedsTheTokenWithFakeRunner) {
  TempDir dir;
  WriteFile(dir.File("token"), "s3cret-token-of-the-test\n");
  Server server(dir, 1, 20, dir.File("token"));
  api::ApiClient with(server.Url(), "s3cret-token-of-the-test");
  const auto id = SubmitOk(with, SpecText("guarded", 3));
  api::ApiClient without(server.Url());
  auto refused = without.Post("/api/campaigns/" + std::to_string(id) + "/archive", "");
  ASSERT_TRUE(refused.ok());
  EXPECT_EQ(refused->status, 401);
  EXPECT_EQ(GetJson(with, "/api/campaigns")["campaigns"].size(), 1u) << "nothing changed";
  Ran archived = Cli(dir, {"archive", std::to_string(id), "--server", server.Url(), "--token-file",
                           dir.File("token"), "--json"});
  EXPECT_EQ(archived.code, 0) << archived.err;
  EXPECT_EQ(json::parse(archived.out)["archived"], true) << archived.out;
  EXPECT_EQ(GetJson(with, "/api/campaigns")["campaigns"].size(), 0u);
}

TEST(CommandLineE2E, ServeOnAPortInUseCreatesNothingWithFakeRunner) {
  TempDir dir;
  Server server(dir);
  const std::string db = dir.File("other.db"), data = dir.File("other-data");
  Ran busy =
      Cli(dir, {"serve", "--db", db, "--data", data, "--port", std::to_string(server.port())});
  EXPECT_EQ(busy.code, 1);
  EXPECT_TRUE(Has(busy.err,
                  "grainsweep serve: cannot listen on 127.0.0.1:" + std::to_string(server.port()) +
                      ": another process listens there already"))
      << busy.err;
  EXPECT_FALSE(fs::exists(db)) << "the database was created";
  EXPECT_FALSE(fs::exists(data)) << "the data directory was created";
}

TEST(CommandLineE2E, ParseErrorsAreInOurWords) {
  TempDir dir;
  Ran id = Cli(dir, {"cancel"}, false);
  EXPECT_EQ(id.code, 2);
  EXPECT_EQ(id.err,
            "grainsweep cancel: ID is missing (the campaign id)\n"
            "(grainsweep help cancel says more)\n");
  Ran db = Cli(dir, {"status", "--db"}, false);
  EXPECT_EQ(db.code, 2);
  EXPECT_TRUE(Has(db.err, "grainsweep status: --db needs a value (the SQLite database")) << db.err;
  Ran word = Cli(dir, {"status", "abc"}, false);
  EXPECT_EQ(word.code, 2);
  EXPECT_TRUE(Has(word.err, "grainsweep status: ID: 'abc' is not an integer")) << word.err;
  Ran both = Cli(dir, {"status", "--db", "x", "--server", "http://x"}, false);
  EXPECT_EQ(both.code, 2);
  EXPECT_TRUE(Has(both.err, "cannot go together: give one")) << both.err;
  for (const Ran& r : {id, db, word, both}) {
    EXPECT_FALSE(Has(r.err, "Run with --help")) << r.err;
    EXPECT_FALSE(Has(r.err, "required")) << r.err;
  }
  Ran help = Cli(dir, {"help"}, false);
  EXPECT_TRUE(Has(help.out, "Exit status: 0 success; 2 bad usage or invalid input")) << help.out;
  EXPECT_TRUE(Has(help.out, "fit: 4 when no group of the table could be fitted")) << help.out;
}

TEST(FitE2E, NothingFittedExitsFourAndMuIsSaidOnlyWhenKnownWithFakeRunner) {
  TempDir dir;
  WriteFile(dir.File("few.csv"),
            "pressure_hat,gamma0_eff,storage_modulus,loss_modulus\n"
            "1e-3,1e-4,0.5,0.01\n1e-3,2e-4,0.49,0.012\n");
  Ran few = Cli(dir, {"fit", dir.File("few.csv")}, false);
  EXPECT_EQ(few.code, 4) << few.err;
  EXPECT_TRUE(Has(few.err, "grainsweep fit: nothing could be fitted in")) << few.err;
  EXPECT_TRUE(Has(few.out, "cannot_fit")) << few.out;
  EXPECT_FALSE(Has(few.out, "(mu = 1)")) << "the table has no mu: " << few.out;
  EXPECT_EQ(Cli(dir, {"fit", dir.File("few.csv"), "--json"}, false).code, 4);

  // A table that fits, with its mu and without: the paper's "(mu = 1)" only beside a known mu.
  RunSmallCampaign(dir);
  ASSERT_EQ(Cli(dir, {"export", "1", "--db", dir.File("db"), "--out", dir.File("t.csv")}).code, 0);
  Ran with_mu = Cli(dir, {"fit", dir.File("t.csv")}, false);
  EXPECT_EQ(with_mu.code, 0) << with_mu.err;
  EXPECT_TRUE(Has(with_mu.out, "(mu = 1)")) << with_mu.out;
  const auto lines = Lines(ReadFile(dir.File("t.csv")));
  const std::size_t mu = Column(Cells(lines[0]), "mu");
  std::string without;
  for (const std::string& line : lines) {
    auto cells = Cells(line);
    cells.erase(cells.begin() + static_cast<std::ptrdiff_t>(mu));
    for (std::size_t i = 0; i < cells.size(); ++i) without += (i ? "," : "") + cells[i];
    without += "\n";
  }
  WriteFile(dir.File("nomu.csv"), without);
  Ran no_mu = Cli(dir, {"fit", dir.File("nomu.csv")}, false);
  EXPECT_EQ(no_mu.code, 0) << no_mu.err;
  EXPECT_TRUE(Has(no_mu.out, "mu=unknown")) << no_mu.out;
  EXPECT_TRUE(Has(no_mu.out, "G'_mu  = ")) << no_mu.out;
  EXPECT_FALSE(Has(no_mu.out, "(mu = 1)")) << no_mu.out;
}

TEST(FitE2E, TheFitsGiveJobIdsAsIntegersWithFakeRunner) {
  TempDir dir;
  RunSmallCampaign(dir);
  Ran fits = Cli(dir, {"fits", "1", "--db", dir.File("db"), "--json"});
  ASSERT_EQ(fits.code, 0) << fits.err;
  const json ids = json::parse(fits.out)[0]["job_ids"];
  ASSERT_EQ(ids.size(), 24u);
  for (const json& id : ids) EXPECT_TRUE(id.is_number_integer()) << id;
}

}  // namespace
}  // namespace gs::e2e

namespace gs::e2e {
namespace {

// The hand-computed spec of plan_test: 24 shear jobs at N = 64, 4 packings, 2000 steps a period.
constexpr const char* kPlanSpec = gs::testing::kHandPlanSpec;

TEST(PlanE2E, PrintsJobsStepsCpuHoursAndWallTimeAndKeepsTheSpeed) {
  TempDir dir;
  WriteFile(dir.File("spec.json"), kPlanSpec);
  fs::create_directories(dir.File("data"));
  Ran j = Cli(
      dir, {"plan", dir.File("spec.json"), "--workers", "3", "--data", dir.File("data"), "--json"},
      false);
  ASSERT_EQ(j.code, 0) << j.err;
  const json e = json::parse(j.out);
  EXPECT_EQ(e["jobs"], 24);
  EXPECT_EQ(e["preparations"], 4);
  EXPECT_EQ(e["shear_particle_steps"]["lo"].get<double>(), 24.0 * 64 * 2000 * 3);
  EXPECT_EQ(e["workers"], 3);
  const double speed = e["speed"]["particle_steps_per_s"].get<double>();
  ASSERT_GT(speed, 0);
  EXPECT_DOUBLE_EQ(e["cpu_hours"]["lo"].get<double>(),
                   e["particle_steps"]["lo"].get<double>() / speed / 3600);
  EXPECT_TRUE(fs::exists(dir.File("data/engine-speed.json")));
  // The second plan reads the kept speed and says where it came from.
  Ran text = Cli(dir, {"plan", dir.File("spec.json"), "--workers", "3", "--data", dir.File("data")},
                 false);
  ASSERT_EQ(text.code, 0) << text.err;
  EXPECT_NE(text.out.find("24 shear jobs"), std::string::npos) << text.out;
  EXPECT_NE(text.out.find("on 3 workers"), std::string::npos) << text.out;
  EXPECT_NE(text.out.find("engine-speed.json"), std::string::npos) << text.out;
}

TEST(PlanE2E, ABadSpecIsRefusedNamingTheField) {
  TempDir dir;
  std::string spec = kPlanSpec;
  spec.replace(spec.find("\"cycles_average\": 2"), 19, "\"cycles_average\": 0");
  WriteFile(dir.File("bad.json"), spec);
  Ran r = Cli(dir, {"plan", dir.File("bad.json")}, false);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("protocol.cycles_average"), std::string::npos) << r.err;
  Ran missing = Cli(dir, {"plan", dir.File("none.json")}, false);
  EXPECT_EQ(missing.code, 2);
}

TEST(PlanE2E, SubmitReportsTheSameEstimateWithFakeRunner) {
  TempDir dir;
  WriteFile(dir.File("spec.json"), kPlanSpec);
  Ran r = Cli(dir, {"submit", dir.File("spec.json"), "--db", dir.File("db"), "--json"});
  ASSERT_EQ(r.code, 0) << r.err;
  const json reply = json::parse(r.out);
  EXPECT_EQ(reply["estimate"]["jobs"], 24);
  EXPECT_EQ(reply["estimate"]["shear_particle_steps"]["hi"].get<double>(), 24.0 * 64 * 2000 * 3);
  // A new campaign's text says it too (the same spec again is its campaign: nothing to estimate).
  Ran text = Cli(dir, {"submit", dir.File("spec.json"), "--db", dir.File("db2")});
  ASSERT_EQ(text.code, 0) << text.err;
  EXPECT_NE(text.out.find("estimate: 24 jobs"), std::string::npos) << text.out;
}

}  // namespace
}  // namespace gs::e2e
