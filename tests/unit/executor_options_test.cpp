// The start-up checks of a daemon that a cluster's nodes reach (cli/executor_options.h): an
// exposed address needs a token, the data directory must be writable, the database is warned
// about on a network file system. And the Slurm executor's state as the health route shows it.
#include "cli/executor_options.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "common/temp_dir.h"

namespace gs::cli {
namespace {

TEST(Exposure, AnAddressOtherThanLoopbackNeedsAToken) {
  for (const char* local : {"127.0.0.1", "127.1.2.3", "::1", "localhost"}) {
    EXPECT_TRUE(CheckExposure(local, false).ok()) << local;
  }
  for (const char* exposed : {"0.0.0.0", "::", "10.1.2.3", "login1"}) {
    base::Status s = CheckExposure(exposed, false);
    EXPECT_EQ(s.code(), base::StatusCode::kInvalidArgument) << exposed;
    EXPECT_NE(s.message().find("--token-file"), std::string::npos) << s.message();
    EXPECT_NE(s.message().find(std::string("--bind ") + exposed), std::string::npos);
    EXPECT_TRUE(CheckExposure(exposed, true).ok()) << exposed;
  }
}

TEST(DataDir, IsCreatedAndProbedAndAFileInItsPlaceIsNamed) {
  gs::testing::TempDir dir("gs-execopt");
  const std::string data = dir.File("a/b/data");
  EXPECT_TRUE(CheckDataDir(data).ok());
  EXPECT_TRUE(std::filesystem::is_directory(data));
  EXPECT_TRUE(std::filesystem::is_empty(data)) << "the probe file is removed";
  const std::string file = dir.File("plain-file");
  std::ofstream(file) << "x";
  base::Status s = CheckDataDir(file + "/sub");
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message().find("--data " + file + "/sub"), std::string::npos) << s.message();
}

TEST(ExecutorState, PilotsAreSummedOverCampaignsAndNoErrorIsNull) {
  executor::ExecutorSnapshot s;
  s.queue_known = true;
  s.pilots[3] = {1, 2};
  s.pilots[7] = {0, 4};
  s.submitted = 9;
  s.given_back = 2;
  nlohmann::json j = executor::SnapshotJson(s);
  EXPECT_EQ(j["kind"], "slurm");
  EXPECT_EQ(j["queue_known"], true);
  EXPECT_EQ(j["pilots"], (nlohmann::json{{"pending", 1}, {"running", 6}}));
  ASSERT_EQ(j["campaigns"].size(), 2u);
  EXPECT_EQ(j["campaigns"][1],
            (nlohmann::json{{"campaign_id", 7}, {"pending", 0}, {"running", 4}}));
  EXPECT_EQ(j["submitted"], 9);
  EXPECT_EQ(j["given_back"], 2);
  EXPECT_TRUE(j["last_error"].is_null());
  s.queue_known = false;
  s.last_error = "squeue failed: Unable to contact slurm controller";
  j = executor::SnapshotJson(s);
  EXPECT_EQ(j["queue_known"], false);
  EXPECT_EQ(j["last_error"], s.last_error);
}

// `run --bind 0.0.0.0` prints the URL the pilots are told, not http://0.0.0.0:P.
TEST(Advertise, TheUrlOfAWildcardBindNamesThisHost) {
  ExecutorFlags f;
  ExecutorContext ctx;
  ctx.port = 8321;
  ctx.bind = "127.0.0.1";
  EXPECT_EQ(AdvertisedUrl(f, ctx), "http://127.0.0.1:8321");
  ctx.bind = "0.0.0.0";
  const std::string url = AdvertisedUrl(f, ctx);
  EXPECT_EQ(url.find("0.0.0.0"), std::string::npos) << url;
  EXPECT_EQ(url.rfind("http://", 0), 0u);
  EXPECT_TRUE(CheckAdvertisedUrl(url).ok()) << "this host's own name resolves here";
  ctx.bind = "::1";
  EXPECT_EQ(AdvertisedUrl(f, ctx), "http://[::1]:8321");
  f.advertise = "http://login2:9000";
  EXPECT_EQ(AdvertisedUrl(f, ctx), "http://login2:9000");
}

TEST(Advertise, AHostThatDoesNotResolveIsRefusedByName) {
  EXPECT_TRUE(CheckAdvertisedUrl("http://127.0.0.1:8321").ok());
  EXPECT_TRUE(CheckAdvertisedUrl("http://[::1]:8321").ok());
  base::Status s = CheckAdvertisedUrl("http://no-such-host.invalid:8321");
  EXPECT_EQ(s.code(), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(s.message().rfind("--advertise http://no-such-host.invalid:8321: ", 0), 0u)
      << s.message();
  EXPECT_FALSE(CheckAdvertisedUrl("https://login2:8321").ok());
  EXPECT_FALSE(CheckAdvertisedUrl("http://login2").ok());
}

TEST(NetworkFileSystem, ALocalDiskGetsNoWarning) {
  gs::testing::TempDir dir("gs-execopt");
  EXPECT_EQ(NetworkFileSystemWarning(dir.File("gs.db")), "");
  EXPECT_EQ(NetworkFileSystemWarning(dir.File("not/yet/there/gs.db")), "");
}

// The warning fires for each network file system it knows, by the statfs type a network mount
// reports (0x6969 is NFS_SUPER_MAGIC), and names the path and what to do; not for local ones.
TEST(NetworkFileSystem, ANetworkMountGetsTheWarningNamingItAndThePath) {
  const std::pair<unsigned long, const char*> network[] = {
      {0x6969UL, "NFS"},          {0x0BD00BD0UL, "Lustre"}, {0x47504653UL, "GPFS"},
      {0xFF534D42UL, "CIFS/SMB"}, {0x517BUL, "CIFS/SMB"},   {0x65735546UL, "FUSE"},
      {0x6B414653UL, "AFS"},      {0x013111A8UL, "IBRIX"},  {0x19830326UL, "BeeGFS"},
  };
  for (const auto& [type, name] : network) {
    SCOPED_TRACE(name);
    const std::string warning = NetworkFileSystemWarning("/shared/gs.db", type);
    EXPECT_NE(
        warning.find(std::string("--db /shared/gs.db is on a network file system (") + name + ")"),
        std::string::npos)
        << warning;
    EXPECT_NE(warning.find("keep the database on the daemon's local disk"), std::string::npos);
  }
  for (unsigned long local : {0xEF53UL /* ext4 */, 0x01021994UL /* tmpfs */, 0x9123683EUL}) {
    EXPECT_EQ(NetworkFileSystemWarning("/local/gs.db", local), "") << std::hex << local;
  }
}

// What serve derives ApiOptions::reads_need_token from: beyond loopback, reads need the token.
TEST(Exposure, LoopbackIsLocalhost127Slash8AndColonColon1AndNothingElse) {
  for (const char* local : {"127.0.0.1", "127.0.0.2", "127.255.255.254", "::1", "localhost"}) {
    EXPECT_TRUE(IsLoopback(local)) << local;
  }
  for (const char* exposed :
       {"0.0.0.0", "::", "10.1.2.3", "128.0.0.1", "::ffff:127.0.0.1", "login1", "", "127.0.0"}) {
    EXPECT_FALSE(IsLoopback(exposed)) << exposed;
  }
}

}  // namespace
}  // namespace gs::cli
