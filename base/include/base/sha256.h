// SHA-256 (FIPS 180-4) of bytes in memory, for content keys and file checksums: a thin wrapper
// over OpenSSL's libcrypto (EVP_sha256), which picks the CPU's SHA instructions when it has them.
//
//   Sha256 h; h.Update(part1); h.Update(part2); std::string key = h.HexDigest();
//   Sha256Hex("abc") == "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
//
// Nothing here returns an error: hashing memory fails only when libcrypto cannot allocate its
// context or is broken, and then the process stops with a message (as on running out of memory).
// A Sha256 holds a libcrypto context and is neither copied nor moved.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

struct evp_md_ctx_st;  // EVP_MD_CTX, from <openssl/evp.h>

namespace base {

class Sha256 {
 public:
  using Digest = std::array<std::uint8_t, 32>;

  Sha256();
  ~Sha256();
  Sha256(const Sha256&) = delete;
  Sha256& operator=(const Sha256&) = delete;

  void Update(std::string_view data);
  void Update(const void* data, std::size_t size);
  // Finishes the hash; the object is reset afterwards and may hash a new message.
  Digest Finish();
  std::string HexDigest();  // Finish() as 64 lowercase hex digits

 private:
  struct FreeContext {
    void operator()(evp_md_ctx_st* ctx) const;
  };

  std::unique_ptr<evp_md_ctx_st, FreeContext> ctx_;
};

std::string Sha256Hex(std::string_view data);
std::string ToHex(const Sha256::Digest& digest);

}  // namespace base
