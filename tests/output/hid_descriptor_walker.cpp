#include "hid_descriptor_walker.h"

namespace facet::test {

ReportSizes walk_hid_descriptor(std::span<const uint8_t> d) {
  ReportSizes out;
  uint32_t report_size = 0, report_count = 0;
  int report_id = 0;
  size_t i = 0;
  int depth = 0;
  while (i < d.size()) {
    uint8_t prefix = d[i];
    if (prefix == 0xFE) {  // long item: not expected here
      out.error = "long item at " + std::to_string(i);
      return out;
    }
    int size = prefix & 3;
    if (size == 3) size = 4;
    int type = (prefix >> 2) & 3;
    int tag = prefix >> 4;
    if (i + 1 + size_t(size) > d.size()) {
      out.error = "truncated item at " + std::to_string(i);
      return out;
    }
    uint32_t data = 0;
    for (int k = 0; k < size; ++k) data |= uint32_t(d[i + 1 + size_t(k)]) << (8 * k);
    if (type == 0) {  // main
      int bits = int(report_size * report_count);
      switch (tag) {
        case 0x8: out.input_bits[report_id] += bits; break;
        case 0x9: out.output_bits[report_id] += bits; break;
        case 0xB: out.feature_bits[report_id] += bits; break;
        case 0xA: ++depth; if (depth > out.max_depth) out.max_depth = depth; break;
        case 0xC: --depth; if (depth < 0) { out.error = "unbalanced end collection"; return out; } break;
        default: out.error = "unknown main tag at " + std::to_string(i); return out;
      }
    } else if (type == 1) {  // global
      switch (tag) {
        case 0x7: report_size = data; break;
        case 0x8: report_id = int(data); break;
        case 0x9: report_count = data; break;
        default: break;
      }
    }
    i += 1 + size_t(size);
  }
  out.collections_open = depth;
  return out;
}

}  // namespace facet::test
