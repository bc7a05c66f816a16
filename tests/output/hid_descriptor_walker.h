#pragma once
// An independent, minimal HID report-descriptor walker for the tests (HID 1.11 §6.2.2 short
// items): tracks Report ID / Size / Count and the main items, and sums the bits of each report.
// It shares no code with the encoder.

#include <cstdint>
#include <map>
#include <span>
#include <string>

namespace facet::test {

struct ReportSizes {
  std::map<int, int> input_bits, output_bits, feature_bits;  // per report ID, without the ID byte
  int collections_open = 0;                                   // must end at 0
  int max_depth = 0;
  std::string error;                                          // non-empty on a malformed item
};

ReportSizes walk_hid_descriptor(std::span<const uint8_t> d);

}  // namespace facet::test
