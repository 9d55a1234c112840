// The status page's routes in-process: the embedded charting library under /web/, and a job's
// recorded files with what the job view draws from its job.h5 (GET /api/jobs/ID/files, /loop,
// /snapshot), served only while the file's bytes match the SHA-256 and size recorded with the
// job's result: a damaged file is 409, a missing or unrecorded one 404.
#include <gtest/gtest.h>
#include <httplib.h>
#include <sys/stat.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "api/server.h"
#include "common/synthetic_job.h"
#include "common/temp_dir.h"
#include "runner/job_files.h"
#include "store/store.h"

namespace gs::api {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr const char* kSpec = R"({"name": "files", "grid": {"pressure_hat": [1e-3],
  "gamma0_eff": [1e-4], "omega_hat_over_2pi": [1e-3], "mu": [1.0]},
  "system": {"N": 64, "seeds": [1]}, "protocol": {"cycles_discard": 1, "cycles_average": 2}})";

json Body(const httplib::Result& r) {
  if (!r) return nullptr;
  auto j = json::parse(r->body, nullptr, false);
  return j.is_discarded() ? json(nullptr) : j;
}

class ApiJobFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    auto s = store::Store::Open(dir_.File("db"));
    ASSERT_TRUE(s.ok()) << s.status().ToString();
    store_ = std::move(s).value();
    ApiOptions ao;
    ao.port = 0;
    ao.data_dir = dir_.File("data");
    server_ = std::make_unique<ApiServer>(*store_, nullptr, ao);
    ASSERT_TRUE(server_->Start().ok());
    client_ = std::make_unique<httplib::Client>("127.0.0.1", server_->port());
    client_->set_read_timeout(10);
  }
  void TearDown() override {
    if (server_) server_->Stop();
  }

  // Submits kSpec, completes its preparation, and completes its shear job recording a
  // synthetic job.h5 at DATA/jobs/k/job.h5. Returns {prep id, shear id}.
  std::pair<std::int64_t, std::int64_t> RunBothJobs() {
    auto posted = client_->Post("/api/campaigns", kSpec, "application/json");
    EXPECT_TRUE(posted && posted->status == 201);
    auto prep = store_->ClaimNext("t", 30);
    EXPECT_TRUE(prep.ok() && prep->has_value());
    EXPECT_TRUE(store_->CompleteJob((*prep)->id, "t", "", {}).ok());
    auto shear = store_->ClaimNext("t", 30);
    EXPECT_TRUE(shear.ok() && shear->has_value());
    const std::string rel = "jobs/" + (*shear)->key + "/job.h5";
    h5_ = (fs::path(dir_.File("data")) / rel).string();
    fs::create_directories(fs::path(h5_).parent_path());
    EXPECT_TRUE(gs::testing::WriteSyntheticJobH5(h5_).ok());
    auto digest = DigestFile("job.h5", h5_);
    EXPECT_TRUE(digest.ok());
    const store::Artifact a{"job.h5", rel, digest->sha256,
                            static_cast<std::int64_t>(digest->bytes)};
    store::ResultColumns columns;
    columns.storage_modulus = 0.55;
    EXPECT_TRUE(
        store_->CompleteJob((*shear)->id, "t", R"({"storage_modulus": 0.55})", columns, {a}).ok());
    sha256_ = digest->sha256;
    return {(*prep)->id, (*shear)->id};
  }

  httplib::Result Get(const std::string& path) { return client_->Get(path.c_str()); }

  gs::testing::TempDir dir_{"gs-api-files"};
  std::unique_ptr<store::Store> store_;
  std::unique_ptr<ApiServer> server_;
  std::unique_ptr<httplib::Client> client_;
  std::string h5_, sha256_;
};

TEST_F(ApiJobFiles, ThePageLoadsTheEmbeddedChartingLibrary) {
  auto page = Get("/");
  ASSERT_TRUE(page);
  for (const char* name : {"chart.umd.min.js", "chartjs-chart-error-bars.umd.js"}) {
    EXPECT_NE(page->body.find(std::string("<script src=\"/web/") + name + "\">"), std::string::npos)
        << name;
    auto lib = Get(std::string("/web/") + name);
    ASSERT_TRUE(lib);
    EXPECT_EQ(lib->status, 200) << name;
    EXPECT_EQ(lib->get_header_value("Content-Type"), "text/javascript; charset=utf-8");
    EXPECT_GT(lib->body.size(), 10000u) << name;
  }
  EXPECT_NE(Get("/web/chart.umd.min.js")->body.find("Chart.js v4"), std::string::npos);
  EXPECT_NE(Get("/web/chartjs-chart-error-bars.umd.js")->body.find("ScatterWithErrorBars"),
            std::string::npos);
  for (const char* path : {"/web/nothing.js", "/web/index.html", "/web/"}) {
    auto r = Get(path);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 404) << path;
  }
}

