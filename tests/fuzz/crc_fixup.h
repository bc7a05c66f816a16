#pragma once
// The model and data files end (or start) with a CRC-32 over their bytes; random bytes almost
// never carry a valid one, so the fuzz targets write the right CRC into their copy of the input
// before parsing it: the fuzzer then explores what lies behind the checksum.

#include <cstdint>
#include <cstring>
#include <vector>

#include "facet/hal/crc32.h"

namespace facet::fuzz {

// Trailer form (.model, .qmodel, .fits): the last 4 bytes are the CRC of everything before them.
inline void fix_trailer_crc(std::vector<uint8_t>& b) {
  if (b.size() < 4) return;
  const uint32_t c = hal::crc32({b.data(), b.size() - 4});
  std::memcpy(b.data() + b.size() - 4, &c, 4);
}

// .fmodel form: "FMDL" u32 version, u32 payload size, u32 payload CRC, then the payload.
inline void fix_fmodel_header(std::vector<uint8_t>& b) {
  if (b.size() < 16) return;
  const uint32_t size = uint32_t(b.size() - 16);
  const uint32_t c = hal::crc32({b.data() + 16, b.size() - 16});
  std::memcpy(b.data() + 8, &size, 4);
  std::memcpy(b.data() + 12, &c, 4);
}

}  // namespace facet::fuzz
