// Explicit little-endian byte coding, for snapshots and checkpoints.
//
// Every value is a fixed number of bytes, least significant byte first, whatever the host's
// byte order (the bytes are computed with shifts, never copied from memory):
//   u8, u32, u64         unsigned integers of 1, 4, 8 bytes
//   i32, i64             two's complement, as the u32 / u64 of the same bits
//   f64                  the IEEE-754 binary64 bits as a u64 (NaN payloads and -0.0 kept)
//   bool                 one byte, 0 or 1 (the reader refuses any other value)
//   string               u64 length, then that many bytes
//   vector<T>            u64 count, then the elements; T an arithmetic type above (int8 as u8)
// A struct is never copied as memory: its serialiser writes it member by member, or field by
// field through FieldWriter and FieldReader below.
//
// The reader is bounded and its error sticky: a read past the end, a count above its maximum or
// above what the remaining bytes could hold, or a bool byte other than 0 and 1 fails it; every
// later read then fails too and leaves its output as it was; error() names the first failure.
#pragma once

#include <bit>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

namespace base {

class ByteWriter {
 public:
  void PutU8(std::uint8_t v) { buf_.push_back(static_cast<char>(v)); }
  void PutU32(std::uint32_t v) { PutLittleEndian(v, 4); }
  void PutU64(std::uint64_t v) { PutLittleEndian(v, 8); }
  void PutI32(std::int32_t v) { PutU32(static_cast<std::uint32_t>(v)); }
  void PutI64(std::int64_t v) { PutU64(static_cast<std::uint64_t>(v)); }
  void PutF64(double v) { PutU64(std::bit_cast<std::uint64_t>(v)); }
  void PutBool(bool v) { PutU8(v ? 1 : 0); }
  void PutBytes(std::string_view s) { buf_.append(s); }
  void PutString(std::string_view s) {
    PutU64(s.size());
    buf_.append(s);
  }
  template <class T>
  void PutVector(const std::vector<T>& v) {
    PutU64(v.size());
    for (const T& e : v) Put(e);
  }

  // Overwrites the u64 at `offset` (written earlier, e.g. a length not known in advance).
  void PatchU64(std::size_t offset, std::uint64_t v) {
    for (int k = 0; k < 8; ++k) buf_[offset + k] = static_cast<char>((v >> (8 * k)) & 0xffu);
  }
  std::size_t size() const { return buf_.size(); }
  std::string& buffer() { return buf_; }

 private:
  void PutLittleEndian(std::uint64_t v, int bytes) {
    for (int k = 0; k < bytes; ++k) buf_.push_back(static_cast<char>((v >> (8 * k)) & 0xffu));
  }
  template <class T>
  void Put(T v) {
    static_assert(std::is_arithmetic_v<T> && !std::is_same_v<T, bool>);
    if constexpr (std::is_same_v<T, double>) {
      PutF64(v);
    } else if constexpr (std::is_floating_point_v<T>) {
      static_assert(!std::is_floating_point_v<T>, "only f64 is a stored floating type");
    } else if constexpr (sizeof(T) == 1) {
      PutU8(static_cast<std::uint8_t>(v));
    } else if constexpr (sizeof(T) == 4) {
      PutU32(static_cast<std::uint32_t>(v));
    } else {
      static_assert(sizeof(T) == 8, "1, 4 or 8-byte integers only");
      PutU64(static_cast<std::uint64_t>(v));
    }
  }

  std::string buf_;
};

class ByteReader {
 public:
  explicit ByteReader(std::string_view data) : data_(data) {}
  explicit ByteReader(std::string&&) = delete;  // it would read a destroyed temporary