TEST_F(ApiJobFiles, AJobsFilesLoopAndSnapshotFromItsVerifiedJobH5) {
  const auto [prep, shear] = RunBothJobs();
  const std::string base = "/api/jobs/" + std::to_string(shear);
  auto files = Body(Get(base + "/files"));
  ASSERT_EQ(files["files"].size(), 1u) << files.dump();
  EXPECT_EQ(files["files"][0]["name"], "job.h5");
  EXPECT_EQ(files["files"][0]["sha256"], sha256_);

  auto loop = Get(base + "/loop");
  ASSERT_TRUE(loop);
  ASSERT_EQ(loop->status, 200) << loop->body;
  const json l = Body(loop);
  EXPECT_EQ(l["job_id"], shear);
  EXPECT_EQ(l["cycles"].size(), 2u);
  EXPECT_EQ(l["per_cycle"]["storage_modulus"], json({0.5, 0.6}));

  auto snap = Get(base + "/snapshot?index=0");
  ASSERT_EQ(snap->status, 200) << snap->body;
  EXPECT_EQ(Body(snap)["count"], 2);
  EXPECT_EQ(Body(snap)["contacts"]["fn"].size(), 3u);
  EXPECT_EQ(Get(base + "/snapshot")->status, 200) << "index defaults to 0";
  auto beyond = Get(base + "/snapshot?index=2");
  EXPECT_EQ(beyond->status, 404);
  EXPECT_NE(Body(beyond)["error"].get<std::string>().find("no snapshot 2"), std::string::npos);
  for (const char* q : {"?index=-1", "?index=x", "?index=5000"}) {
    auto r = Get(base + "/snapshot" + q);
    EXPECT_EQ(r->status, 400) << q;
    EXPECT_NE(Body(r)["error"].get<std::string>().find("index"), std::string::npos) << q;
  }

  // A preparation records no job.h5; an unknown job is 404.
  const std::string p = "/api/jobs/" + std::to_string(prep);
  EXPECT_EQ(Body(Get(p + "/files"))["files"], json::array());
  auto none = Get(p + "/loop");
  EXPECT_EQ(none->status, 404);
  EXPECT_NE(Body(none)["error"].get<std::string>().find("has no recorded job.h5"),
            std::string::npos)
      << none->body;
  for (const char* route : {"/files", "/loop", "/snapshot"}) {
    EXPECT_EQ(Get(std::string("/api/jobs/999") + route)->status, 404) << route;
  }
}

TEST_F(ApiJobFiles, AJobH5ThatNoLongerMatchesItsChecksumIsRefused) {
  const auto [prep, shear] = RunBothJobs();
  const std::string base = "/api/jobs/" + std::to_string(shear);
  ASSERT_EQ(Get(base + "/loop")->status, 200);
  std::string bytes;
  {
    std::ifstream in(h5_, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  std::string flipped = bytes;
  flipped[flipped.size() / 2] = static_cast<char>(flipped[flipped.size() / 2] ^ 0x10);
  std::ofstream(h5_, std::ios::binary | std::ios::trunc) << flipped;
  for (const char* route : {"/loop", "/snapshot"}) {
    auto r = Get(base + route);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 409) << route;
    const std::string error = Body(r)["error"];
    EXPECT_NE(error.find("does not match the checksum recorded with its result"), std::string::npos)
        << error;
    EXPECT_NE(error.find("recorded " + sha256_), std::string::npos) << error;
  }
  // One byte more: the size differs too.
  std::ofstream(h5_, std::ios::binary | std::ios::trunc) << bytes << 'x';
  EXPECT_EQ(Get(base + "/loop")->status, 409);
  std::ofstream(h5_, std::ios::binary | std::ios::trunc) << bytes;
  EXPECT_EQ(Get(base + "/loop")->status, 200) << "the recorded bytes again";
  // A link in its place, even to a copy of the very bytes recorded, or a FIFO: refused at once,
  // never opened, and the link's target never described.
  const std::string outside = dir_.File("outside.h5");
  std::ofstream(outside, std::ios::binary) << bytes;
  fs::remove(h5_);
  fs::create_symlink(outside, h5_);
  auto linked = Get(base + "/loop");
  EXPECT_EQ(linked->status, 409) << linked->body;
  EXPECT_NE(Body(linked)["error"].get<std::string>().find("symbolic link"), std::string::npos)
      << linked->body;
  EXPECT_EQ(linked->body.find(outside), std::string::npos) << linked->body;
  fs::remove(h5_);
  ASSERT_EQ(mkfifo(h5_.c_str(), 0600), 0);
  auto fifo = Get(base + "/loop");  // a handler held by the FIFO would time the client out
  ASSERT_TRUE(fifo);
  EXPECT_EQ(fifo->status, 409) << fifo->body;
  fs::remove(h5_);
  auto missing = Get(base + "/loop");
  EXPECT_EQ(missing->status, 404);
  const std::string rel = "jobs/" + store_->GetJob(shear)->key + "/job.h5";
  EXPECT_NE(Body(missing)["error"].get<std::string>().find(rel), std::string::npos)
      << missing->body;
}

}  // namespace
}  // namespace gs::api
