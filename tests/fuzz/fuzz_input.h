#pragma once
// Reading a fuzz target's input as a sequence of events: bytes past the end read as 0, take()
// gives at most what is left.

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <string>

namespace facet::fuzz {

struct Input {
  const uint8_t* p;
  size_t n, i = 0;
  bool more() const { return i < n; }
  uint8_t byte() { return i < n ? p[i++] : 0; }
  uint16_t u16() {
    const uint16_t lo = byte();
    return uint16_t(lo | byte() << 8);
  }
  std::string take(size_t k) {
    k = std::min(k, n - i);
    std::string s(reinterpret_cast<const char*>(p + i), k);
    i += k;
    return s;
  }
};

}  // namespace facet::fuzz
