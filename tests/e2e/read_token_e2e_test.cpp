// `grainsweep serve --bind 0.0.0.0 --token-file F` (listening on every address, reached on
// 127.0.0.1): every route but GET /api/health and the status page's files needs the token,
// reads included; --public-read opens the reads again, never the mutating routes. Tests named
// ...WithFakeRunner run grainsweep-fake.
#include "e2e/e2e_common.h"

namespace gs::e2e {
namespace {

constexpr const char* kToken = "e2e-read-token";

std::string TokenFile(const TempDir& dir) {
  WriteFile(dir.File("token"), std::string(kToken) + "\n");
  return dir.File("token");
}

int StatusOf(api::ApiClient& c, const std::string& path) {
  auto r = c.Get(path);
  EXPECT_TRUE(r.ok()) << path << ": " << r.status().ToString();
  return r.ok() ? r->status : -1;
}

TEST(ReadTokenE2E, BeyondLoopbackReadsNeedTheTokenButHealthAndThePageWithFakeRunner) {
  TempDir dir;
  Server server(dir, ServeConfig{1, 50, TokenFile(dir), false, {"--bind", "0.0.0.0"}});
  api::ApiClient anyone(server.Url());
  api::ApiClient holder(server.Url(), kToken);
  api::ApiClient wrong(server.Url(), "not-the-token");
  const std::int64_t id = SubmitOk(holder, SpecText("read-token", 2));
  ASSERT_GT(id, 0);
  WaitCampaign(holder, id, Finished);
  const std::string c = "/api/campaigns/" + std::to_string(id);
  for (const std::string& path :
       {std::string("/api/campaigns"), c, c + "/jobs", c + "/results", c + "/results?format=csv",
        c + "/results?format=json", c + "/fits", std::string("/api/jobs/1"),
        std::string("/metrics")}) {
    EXPECT_EQ(StatusOf(anyone, path), 401) << path;
    EXPECT_EQ(StatusOf(wrong, path), 401) << path;
    EXPECT_EQ(StatusOf(holder, path), 200) << path;
  }
  auto refused = anyone.Get("/api/campaigns");
  ASSERT_TRUE(refused.ok());
  EXPECT_NE(api::ReplyError(*refused).find("bearer token"), std::string::npos) << refused->body;
  for (const char* open : {"/api/health", "/", "/index.html", "/web/chart.umd.min.js"}) {
    EXPECT_EQ(StatusOf(anyone, open), 200) << open;
  }
  auto post = anyone.Post(c + "/cancel", "");
  ASSERT_TRUE(post.ok());
  EXPECT_EQ(post->status, 401);
  EXPECT_NE(ReadFile(dir.File("serve.err")).find("token required)"), std::string::npos);
  EXPECT_EQ(server.Terminate(), 0);
}

TEST(ReadTokenE2E, PublicReadOpensTheReadsAndNotTheMutatingRoutesWithFakeRunner) {
  TempDir dir;
  Server server(dir,
                ServeConfig{1, 50, TokenFile(dir), false, {"--bind", "0.0.0.0", "--public-read"}});
  api::ApiClient anyone(server.Url());
  api::ApiClient holder(server.Url(), kToken);
  const std::int64_t id = SubmitOk(holder, SpecText("public-read", 2));
  ASSERT_GT(id, 0);
  WaitCampaign(anyone, id, Finished);
  const std::string c = "/api/campaigns/" + std::to_string(id);
  for (const std::string& path : {std::string("/api/campaigns"), c, c + "/results?format=csv",
                                  std::string("/metrics"), std::string("/api/health")}) {
    EXPECT_EQ(StatusOf(anyone, path), 200) << path;
  }
  auto submit = anyone.Post("/api/campaigns", SpecText("public-read-2", 2));
  ASSERT_TRUE(submit.ok());
  EXPECT_EQ(submit->status, 401);
  auto resume = anyone.Post(c + "/resume", "");
  ASSERT_TRUE(resume.ok());
  EXPECT_EQ(resume->status, 401);
  EXPECT_NE(ReadFile(dir.File("serve.err")).find("token required on mutating routes"),
            std::string::npos);
  EXPECT_EQ(server.Terminate(), 0);
}

// On loopback (the default --bind) a token guards the mutating routes only, as before.
TEST(ReadTokenE2E, OnLoopbackReadsStayOpenWithATokenWithFakeRunner) {
  TempDir dir;
  Server server(dir, ServeConfig{1, 50, TokenFile(dir), false, {}});
  api::ApiClient anyone(server.Url());
  EXPECT_EQ(StatusOf(anyone, "/api/campaigns"), 200);
  auto submit = anyone.Post("/api/campaigns", SpecText("loopback", 2));
  ASSERT_TRUE(submit.ok());
  EXPECT_EQ(submit->status, 401);
  EXPECT_EQ(server.Terminate(), 0);
}

TEST(ReadTokenE2E, ServeHelpNamesPublicRead) {
  TempDir dir;
  Grainsweep help({"serve", "--help"}, {}, dir.File("help.out"), dir.File("help.err"));
  EXPECT_EQ(help.WaitOrKill(30), 0);
  const std::string text = ReadFile(dir.File("help.out"));
  EXPECT_NE(text.find("--public-read"), std::string::npos) << text;
}

}  // namespace
}  // namespace gs::e2e
