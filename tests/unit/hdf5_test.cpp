#include <gtest/gtest.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "hdf5_file.h"

namespace dem::h5 {
namespace {

namespace fs = std::filesystem;

// A fresh directory per test, removed afterwards.
class Hdf5FileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           ("grainsweep_hdf5_" + std::to_string(::getpid()) + "_" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string PathOf(const std::string& name) const { return (dir_ / name).string(); }

  // A file holding one value of every kind, closed on return.
  std::string WriteSample(const std::string& name) const {
    const std::string path = PathOf(name);
    base::Result<File> file = File::Create(path);
    EXPECT_TRUE(file.ok()) << file.status().ToString();
    const std::vector<double> storage = {0.5, 0.25, 0.125};
    const std::vector<std::int64_t> ids = {7, -3, std::int64_t{1} << 40};
    const std::vector<double> matrix = {1, 2, 3, 4, 5, 6};
    const std::vector<std::string> labels = {"force chain", "", "\xce\xb6_N"};  // zeta_N
    EXPECT_TRUE(file->WriteAttribute("/", "seed", std::int64_t{42}).ok());
    EXPECT_TRUE(file->WriteAttribute("/meta", "pressure_hat", 2e-3).ok());
    EXPECT_TRUE(file->WriteAttribute("/meta", "label", "\xce\xb6_N / <F_N>").ok());
    EXPECT_TRUE(file->WriteDataset("/moduli/per_cycle/storage", storage).ok());
    EXPECT_TRUE(file->WriteDataset("/ids", ids).ok());
    EXPECT_TRUE(file->WriteMatrix("/snap/m", 2, 3, matrix).ok());
    EXPECT_TRUE(file->WriteStringDataset("/labels", labels).ok());
    EXPECT_TRUE(file->Close().ok());
    return path;
  }

  fs::path dir_;
};

TEST_F(Hdf5FileTest, RoundTripsEveryType) {
  const std::string path = WriteSample("all.h5");
  base::Result<File> file = File::Open(path);
  ASSERT_TRUE(file.ok()) << file.status().ToString();

  EXPECT_EQ(*file->ReadAttributeInt("/", "seed"), 42);
  EXPECT_EQ(*file->ReadAttributeDouble("/meta", "pressure_hat"), 2e-3);
  EXPECT_EQ(*file->ReadAttributeString("/meta", "label"), "\xce\xb6_N / <F_N>");
  EXPECT_EQ(*file->ReadDataset("/moduli/per_cycle/storage"),
            (std::vector<double>{0.5, 0.25, 0.125}));
  EXPECT_EQ(*file->ReadDatasetInt("/ids"),
            (std::vector<std::int64_t>{7, -3, std::int64_t{1} << 40}));
  const base::Result<Matrix> m = file->ReadMatrix("/snap/m");
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  EXPECT_EQ(m->rows, 2u);
  EXPECT_EQ(m->cols, 3u);
  EXPECT_EQ(m->data, (std::vector<double>{1, 2, 3, 4, 5, 6}));
  EXPECT_EQ(*file->ReadStringDataset("/labels"),
            (std::vector<std::string>{"force chain", "", "\xce\xb6_N"}));
}

TEST_F(Hdf5FileTest, ExistsSeesGroupsAndDatasetsOnly) {
  base::Result<File> file = File::Open(WriteSample("exists.h5"));
  ASSERT_TRUE(file.ok());
  EXPECT_TRUE(file->Exists("/"));
  EXPECT_TRUE(file->Exists("/moduli"));
  EXPECT_TRUE(file->Exists("/moduli/per_cycle"));
  EXPECT_TRUE(file->Exists("moduli/per_cycle/storage/"));  // normalised
  EXPECT_FALSE(file->Exists("/moduli/loss"));
  EXPECT_FALSE(file->Exists("/nope/deeper"));
  EXPECT_FALSE(file->Exists("/ids/below_a_dataset"));
  EXPECT_FALSE(file->Exists(""));
}

TEST_F(Hdf5FileTest, EmptyAndLargeDatasetsRoundTrip) {
  const std::string path = PathOf("sizes.h5");
  std::vector<double> big(300000);  // 2.4 MB: chunked and deflated
  for (std::size_t i = 0; i < big.size(); ++i) big[i] = 0.001 * static_cast<double>(i % 977);
  std::vector<double> wide(3 * 50000, 1.5);
  {
    base::Result<File> file = File::Create(path);
    ASSERT_TRUE(file.ok());
    ASSERT_TRUE(file->WriteDataset("/empty", std::span<const double>{}).ok());
    ASSERT_TRUE(file->WriteDataset("/big", big).ok());
    ASSERT_TRUE(file->WriteMatrix("/wide", 3, 50000, wide).ok());
  }  // closed by the destructor
  base::Result<File> file = File::Open(path);
  ASSERT_TRUE(file.ok());
  EXPECT_TRUE(file->ReadDataset("/empty")->empty());
  EXPECT_EQ(*file->ReadDataset("/big"), big);
  EXPECT_EQ(file->ReadMatrix("/wide")->data, wide);
  EXPECT_LT(fs::file_size(path), big.size() * sizeof(double) / 2);  // it did compress
}

TEST_F(Hdf5FileTest, WritesReplaceExistingDatasetsAndAttributes) {
  const std::string path = PathOf("replace.h5");
  base::Result<File> file = File::Create(path);
  ASSERT_TRUE(file.ok());
  const std::vector<double> first = {1, 2, 3}, second = {9};
  ASSERT_TRUE(file->WriteDataset("/x", first).ok());
  ASSERT_TRUE(file->WriteDataset("/x", second).ok());
  ASSERT_TRUE(file->WriteAttribute("/x", "unit", "kn").ok());
  ASSERT_TRUE(file->WriteAttribute("/x", "unit", std::int64_t{3}).ok());
  ASSERT_TRUE(file->WriteAttribute("/x", "count", 5).ok());  // any integer type
  EXPECT_EQ(*file->ReadDataset("/x"), second);
  EXPECT_EQ(*file->ReadAttributeInt("/x", "unit"), 3);
  EXPECT_EQ(*file->ReadAttributeInt("/x", "count"), 5);
}

TEST_F(Hdf5FileTest, MissingPathsAreNotFoundAndNameThePath) {
  base::Result<File> file = File::Open(WriteSample("missing.h5"));
  ASSERT_TRUE(file.ok());
  const auto dataset = file->ReadDataset("/moduli/loss");
  EXPECT_EQ(dataset.status().code(), base::StatusCode::kNotFound);
  EXPECT_NE(dataset.status().message().find("/moduli/loss"), std::string::npos);
  EXPECT_NE(dataset.status().message().find("missing.h5"), std::string::npos);
  EXPECT_EQ(file->ReadMatrix("/a/b/c").status().code(), base::StatusCode::kNotFound);
  EXPECT_EQ(file->ReadAttributeDouble("/nope", "x").status().code(), base::StatusCode::kNotFound);
  const auto attr = file->ReadAttributeDouble("/meta", "absent");
  EXPECT_EQ(attr.status().code(), base::StatusCode::kNotFound);
  EXPECT_NE(attr.status().message().find("/meta@absent"), std::string::npos);
}

TEST_F(Hdf5FileTest, WrongKindsAreInvalidArgument) {
  base::Result<File> file = File::Open(WriteSample("kinds.h5"));
  ASSERT_TRUE(file.ok());
  EXPECT_EQ(file->ReadDatasetInt("/moduli/per_cycle/storage").status().code(),
            base::StatusCode::kInvalidArgument);
  EXPECT_EQ(file->ReadDataset("/ids").status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(file->ReadMatrix("/ids").status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(file->ReadDataset("/moduli").status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(file->ReadAttributeString("/", "seed").status().code(),
            base::StatusCode::kInvalidArgument);
  EXPECT_EQ(file->ReadAttributeInt("/meta", "pressure_hat").status().code(),
            base::StatusCode::kInvalidArgument);
}

TEST_F(Hdf5FileTest, BadWritesFailWithoutThrowing) {
  base::Result<File> file = File::Create(PathOf("bad.h5"));
  ASSERT_TRUE(file.ok());
  const std::vector<double> five(5, 1.0);
  EXPECT_EQ(file->WriteMatrix("/m", 2, 3, five).code(), base::StatusCode::kInvalidArgument);
  ASSERT_TRUE(file->WriteDataset("/g/x", five).ok());
  EXPECT_EQ(file->WriteDataset("/g", five).code(), base::StatusCode::kAlreadyExists);
  const base::Status below_dataset = file->WriteDataset("/g/x/y", five);
  EXPECT_EQ(below_dataset.code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(below_dataset.message().find("'/g/x' is not a group"), std::string::npos);
  EXPECT_EQ(file->WriteAttribute("/g/x/y", "a", 1.0).code(), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(file->WriteDataset("", five).code(), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(file->WriteAttribute("/g", "", 1.0).code(), base::StatusCode::kInvalidArgument);
}

TEST_F(Hdf5FileTest, ReadOnlyAndClosedFilesRefuseWork) {
  const std::string path = WriteSample("ro.h5");
  base::Result<File> file = File::Open(path);
  ASSERT_TRUE(file.ok());
  const std::vector<double> one = {1.0};
  EXPECT_EQ(file->WriteDataset("/y", one).code(), base::StatusCode::kFailedPrecondition);
  EXPECT_TRUE(file->Close().ok());
  EXPECT_TRUE(file->Close().ok());  // idempotent
  EXPECT_FALSE(file->is_open());
  EXPECT_EQ(file->ReadDataset("/ids").status().code(), base::StatusCode::kFailedPrecondition);
  EXPECT_EQ(file->Flush().code(), base::StatusCode::kFailedPrecondition);
  EXPECT_FALSE(file->Exists("/"));
}

TEST_F(Hdf5FileTest, MovedFileStaysUsable) {
  base::Result<File> created = File::Create(PathOf("move.h5"));
  ASSERT_TRUE(created.ok());
  File file = std::move(created).value();
  File other = std::move(file);
  const std::vector<double> v = {3.0};
  EXPECT_TRUE(other.WriteDataset("/v", v).ok());
  EXPECT_TRUE(other.Flush().ok());
  EXPECT_EQ(*other.ReadDataset("/v"), v);
}

TEST_F(Hdf5FileTest, OpeningAMissingFileIsNotFound) {
  const base::Result<File> file = File::Open(PathOf("absent.h5"));
  EXPECT_EQ(file.status().code(), base::StatusCode::kNotFound);
  EXPECT_NE(file.status().message().find("absent.h5"), std::string::npos);
}

TEST_F(Hdf5FileTest, CreatingInAMissingDirectoryIsIOError) {
  const base::Result<File> file = File::Create(PathOf("no/such/dir/x.h5"));
  EXPECT_EQ(file.status().code(), base::StatusCode::kIOError);
  EXPECT_NE(file.status().message().find("x.h5"), std::string::npos);
}

TEST_F(Hdf5FileTest, TruncatedFileFailsToOpenWithAClearStatus) {
  const std::string path = PathOf("truncated.h5");
  {
    base::Result<File> file = File::Create(path);
    ASSERT_TRUE(file.ok());
    ASSERT_TRUE(file->WriteDataset("/d", std::vector<double>(20000, 2.0)).ok());
  }
  fs::resize_file(path, fs::file_size(path) / 2);
  const base::Result<File> file = File::Open(path);
  ASSERT_FALSE(file.ok());
  EXPECT_EQ(file.status().code(), base::StatusCode::kCorruption);
  EXPECT_NE(file.status().message().find("truncated.h5"), std::string::npos);
  EXPECT_NE(file.status().message().find("truncated file"), std::string::npos)
      << file.status().message();
}

TEST_F(Hdf5FileTest, NonHdf5FilesAreCorruption) {
  const std::string tiny = PathOf("tiny.h5"), text = PathOf("text.h5");
  {
    base::Result<File> file = File::Create(tiny);
    ASSERT_TRUE(file.ok());
  }
  fs::resize_file(tiny, 4);
  std::ofstream(text) << "not hdf5 at all\n";
  EXPECT_EQ(File::Open(tiny).status().code(), base::StatusCode::kCorruption);
  const base::Result<File> file = File::Open(text);
  EXPECT_EQ(file.status().code(), base::StatusCode::kCorruption);
  EXPECT_NE(file.status().message().find("not an HDF5 file"), std::string::npos);
}

// Runs a shell command and returns its standard output, or nullopt when it fails.
std::optional<std::string> Capture(const std::string& command) {
  FILE* pipe = ::popen(command.c_str(), "r");
  if (pipe == nullptr) return std::nullopt;
  std::string out;
  std::array<char, 256> buffer{};
  while (std::fgets(buffer.data(), buffer.size(), pipe) != nullptr) out += buffer.data();
  return ::pclose(pipe) == 0 ? std::optional(out) : std::nullopt;
}

TEST_F(Hdf5FileTest, H5pyReadsTheFile) {
  const std::string python = "/usr/bin/python3";
  if (!fs::exists(python) || !Capture(python + " -c 'import h5py' 2>/dev/null")) {
    GTEST_SKIP() << "needs /usr/bin/python3 with h5py";
  }
  const std::string path = WriteSample("h5py.h5");
  const std::string script =
      "import h5py\n"
      "f = h5py.File('" +
      path +
      "', 'r')\n"
      "s = lambda x: x.decode() if isinstance(x, bytes) else x\n"
      "print(f.attrs['seed'], f['/meta'].attrs['pressure_hat'])\n"
      "print(type(f['/meta'].attrs['label']).__name__, s(f['/meta'].attrs['label']))\n"
      "print(f['/moduli/per_cycle/storage'][2], f['/ids'][2], f['/ids'].dtype)\n"
      "print(f['/snap/m'].shape, f['/snap/m'][1, 2], f['/snap/m'].dtype)\n"
      "print(s(f['/labels'][2]))\n";
  const auto out = Capture(python + " -c \"" + script + "\" 2>&1");
  ASSERT_TRUE(out.has_value());
  EXPECT_EQ(*out,
            "42 0.002\n"
            "str \xce\xb6_N / <F_N>\n"
            "0.125 1099511627776 int64\n"
            "(2, 3) 6.0 float64\n"
            "\xce\xb6_N\n");
}

TEST_F(Hdf5FileTest, FourThreadsWriteFourFilesAtOnce) {
  constexpr int kThreads = 4, kDatasets = 40, kValues = 500;
  std::vector<std::thread> threads;
  std::array<base::Status, kThreads> results;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      base::Result<File> file = File::Create(PathOf("thread" + std::to_string(t) + ".h5"));
      if (!file.ok()) {
        results[t] = file.status();
        return;
      }
      for (int d = 0; d < kDatasets && results[t].ok(); ++d) {
        const std::vector<double> values(kValues, t * 1000.0 + d);
        const std::string name = "/g" + std::to_string(d % 5) + "/d" + std::to_string(d);
        results[t] = file->WriteDataset(name, values);
        if (results[t].ok()) results[t] = file->WriteAttribute(name, "thread", t);
      }
      if (results[t].ok()) results[t] = file->Close();
    });
  }
  for (std::thread& thread : threads) thread.join();
  for (int t = 0; t < kThreads; ++t) {
    ASSERT_TRUE(results[t].ok()) << results[t].ToString();
    base::Result<File> file = File::Open(PathOf("thread" + std::to_string(t) + ".h5"));
    ASSERT_TRUE(file.ok()) << file.status().ToString();
    for (int d = 0; d < kDatasets; ++d) {
      const std::string name = "/g" + std::to_string(d % 5) + "/d" + std::to_string(d);
      EXPECT_EQ(*file->ReadDataset(name), std::vector<double>(kValues, t * 1000.0 + d));
      EXPECT_EQ(*file->ReadAttributeInt(name, "thread"), t);
    }
  }
}

TEST_F(Hdf5FileTest, PublicCallsWaitForTheProcessWideMutex) {
  // Timing can only make this pass spuriously (a slow thread), never fail spuriously.
  std::atomic<bool> created{false};
  base::MutexLock hold(Mutex());
  std::thread writer([&] {
    base::Result<File> file = File::Create(PathOf("waits.h5"));
    created = file.ok();
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  EXPECT_FALSE(created.load());
  hold.Unlock();
  writer.join();
  EXPECT_TRUE(created.load());
}

}  // namespace
}  // namespace dem::h5