  bool GetU8(std::uint8_t* v) {
    std::uint64_t x = 0;
    if (!GetLittleEndian(&x, 1)) return false;
    *v = static_cast<std::uint8_t>(x);
    return true;
  }
  bool GetU32(std::uint32_t* v) {
    std::uint64_t x = 0;
    if (!GetLittleEndian(&x, 4)) return false;
    *v = static_cast<std::uint32_t>(x);
    return true;
  }
  bool GetU64(std::uint64_t* v) { return GetLittleEndian(v, 8); }
  bool GetI32(std::int32_t* v) {
    std::uint32_t x = 0;
    if (!GetU32(&x)) return false;
    *v = static_cast<std::int32_t>(x);
    return true;
  }
  bool GetI64(std::int64_t* v) {
    std::uint64_t x = 0;
    if (!GetU64(&x)) return false;
    *v = static_cast<std::int64_t>(x);
    return true;
  }
  bool GetF64(double* v) {
    std::uint64_t x = 0;
    if (!GetU64(&x)) return false;
    *v = std::bit_cast<double>(x);
    return true;
  }
  bool GetBool(bool* v) {
    const std::size_t at = pos_;
    std::uint8_t x = 0;
    if (!GetU8(&x)) return false;
    if (x > 1) return Fail("a bool at offset " + std::to_string(at) + " is " + std::to_string(x));
    *v = x != 0;
    return true;
  }
  // The next n bytes, as a view into the input.
  bool GetBytes(std::size_t n, std::string_view* out) {
    if (!Need(n)) return false;
    *out = data_.substr(pos_, n);
    pos_ += n;
    return true;
  }
  bool GetString(std::string* s, std::uint64_t max_len, const char* what) {
    std::uint64_t n = 0;
    if (!GetCount(&n, max_len, 1, what)) return false;
    s->assign(data_.data() + pos_, n);
    pos_ += n;
    return true;
  }
  // A u64 count of elements of at least elem_bytes each, checked against max and against what
  // the remaining bytes can hold, so that no caller allocates for a count the input cannot back.
  bool GetCount(std::uint64_t* n, std::uint64_t max, std::size_t elem_bytes, const char* what) {
    const std::size_t at = pos_;
    std::uint64_t c = 0;
    if (!GetU64(&c)) return false;
    if (c > max) {
      return Fail(std::string("count of ") + what + " at offset " + std::to_string(at) + " is " +
                  std::to_string(c) + " > the maximum " + std::to_string(max));
    }
    if (elem_bytes > 0 && c > remaining() / elem_bytes) {
      return Fail(std::string("count of ") + what + " at offset " + std::to_string(at) + " is " +
                  std::to_string(c) + " but only " + std::to_string(remaining()) +
                  " bytes are left");
    }
    *n = c;
    return true;
  }
  template <class T>
  bool GetVector(std::vector<T>* v, std::uint64_t max, const char* what) {
    static_assert(std::is_arithmetic_v<T> && !std::is_same_v<T, bool>);
    std::uint64_t n = 0;
    if (!GetCount(&n, max, sizeof(T), what)) return false;
    std::vector<T> out(n);
    for (T& e : out) {
      std::uint64_t x = 0;
      GetLittleEndian(&x, sizeof(T));
      if constexpr (std::is_same_v<T, double>) {
        e = std::bit_cast<double>(x);
      } else {
        static_assert(std::is_integral_v<T>, "only f64 is a stored floating type");
        e = static_cast<T>(static_cast<std::make_unsigned_t<T>>(x));
      }
    }
    if (!ok_) return false;
    v->swap(out);
    return true;
  }

  // Fails the reader with `reason` (kept only if it is the first failure); returns false.
  bool Fail(std::string reason) {
    if (ok_) error_ = std::move(reason);
    ok_ = false;
    return false;
  }
  bool ok() const { return ok_; }
  const std::string& error() const { return error_; }
  bool at_end() const { return pos_ == data_.size(); }
  std::size_t offset() const { return pos_; }
  std::size_t remaining() const { return data_.size() - pos_; }

