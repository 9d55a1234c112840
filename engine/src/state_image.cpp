#include "state_image.h"

#include <cstdio>

#include "base/crc32.h"

namespace dem::state {
namespace {

constexpr std::string_view kMagic(kStateMagic, 8);
constexpr std::size_t kCrcBytes = 4;

// Magics of the images before format versions were recorded (format 1: raw struct copies).
struct OldMagic {
  const char* magic;
  Kind kind;
};
constexpr OldMagic kFormat1Magics[] = {
    {"GSWORLD2", Kind::kWorld}, {"GSPREP01", Kind::kPreparation}, {"GSSHEAR1", Kind::kShear}};

std::string Refusal(Kind kind, std::uint32_t format, const std::string& by) {
  return std::string(KindName(kind)) + " state written by " + by + " in format " +
         std::to_string(format) + "; this engine (" + EngineVersion() + ") reads format " +
         std::to_string(kStateFormatVersion);
}

}  // namespace

const char* KindName(Kind kind) {
  switch (kind) {
    case Kind::kWorld:
      return "world";
    case Kind::kPreparation:
      return "preparation";
    case Kind::kShear:
      return "shear";
  }
  return "unknown";
}

base::Result<Header> ReadHeader(std::string_view image) {
  if (image.size() < kMagic.size()) {
    return base::Status::Corruption("not a state image: " + std::to_string(image.size()) +
                                    " bytes, too short for the magic");
  }
  if (image.substr(0, kMagic.size()) != kMagic) {
    return base::Status::Corruption("not a state image: magic " + Printable(image.substr(0, 8)) +
                                    " is not \"GS-STATE\"");
  }
  base::ByteReader r(image.substr(kMagic.size()));
  Header h;
  std::uint32_t n = 0;
  std::string_view engine;
  r.GetU32(&h.format);
  r.GetU32(&h.kind);
  r.GetU32(&n);
  if (r.ok() && n > kMaxEngineVersionBytes) {
    r.Fail("engine version string of " + std::to_string(n) + " bytes > " +
           std::to_string(kMaxEngineVersionBytes));
  }
  r.GetBytes(n, &engine);
  r.GetU64(&h.body_length);
  if (!r.ok()) return base::Status::Corruption("state image header: " + r.error());
  h.engine.assign(engine);
  h.bytes = kMagic.size() + r.offset();
  return h;
}

ImageWriter::ImageWriter(Kind kind, std::uint32_t format, std::string_view engine) {
  w_.PutBytes(kMagic);
  w_.PutU32(format);
  w_.PutU32(static_cast<std::uint32_t>(kind));
  w_.PutU32(static_cast<std::uint32_t>(engine.size()));
  w_.PutBytes(engine);
  body_length_at_ = w_.size();
  w_.PutU64(0);
}

std::string ImageWriter::Finish() && {
  w_.PatchU64(body_length_at_, w_.size() - body_length_at_ - 8);
  w_.PutU32(base::Crc32(w_.buffer()));
  return std::move(w_.buffer());
}

base::Result<ImageReader> ImageReader::Open(std::string_view image, Kind kind) {
  const std::string what = std::string(KindName(kind)) + " state: ";
  for (const OldMagic& old : kFormat1Magics) {
    if (image.substr(0, 8) == old.magic) {
      return base::Status::FailedPrecondition(
          Refusal(old.kind, 1, "an engine before format versions (it records no engine version)"));
    }
  }
  auto header = ReadHeader(image);
  if (!header.ok()) return base::Status::Corruption(what + header.status().message());
  const Header& h = *header;
  const Kind found = static_cast<Kind>(h.kind);
  const std::string found_name =
      h.kind >= 1 && h.kind <= 3 ? KindName(found) : "kind " + std::to_string(h.kind);
  if (h.format != kStateFormatVersion) {
    return base::Status::FailedPrecondition(
        Refusal(h.kind >= 1 && h.kind <= 3 ? found : kind, h.format, "engine " + h.engine));
  }
  if (found != kind) {
    return base::Status::Corruption(what + "the image holds a " + found_name + " state");
  }
  const std::uint64_t have = image.size() - h.bytes;  // body and CRC
  if (have < kCrcBytes || have - kCrcBytes < h.body_length) {
    return base::Status::Corruption(what + "truncated: the header announces " +
                                    std::to_string(h.body_length) + " body bytes, " +
                                    std::to_string(have < kCrcBytes ? 0 : have - kCrcBytes) +
                                    " are present before the checksum");
  }
  if (have - kCrcBytes > h.body_length) {
    return base::Status::Corruption(what + "trailing bytes after the checksum (" +
                                    std::to_string(have - kCrcBytes - h.body_length) + ")");
  }
  const std::size_t crc_at = image.size() - kCrcBytes;
  base::ByteReader crc_reader(image.substr(crc_at));
  std::uint32_t stored = 0;
  crc_reader.GetU32(&stored);
  const std::uint32_t computed = base::Crc32(image.substr(0, crc_at));
  if (stored != computed) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "checksum mismatch (stored %08x, computed %08x)", stored,
                  computed);
    return base::Status::Corruption(what + buf);
  }
  return ImageReader(image.substr(h.bytes, h.body_length), kind);
}

base::Status ImageReader::Finish() {
  if (body_.ok() && !body_.at_end()) {
    body_.Fail(std::to_string(body_.remaining()) + " bytes after the last section");
  }
  if (!body_.ok())
    return base::Status::Corruption(std::string(KindName(kind_)) + " state: " + body_.error());
  return base::Status::Ok();
}

std::string Printable(std::string_view bytes) {
  std::string out = "\"";
  for (char c : bytes) {
    if (c >= 0x20 && c < 0x7f) {
      out += c;
    } else {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\x%02x", static_cast<unsigned char>(c));
      out += buf;
    }
  }
  return out + "\"";
}

}  // namespace dem::state
