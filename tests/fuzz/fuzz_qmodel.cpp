// Fuzz target: the fixed-point regressor file (.qmodel, parse_fixed_regressor) with a valid CRC
// written in. Property: an accepted model passes validate(), and parsing its
// serialisation gives the same serialisation (a stable round trip).

#include <cstdint>
#include <vector>

#include "crc_fixup.h"
#include "facet/tracker/fixed_regressor.h"
#include "fuzz_check.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::vector<uint8_t> bytes(data, data + size);
  facet::fuzz::fix_trailer_crc(bytes);
  auto m = facet::tracker::parse_fixed_regressor(bytes, "fuzz.qmodel");
  if (!m) return 0;
  FUZZ_CHECK(facet::tracker::validate(*m).has_value());
  const auto once = facet::tracker::serialize(*m);
  auto again = facet::tracker::parse_fixed_regressor(once, "fuzz.qmodel (reserialised)");
  FUZZ_CHECK(again.has_value());
  FUZZ_CHECK(facet::tracker::serialize(*again) == once);
  return 0;
}
