// Fuzz target: the .y4m reader behind the replay camera, on arbitrary bytes. Properties: an
// accepted header's frame fits in the input (so no input makes it allocate more than its own
// size), and frames are read until a clean end or one error, after which the stream stays ended.

#include <cstdint>
#include <sstream>
#include <string>
#include <vector>

#include "fuzz_check.h"
#include "y4m_reader.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::istringstream in(std::string(reinterpret_cast<const char*>(data), size));
  auto r = facet::hal::Y4mReader::open(in, "fuzz.y4m", size);
  if (!r) return 0;
  const auto& h = r->header();
  FUZZ_CHECK(h.width >= 1 && h.height >= 1 && h.luma_bytes == size_t(h.width) * size_t(h.height));
  FUZZ_CHECK(h.luma_bytes + h.chroma_bytes <= size);
  std::vector<uint8_t> luma(h.luma_bytes);
  for (int i = 0; i < 1000; ++i) {
    auto f = r->read_frame(in, luma.data());
    if (!f) {
      auto again = r->read_frame(in, luma.data());
      FUZZ_CHECK(again.has_value() && !*again);
      break;
    }
    if (!*f) break;
  }
  return 0;
}
