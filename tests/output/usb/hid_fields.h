#pragma once
// A table-driven HID 1.11 report-descriptor parser for the tests (§6.2.2 short items), written
// from the specification and sharing nothing with output/hid: it lists every main-item field with
// its report, bit offset, size, count, usages and logical range, so tests can assert a layout
// field by field.

#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace facet::test {

struct HidField {
  enum Kind { kInput, kOutput, kFeature } kind = kInput;
  int report_id = 0;
  int bit_offset = 0;  // from the first bit after the report ID byte
  int size = 0, count = 0;
  uint32_t flags = 0;  // bit 0 constant, bit 1 variable
  uint32_t usage_page = 0;
  std::vector<uint32_t> usages;  // as declared (Usage Minimum..Maximum expanded)
  uint32_t collection_usage = 0;  // usage of the innermost enclosing collection
  int64_t logical_min = 0, logical_max = 0;
};

struct HidParse {
  std::vector<HidField> fields;
  std::string error;  // non-empty when the descriptor is malformed
};

HidParse parse_hid_fields(std::span<const uint8_t> descriptor);

}  // namespace facet::test
