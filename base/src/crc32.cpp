#include "base/crc32.h"

#include <zlib.h>

namespace base {

std::uint32_t Crc32(std::string_view data, std::uint32_t crc) {
  // zlib answers 0 for a null buffer whatever crc it is given; an empty piece must leave a
  // running checksum as it is.
  if (data.empty()) return crc;
  const auto* bytes = reinterpret_cast<const Bytef*>(data.data());
  return static_cast<std::uint32_t>(crc32_z(crc, bytes, data.size()));
}

}  // namespace base
