#pragma once
// Golden packets: the committed files under tests/output/golden/, rebuilt by
//   build/tests/output_make_golden tests/output/golden
// (see make_golden.cpp). Each is also parsed by tests/output/parse_golden.py (Python struct /
// independent decoders) against the documented layouts.

#include <cstdint>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#ifndef FACET_GOLDEN_DIR
#error "FACET_GOLDEN_DIR must be defined by the build"
#endif

namespace facet::test {

inline std::vector<uint8_t> read_golden(const std::string& name) {
  std::ifstream f(std::string(FACET_GOLDEN_DIR) + "/" + name, std::ios::binary);
  return std::vector<uint8_t>(std::istreambuf_iterator<char>(f), {});
}

}  // namespace facet::test
