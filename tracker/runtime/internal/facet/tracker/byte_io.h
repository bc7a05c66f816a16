#pragma once
// Little-endian byte writer and bounds-checked reader for facet's binary files (the landmark
// cascades .model / .qmodel, the face model .fmodel, the fits .fits), and whole-file reading and
// atomic writing. The reader never reads past its span: every get reports failure instead
// (fuzz-safe). The build targets are little-endian (x86-64, aarch64): values are copied as they are.

#include <bit>
#include <cstdint>
#include <cstring>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "facet/hal/crc32.h"
#include "facet/hal/error.h"

namespace facet::tracker::io {

static_assert(std::endian::native == std::endian::little, "facet's file formats assume a little-endian host");

class Writer {
 public:
  template <typename T>
  void put(const T& v) {
    raw(&v, sizeof(T));
  }
  template <typename T, typename A>
  void put_all(const std::vector<T, A>& v) {
    raw(v.data(), v.size() * sizeof(T));
  }
  void text(std::string_view s) { raw(s.data(), s.size()); }
  void raw(const void* p, size_t n) {
    const auto* b = static_cast<const uint8_t*>(p);
    bytes_.insert(bytes_.end(), b, b + n);
  }
  std::vector<uint8_t>& buffer() { return bytes_; }
  // Appends the CRC-32 of everything written so far and hands the bytes over.
  std::vector<uint8_t> finish() {
    put(hal::crc32(bytes_));
    return std::move(bytes_);
  }

 private:
  std::vector<uint8_t> bytes_;
};

class Reader {
 public:
  explicit Reader(std::span<const uint8_t> b) : b_(b) {}
  size_t pos() const { return pos_; }
  size_t remaining() const { return b_.size() - pos_; }
  template <typename T>
  bool get(T& v) {
    return raw(&v, sizeof(T));
  }
  template <typename T, typename A>
  bool get_all(std::vector<T, A>& v, size_t n) {
    if (n > remaining() / sizeof(T)) return false;
    v.resize(n);
    return raw(v.data(), n * sizeof(T));
  }
  bool str(size_t n, std::string& s) {
    if (n > remaining()) return false;
    s.assign(reinterpret_cast<const char*>(b_.data() + pos_), n);
    pos_ += n;
    return true;
  }
  bool raw(void* p, size_t n) {
    if (n > remaining()) return false;
    std::memcpy(p, b_.data() + pos_, n);
    pos_ += n;
    return true;
  }

 private:
  std::span<const uint8_t> b_;
  size_t pos_ = 0;
};

// True when the last 4 bytes are the CRC-32 of the rest.
bool crc_ok(std::span<const uint8_t> bytes);

Result<std::vector<uint8_t>> read_file(const std::string& path, const std::string& what);
// Writes through path.tmp + rename, so a reader never sees half a file.
Result<void> write_file(const std::vector<uint8_t>& bytes, const std::string& path, const std::string& what);

}  // namespace facet::tracker::io
