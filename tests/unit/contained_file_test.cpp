// base::ContainedFile and RenameContained (base/contained_file.h) on a real directory holding the
// things a hostile report names: links out at every level, FIFOs, devices, directories, large
// files, paths that climb or start at the root.
#include "base/contained_file.h"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>

#include "common/temp_dir.h"

namespace base {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

class Contained : public ::testing::Test {
 protected:
  void SetUp() override {
    fs::create_directories(Root() + "/jobs/k");
    std::ofstream(Root() + "/jobs/k/result.json") << "inside";
    std::ofstream(dir_.File("outside.txt")) << "outside";
  }
  std::string Root() const { return dir_.File("data"); }
  Result<std::string> Read(const std::string& rel, std::uint64_t max = 1 << 20) {
    auto f = ContainedFile::Open(Root(), rel, max);
    if (!f.ok()) return f.status();
    return f->ReadText(Clock::now() + std::chrono::seconds(5));
  }
  gs::testing::TempDir dir_{"gs-contained"};
};

TEST_F(Contained, APlainFileInsideIsRead) {
  auto text = Read("jobs/k/result.json");
  ASSERT_TRUE(text.ok()) << text.status().ToString();
  EXPECT_EQ(*text, "inside");
}

TEST_F(Contained, PathsOfAnotherShapeAreRefusedBeforeAnythingIsOpened) {
  for (const char* bad :
       {"", "/etc/passwd", "../outside.txt", "jobs/../../outside.txt", "jobs//k/result.json",
        "./jobs/k/result.json", "jobs/k/", "a/b/c/d/e/f/g/h/i"}) {
    EXPECT_EQ(Read(bad).status().code(), StatusCode::kInvalidArgument) << bad;
  }
  EXPECT_EQ(Read(std::string("jobs/k/result.json\0x", 20)).status().code(),
            StatusCode::kInvalidArgument);
}

TEST_F(Contained, ALinkAnywhereOnThePathIsRefusedAndNotFollowed) {
  fs::create_symlink(dir_.File("outside.txt"), Root() + "/jobs/k/link.json");
  fs::create_directory_symlink(dir_.File(""), Root() + "/jobs/up");
  fs::create_symlink("result.json", Root() + "/jobs/k/relative.json");
  for (const char* rel : {"jobs/k/link.json", "jobs/up/outside.txt", "jobs/k/relative.json"}) {
    auto r = Read(rel);
    EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument) << rel;
    EXPECT_NE(r.status().message().find("symbolic link"), std::string::npos)
        << r.status().message();
    EXPECT_EQ(r.status().message().find(dir_.File("")), std::string::npos)
        << "names the link's target: " << r.status().message();
  }
}

TEST_F(Contained, OnlyRegularFilesOfBoundedSizeAreOpened) {
  ASSERT_EQ(mkfifo((Root() + "/jobs/k/fifo").c_str(), 0600), 0);
  auto fifo = Read("jobs/k/fifo");  // returns at once: opened O_NONBLOCK, refused by fstat
  EXPECT_NE(fifo.status().message().find("not a regular file"), std::string::npos);
  EXPECT_NE(Read("jobs/k").status().message(), "");
  EXPECT_FALSE(Read("jobs/k").ok());
  EXPECT_NE(Read("jobs/k/result.json", 3).status().message().find("larger than 3 bytes"),
            std::string::npos);
  EXPECT_EQ(Read("jobs/k/none").status().code(), StatusCode::kNotFound);
}

TEST_F(Contained, ReadingStopsAtItsDeadline) {
  auto f = ContainedFile::Open(Root(), "jobs/k/result.json", 1 << 20);
  ASSERT_TRUE(f.ok());
  auto text = f->ReadText(Clock::now() - std::chrono::seconds(1));
  EXPECT_EQ(text.status().code(), StatusCode::kIOError);
  EXPECT_NE(text.status().message().find("deadline"), std::string::npos);
}

TEST_F(Contained, ARenameMovesTheEntryItselfNeverWhatALinkPointsAt) {
  fs::create_symlink(dir_.File("outside.txt"), Root() + "/jobs/k/link.json");
  ASSERT_TRUE(RenameContained(Root(), "jobs/k/link.json", "jobs/k/link.json.rejected").ok());
  EXPECT_TRUE(fs::is_symlink(Root() + "/jobs/k/link.json.rejected"));
  EXPECT_TRUE(fs::exists(dir_.File("outside.txt"))) << "the target stays where it was";
  fs::create_directory_symlink(dir_.File(""), Root() + "/jobs/up");
  EXPECT_EQ(RenameContained(Root(), "jobs/up/outside.txt", "jobs/k/stolen").code(),
            StatusCode::kInvalidArgument);
  EXPECT_TRUE(fs::exists(dir_.File("outside.txt")));
  EXPECT_FALSE(fs::exists(Root() + "/jobs/k/stolen"));
  EXPECT_EQ(RenameContained(Root(), "../outside.txt", "jobs/k/x").code(),
            StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace base