 private:
  bool Need(std::size_t n) {
    if (!ok_) return false;
    if (remaining() < n) {
      return Fail("truncated: " + std::to_string(n) + " bytes needed at offset " +
                  std::to_string(pos_) + ", " + std::to_string(remaining()) + " left");
    }
    return true;
  }
  bool GetLittleEndian(std::uint64_t* v, std::size_t bytes) {
    if (!Need(bytes)) return false;
    std::uint64_t x = 0;
    for (std::size_t k = 0; k < bytes; ++k) {
      x |= static_cast<std::uint64_t>(static_cast<unsigned char>(data_[pos_ + k])) << (8 * k);
    }
    pos_ += bytes;
    *v = x;
    return true;
  }

  std::string_view data_;
  std::size_t pos_ = 0;
  bool ok_ = true;
  std::string error_;
};

// One list of a struct's fields serves both directions: a field visitor
//   template <class S, class F> void VisitFields(S& s, F&& f)  // S the struct, const or not
// calls f(field, field, ...) over the fields in their order in the format, and FieldWriter and
// FieldReader are its two `f`. A field is a double (f64), std::int32_t (i32), std::int64_t (i64),
// std::uint64_t (u64), bool, or Enum8(e, max, "name"): an enum of std::uint8_t as a u8, which the
// reader refuses above max ("name 3 is not 0, 1, 2").
template <class E>
struct EnumField {
  E& value;  // const E when written
  std::uint8_t max;
  const char* name;
};
template <class E>
EnumField<E> Enum8(E& value, std::uint8_t max, const char* name) {
  using Plain = std::remove_const_t<E>;
  static_assert(
      std::is_enum_v<Plain> && std::is_same_v<std::underlying_type_t<Plain>, std::uint8_t>,
      "Enum8 takes an enum of std::uint8_t");
  return {value, max, name};
}
template <class T>
inline constexpr bool kIsEnumField = false;
template <class E>
inline constexpr bool kIsEnumField<EnumField<E>> = true;

// How each field type is written and read.
template <auto put, auto get>
struct Code {
  static constexpr auto kPut = put;
  static constexpr auto kGet = get;
};
template <class T>
struct FieldCode;  // a type without a specialisation is not a field
template <>
struct FieldCode<double> : Code<&ByteWriter::PutF64, &ByteReader::GetF64> {};
template <>
struct FieldCode<bool> : Code<&ByteWriter::PutBool, &ByteReader::GetBool> {};
template <>
struct FieldCode<std::int32_t> : Code<&ByteWriter::PutI32, &ByteReader::GetI32> {};
template <>
struct FieldCode<std::int64_t> : Code<&ByteWriter::PutI64, &ByteReader::GetI64> {};
template <>
struct FieldCode<std::uint64_t> : Code<&ByteWriter::PutU64, &ByteReader::GetU64> {};

class FieldWriter {
 public:
  explicit FieldWriter(ByteWriter& w) : w_(w) {}
  template <class... T>
  void operator()(const T&... fields) {
    (Put(fields), ...);
  }

 private:
  template <class T>
  void Put(const T& v) {
    if constexpr (kIsEnumField<T>) {
      w_.PutU8(static_cast<std::uint8_t>(v.value));
    } else {
      (w_.*FieldCode<T>::kPut)(v);
    }
  }

  ByteWriter& w_;
};

class FieldReader {
 public:
  explicit FieldReader(ByteReader& r) : r_(r) {}
  template <class... T>
  void operator()(T&&... fields) {
    (Get(fields), ...);
  }

 private:
  template <class T>
  void Get(T& v) {
    if constexpr (kIsEnumField<T>) {
      GetEnum(v);
    } else {
      (r_.*FieldCode<T>::kGet)(&v);
    }
  }
  template <class E>
  void GetEnum(const EnumField<E>& e) {
    std::uint8_t x = 0;
    if (!r_.GetU8(&x)) return;
    if (x > e.max) {
      std::string allowed = "0";
      for (int k = 1; k <= e.max; ++k) allowed.append(", ").append(std::to_string(k));
      r_.Fail(std::string(e.name).append(" ").append(std::to_string(x)).append(" is not ") +
              allowed);
      return;
    }
    e.value = static_cast<E>(x);
  }

  ByteReader& r_;
};

}  // namespace base
