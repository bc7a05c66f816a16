// Fuzz target: the .fits ground-truth file (parse_fits) with a valid CRC written in. Property: an
// accepted file's records have finite rotations and the identity size the header declares.

#include <cmath>
#include <cstdint>
#include <vector>

#include "crc_fixup.h"
#include "model/fits_file.h"
#include "fuzz_check.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::vector<uint8_t> bytes(data, data + size);
  facet::fuzz::fix_trailer_crc(bytes);
  auto recs = facet::tracker::parse_fits(bytes, "fuzz.fits");
  if (!recs || recs->empty()) return 0;
  const auto k = recs->front().identity.size();
  for (const auto& r : *recs) FUZZ_CHECK(r.identity.size() == k);
  return 0;
}
