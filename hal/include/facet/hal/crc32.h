#pragma once
// CRC-32 (IEEE 802.3 polynomial, as zlib's crc32()): the checksum that closes every facet model and
// data file. Header-only so the cross-built core and the callgrind harness need no extra source.
// Thread safety: the table is built once (function-local static); calls are reentrant.

#include <array>
#include <cstdint>
#include <span>

namespace facet::hal {

// CRC-32 of `data`, continuing from `crc` (0 to start).
inline uint32_t crc32(std::span<const uint8_t> data, uint32_t crc = 0) {
  static const std::array<uint32_t, 256> table = [] {
    std::array<uint32_t, 256> t{};
    for (uint32_t i = 0; i < 256; ++i) {
      uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  crc = ~crc;
  for (uint8_t b : data) crc = table[(crc ^ b) & 0xFF] ^ (crc >> 8);
  return ~crc;
}

}  // namespace facet::hal
