// The envelope of a state image (dem/state_format.h): header, tagged sections, CRC-32.
//
// ImageWriter lays out the header and patches in the lengths; ImageReader checks the header,
// the length and the checksum before it hands out any section, and every section must be read
// to its last byte. Errors come back as one Status naming the image kind, the section and the
// reason.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "base/bytes.h"
#include "base/status.h"
#include "dem/state_format.h"
#include "dem/version.h"

namespace dem::state {

enum class Kind : std::uint32_t { kWorld = 1, kPreparation = 2, kShear = 3 };
const char* KindName(Kind kind);                // "world", "preparation", "shear"
std::string Printable(std::string_view bytes);  // quoted, non-ASCII bytes as \xNN

// The longest engine version string an image may name.
inline constexpr std::uint32_t kMaxEngineVersionBytes = 64;

struct Header {
  std::uint32_t format = 0;
  std::uint32_t kind = 0;
  std::string engine;     // the writer's dem::EngineVersion()
  std::size_t bytes = 0;  // header size, up to and including the body length
  std::uint64_t body_length = 0;
};

// The frozen prefix of any image: magic, format, kind, engine version, body length. Fails on a
// wrong magic or a header cut short; says nothing about the rest.
base::Result<Header> ReadHeader(std::string_view image);

class ImageWriter {
 public:
  // format and engine are for tests that make images of other versions.
  explicit ImageWriter(Kind kind, std::uint32_t format = kStateFormatVersion,
                       std::string_view engine = EngineVersion());

  // Writes the section `tag`: fill(base::ByteWriter&) writes its payload.
  template <class F>
  void Section(const char (&tag)[5], F&& fill) {
    w_.PutBytes(std::string_view(tag, 4));
    const std::size_t at = w_.size();
    w_.PutU64(0);
    fill(w_);
    w_.PatchU64(at, w_.size() - at - 8);
  }
  // The finished image: body length and CRC-32 filled in.
  std::string Finish() &&;

 private:
  base::ByteWriter w_;
  std::size_t body_length_at_ = 0;
};

class ImageReader {
 public:
  // Checks magic, format version, kind, length and checksum.
  static base::Result<ImageReader> Open(std::string_view image, Kind kind);

  // Reads the section `tag`, which must come next: parse(base::ByteReader&) reads its payload
  // and may Fail() it with a structural reason; it must consume the payload exactly. After a
  // failure, later sections are skipped.
  template <class F>
  void Section(const char (&tag)[5], F&& parse) {
    if (!body_.ok()) return;
    const std::string name(tag, 4);
    if (body_.remaining() < 12) {
      body_.Fail("section " + name + " missing: " + std::to_string(body_.remaining()) +
                 " bytes left");
      return;
    }
    std::string_view found, payload;
    std::uint64_t length = 0;
    body_.GetBytes(4, &found);
    body_.GetU64(&length);
    if (found != name) {
      body_.Fail("expected section " + name + ", found " + Printable(found));
      return;
    }
    if (length > body_.remaining()) {
      body_.Fail("section " + name + " announces " + std::to_string(length) + " bytes, " +
                 std::to_string(body_.remaining()) + " are left");
      return;
    }
    body_.GetBytes(length, &payload);
    base::ByteReader r(payload);
    parse(r);
    if (r.ok() && !r.at_end()) {
      r.Fail(std::to_string(r.remaining()) + " bytes left over at the end of the section");
    }
    if (!r.ok()) body_.Fail("section " + name + ": " + r.error());
  }
  // Ok when every section was read and nothing follows the last one.
  base::Status Finish();

 private:
  ImageReader(std::string_view body, Kind kind) : body_(body), kind_(kind) {}

  base::ByteReader body_;
  Kind kind_;
};

}  // namespace dem::state
