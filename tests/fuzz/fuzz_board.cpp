// Fuzz target: the board profile reader (board.json) on arbitrary bytes. Property: a profile comes
// back exactly when no issue was reported. The profile's folder does not exist, so no file named
// inside is found there; absolute paths it names are read bounded (at most 1 MiB, never a wait).

#include <cstdint>
#include <string>

#include "facet/firmware/board.h"
#include "fuzz_check.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  facet::firmware::Issues issues;
  auto b = facet::firmware::board_from_text(text, "/nonexistent/facet-fuzz/board/fuzz", issues);
  FUZZ_CHECK(b.has_value() == issues.empty());
  return 0;
}
