// The base library: CRC-32 against its standard check value, random numbers reproducible from
// their seed, durable files that two writers of one path can write at once.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "base/crc32.h"
#include "base/durable_file.h"
#include "base/rng.h"
#include "common/temp_dir.h"

namespace {

TEST(Crc32, MatchesTheStandardCheckValueAndChains) {
  EXPECT_EQ(base::Crc32("123456789"), 0xCBF43926u);  // the check value of CRC-32/ISO-HDLC
  EXPECT_EQ(base::Crc32("6789", base::Crc32("12345")), base::Crc32("123456789"));
  EXPECT_EQ(base::Crc32(""), 0u);
}

TEST(Crc32, AnEmptyPieceLeavesTheRunningChecksumAsItIs) {
  const std::uint32_t crc = base::Crc32("12345");
  EXPECT_EQ(base::Crc32(std::string_view(), crc), crc);  // a null data() as well
  EXPECT_EQ(base::Crc32(std::string(), crc), crc);
  EXPECT_EQ(base::Crc32(std::string_view()), 0u);
}

TEST(Crc32, MatchesKnownValuesOfBinaryDataAndChainsAtEverySplit) {
  std::string bytes;
  for (int i = 0; i < 256; ++i) bytes.push_back(static_cast<char>(i));
  EXPECT_EQ(base::Crc32(bytes), 0x29058C73u);  // zlib's crc32 of the bytes 0..255
  EXPECT_EQ(base::Crc32(std::string(32, '\0')), 0x190A55ADu);
  EXPECT_EQ(base::Crc32(std::string(32, '\xff')), 0xFF6CAB0Bu);
  const std::string_view all(bytes);
  for (std::size_t split = 0; split <= all.size(); ++split) {
    ASSERT_EQ(base::Crc32(all.substr(split), base::Crc32(all.substr(0, split))), 0x29058C73u)
        << "split at " << split;
  }
}

TEST(Rng, SplitMix64MatchesItsReferenceSequence) {
  base::SplitMix64 g(1234567);  // the first outputs of the reference C implementation
  EXPECT_EQ(g.Next(), 6457827717110365317ull);
  EXPECT_EQ(g.Next(), 3203168211198807973ull);
}

TEST(Rng, NormalDeviatesHaveUnitVarianceAndRepeatFromTheirSeed) {
  base::Normal a(7), b(7);
  double sum = 0, sum2 = 0;
  const int n = 200000;
  for (int k = 0; k < n; ++k) {
    const double x = a();
    ASSERT_EQ(x, b());
    sum += x;
    sum2 += x * x;
  }
  // 5 standard errors: sd(mean) = 1/sqrt(n), sd(variance) = sqrt(2/n).
  EXPECT_NEAR(sum / n, 0.0, 5 / std::sqrt(n));
  EXPECT_NEAR(sum2 / n, 1.0, 5 * std::sqrt(2.0 / n));
}

TEST(DurableFile, TempNamesAreUniquePerWriter) {
  EXPECT_NE(base::UniqueTempPath("/x/f"), base::UniqueTempPath("/x/f"));
}

TEST(DurableFile, TwoWritersOfOnePathLeaveOneWholeFileAndNoTempFiles) {
  gs::testing::TempDir dir;
  const std::string path = dir.File("state");
  const std::string a(1 << 20, 'a'), b(1 << 20, 'b');
  for (int round = 0; round < 20; ++round) {
    base::Status sa, sb;
    std::thread ta([&] { sa = base::WriteFileAtomically(path, a); });
    std::thread tb([&] { sb = base::WriteFileAtomically(path, b); });
    ta.join();
    tb.join();
    ASSERT_TRUE(sa.ok()) << sa.ToString();
    ASSERT_TRUE(sb.ok()) << sb.ToString();
    auto text = base::ReadWholeFile(path);
    ASSERT_TRUE(text.ok());
    EXPECT_TRUE(*text == a || *text == b);
  }
  int files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir.File(""))) {
    (void)e;
    ++files;
  }
  EXPECT_EQ(files, 1);
}

TEST(DurableFile, FramedFilesRejectAFlippedByteAndATruncation) {
  gs::testing::TempDir dir;
  const std::string path = dir.File("framed");
  ASSERT_TRUE(base::WriteFramedFile(path, "GSTEST01", "payload bytes").ok());
  auto good = base::ReadFramedFile(path, "GSTEST01");
  ASSERT_TRUE(good.ok());
  EXPECT_EQ(*good, "payload bytes");
  std::string raw = *base::ReadWholeFile(path);
  std::string flipped = raw;
  flipped[18] ^= 0x01;
  ASSERT_TRUE(base::WriteFileAtomically(path, flipped).ok());
  EXPECT_EQ(base::ReadFramedFile(path, "GSTEST01").status().code(), base::StatusCode::kCorruption);
  ASSERT_TRUE(base::WriteFileAtomically(path, raw.substr(0, raw.size() - 3)).ok());
  EXPECT_EQ(base::ReadFramedFile(path, "GSTEST01").status().code(), base::StatusCode::kCorruption);
}

TEST(DurableFile, RenameDurablyMovesAWholeFile) {
  gs::testing::TempDir dir;
  ASSERT_TRUE(base::WriteFileAtomically(dir.File("a"), "contents").ok());
  ASSERT_TRUE(base::RenameDurably(dir.File("a"), dir.File("b")).ok());
  EXPECT_FALSE(base::FileExists(dir.File("a")));
  EXPECT_EQ(*base::ReadWholeFile(dir.File("b")), "contents");
  EXPECT_FALSE(base::RenameDurably(dir.File("missing"), dir.File("c")).ok());
}

}  // namespace
