// CRC-32 (IEEE 802.3, the polynomial of zlib and gzip): the one checksum of every framed file,
// snapshot and checkpoint, computed by zlib's crc32_z. Chainable: Crc32(b, Crc32(a)) ==
// Crc32(a + b); crc 0 starts a checksum, and an empty piece leaves crc as it is.
#pragma once

#include <cstdint>
#include <string_view>

namespace base {

std::uint32_t Crc32(std::string_view data, std::uint32_t crc = 0);

}  // namespace base
