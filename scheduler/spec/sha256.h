// SHA-256 (FIPS 180-4), for content keys and checksums. Byte-oriented, no dependencies.
//
//   Sha256 h; h.Update(part1); h.Update(part2); std::string key = h.HexDigest();
//   Sha256Hex("abc") == "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

namespace gs {

class Sha256 {
 public:
  using Digest = std::array<std::uint8_t, 32>;

  Sha256();
  void Update(std::string_view data);
  void Update(const void* data, std::size_t size);
  // Finishes the hash; the object is reset afterwards and may hash a new message.
  Digest Finish();
  std::string HexDigest();  // Finish() as 64 lowercase hex digits

 private:
  void Reset();
  void Compress(const std::uint8_t* block);

  std::array<std::uint32_t, 8> state_{};
  std::array<std::uint8_t, 64> buffer_{};
  std::size_t buffered_ = 0;
  std::uint64_t total_bytes_ = 0;
};

std::string Sha256Hex(std::string_view data);
std::string ToHex(const Sha256::Digest& digest);

}  // namespace gs
