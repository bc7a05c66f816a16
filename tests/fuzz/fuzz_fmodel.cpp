// Fuzz target: the face model file (.fmodel, FaceModel::parse) with its header's size and CRC
// written in. Property: no crash and no allocation beyond the parser's own count bounds.

#include <cstdint>
#include <vector>

#include "crc_fixup.h"
#include "facet/tracker/face_model.h"
#include "fuzz_check.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::vector<uint8_t> bytes(data, data + size);
  facet::fuzz::fix_fmodel_header(bytes);
  auto m = facet::tracker::FaceModel::parse(bytes, "fuzz.fmodel");
  (void)m;
  return 0;
}
