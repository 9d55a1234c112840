// Little binary writer/reader for snapshots and checkpoints.
//
// The reader is bounded: every read checks the remaining length, so a truncated or damaged
// buffer yields an error, never a read past the end.
#pragma once

#include <cstdint>
#include <cstring>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

namespace base {

class ByteWriter {
 public:
  // A struct's padding bytes hold whatever the memory held before; they are written as zeros
  // so that the same state always gives the same bytes (and the same CRC).
  template <class T>
  void Put(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    if constexpr (std::is_class_v<T>) {
      T copy = v;
      __builtin_clear_padding(&copy);
      buf_.append(reinterpret_cast<const char*>(&copy), sizeof(T));
    } else {
      buf_.append(reinterpret_cast<const char*>(&v), sizeof(T));
    }
  }
  template <class T>
  void PutVector(const std::vector<T>& v) {
    Put<std::uint64_t>(v.size());
    if constexpr (std::is_class_v<T>) {
      for (const T& e : v) Put(e);
    } else if (!v.empty()) {
      buf_.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
    }
  }
  void PutString(std::string_view s) {
    Put<std::uint64_t>(s.size());
    buf_.append(s);
  }
  std::string& buffer() { return buf_; }

 private:
  std::string buf_;
};

class ByteReader {
 public:
  explicit ByteReader(std::string_view data) : data_(data) {}
  template <class T>
  bool Get(T* v) {
    static_assert(std::is_trivially_copyable_v<T>);
    if (data_.size() - pos_ < sizeof(T)) return Fail();
    std::memcpy(v, data_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return true;
  }
  template <class T>
  bool GetVector(std::vector<T>* v, std::uint64_t max_elems = (1ull << 32)) {
    std::uint64_t n = 0;
    if (!Get(&n) || n > max_elems || n > (data_.size() - pos_) / sizeof(T)) return Fail();
    v->resize(n);
    if (n) std::memcpy(v->data(), data_.data() + pos_, n * sizeof(T));
    pos_ += n * sizeof(T);
    return true;
  }
  bool GetString(std::string* s) {
    std::uint64_t n = 0;
    if (!Get(&n) || n > data_.size() - pos_) return Fail();
    s->assign(data_.data() + pos_, n);
    pos_ += n;
    return true;
  }
  bool ok() const { return ok_; }
  bool at_end() const { return pos_ == data_.size(); }

 private:
  bool Fail() {
    ok_ = false;
    return false;
  }
  std::string_view data_;
  std::size_t pos_ = 0;
  bool ok_ = true;
};

}  // namespace base
