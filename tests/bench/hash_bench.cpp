// Hashing benchmark (not a test): how fast the checksums of a finished job's files are made.
// Prints one line per figure, the median of R passes, in MB/s (10^6 bytes per second), with
// the digest so that two builds can be seen to agree.
//
//   hash_bench [--repeat R]
//
// 1. sha256_64MiB: SHA-256 over a 64 MiB buffer, fed in 1 MiB pieces as DigestFile reads files.
// 2. sha256_job_files: SHA-256 over 20 MB, the size of a job's job.h5 and result.json together.
// 3. crc32_64MiB: base::Crc32 over a 64 MiB buffer, chained over 1 MiB pieces.
#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <string_view>
#include <vector>

#include "base/crc32.h"
#include "base/sha256.h"

namespace {

using Clock = std::chrono::steady_clock;
constexpr std::size_t kPiece = 1 << 20;

std::string NoiseBytes(std::size_t size) {
  std::string bytes(size, '\0');
  std::uint64_t x = 0x9e3779b97f4a7c15ull;
  for (char& c : bytes) {
    x = x * 6364136223846793005ull + 1442695040888963407ull;
    c = static_cast<char>(x >> 56);
  }
  return bytes;
}

std::string Sha256InPieces(std::string_view data) {
  base::Sha256 hash;
  for (std::size_t at = 0; at < data.size(); at += kPiece) hash.Update(data.substr(at, kPiece));
  return hash.HexDigest();
}

std::string Crc32InPieces(std::string_view data) {
  std::uint32_t crc = 0;
  for (std::size_t at = 0; at < data.size(); at += kPiece)
    crc = base::Crc32(data.substr(at, kPiece), crc);
  char hex[9];
  std::snprintf(hex, sizeof hex, "%08x", crc);
  return hex;
}

template <typename Hash>
void Report(const char* name, std::string_view data, int repeat, Hash hash) {
  std::vector<double> seconds;
  std::string digest;
  for (int r = 0; r < repeat; ++r) {
    const auto t0 = Clock::now();
    digest = hash(data);
    seconds.push_back(std::chrono::duration<double>(Clock::now() - t0).count());
  }
  std::sort(seconds.begin(), seconds.end());
  const double median = seconds[seconds.size() / 2];
  std::printf("%-17s %9zu bytes  %8.1f MB/s  %7.2f ms  %s\n", name, data.size(),
              static_cast<double>(data.size()) / median / 1e6, median * 1e3, digest.c_str());
}

}  // namespace

int main(int argc, char** argv) {
  int repeat = 5;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--repeat") == 0 && i + 1 < argc) {
      repeat = std::max(1, std::atoi(argv[++i]));
    } else {
      std::fprintf(stderr, "usage: hash_bench [--repeat R]\n");
      return 2;
    }
  }
  const std::string big = NoiseBytes(std::size_t{64} << 20);
  const std::string job_files = NoiseBytes(20'000'000);
  Report("sha256_64MiB", big, repeat, Sha256InPieces);
  Report("sha256_job_files", job_files, repeat, Sha256InPieces);
  Report("crc32_64MiB", big, repeat, Crc32InPieces);
  return 0;
}
