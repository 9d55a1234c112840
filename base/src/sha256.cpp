#include "base/sha256.h"

#include <openssl/err.h>
#include <openssl/evp.h>

#include <cstdio>
#include <cstdlib>

namespace base {
namespace {

[[noreturn]] void Fail(const char* call) {
  const char* reason = ERR_reason_error_string(ERR_get_error());
  std::fprintf(stderr, "grainsweep: libcrypto's %s failed (%s)\n", call,
               reason != nullptr ? reason : "no reason given");
  std::abort();
}

void Require(int result, const char* call) {
  if (result != 1) Fail(call);
}

}  // namespace

void Sha256::FreeContext::operator()(evp_md_ctx_st* ctx) const {
  EVP_MD_CTX_free(ctx);
}

Sha256::Sha256() : ctx_(EVP_MD_CTX_new()) {
  if (ctx_ == nullptr) Fail("EVP_MD_CTX_new");
  Require(EVP_DigestInit_ex(ctx_.get(), EVP_sha256(), nullptr), "EVP_DigestInit_ex");
}

Sha256::~Sha256() = default;

void Sha256::Update(std::string_view data) {
  Update(data.data(), data.size());
}

void Sha256::Update(const void* data, std::size_t size) {
  Require(EVP_DigestUpdate(ctx_.get(), data, size), "EVP_DigestUpdate");
}

Sha256::Digest Sha256::Finish() {
  Digest out{};
  unsigned int length = 0;
  Require(EVP_DigestFinal_ex(ctx_.get(), out.data(), &length), "EVP_DigestFinal_ex");
  if (length != out.size()) Fail("EVP_DigestFinal_ex");
  Require(EVP_DigestInit_ex(ctx_.get(), EVP_sha256(), nullptr), "EVP_DigestInit_ex");
  return out;
}

std::string Sha256::HexDigest() {
  return ToHex(Finish());
}

std::string ToHex(const Sha256::Digest& digest) {
  static constexpr char kDigits[] = "0123456789abcdef";
  std::string hex;
  hex.reserve(2 * digest.size());
  for (std::uint8_t byte : digest) {
    hex.push_back(kDigits[byte >> 4]);
    hex.push_back(kDigits[byte & 0xf]);
  }
  return hex;
}

// One call and no context on the heap: the many short messages of job keys come here.
std::string Sha256Hex(std::string_view data) {
  Sha256::Digest out{};
  unsigned int length = 0;
  Require(EVP_Digest(data.data(), data.size(), out.data(), &length, EVP_sha256(), nullptr),
          "EVP_Digest");
  if (length != out.size()) Fail("EVP_Digest");
  return ToHex(out);
}

}  // namespace base
