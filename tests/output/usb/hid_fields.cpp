#include "hid_fields.h"

#include <map>

namespace facet::test {

HidParse parse_hid_fields(std::span<const uint8_t> d) {
  HidParse out;
  struct Global {
    uint32_t page = 0;
    int64_t lmin = 0, lmax = 0;
    int size = 0, count = 0, id = 0;
  } g;
  std::vector<uint32_t> usages;
  uint32_t umin = 0;
  bool have_umin = false;
  std::vector<uint32_t> collections;
  std::map<std::pair<int, int>, int> offsets;  // (kind, report id) → next bit
  size_t i = 0;
  while (i < d.size()) {
    const uint8_t prefix = d[i++];
    if (prefix == 0xFE) {
      out.error = "long item";
      return out;
    }
    const int n = (prefix & 3) == 3 ? 4 : (prefix & 3);
    if (i + size_t(n) > d.size()) {
      out.error = "item past the end";
      return out;
    }
    uint32_t u = 0;
    for (int k = 0; k < n; ++k) u |= uint32_t(d[i + size_t(k)]) << (8 * k);
    int64_t s = n == 0 ? 0 : n == 1 ? int64_t(int8_t(u)) : n == 2 ? int64_t(int16_t(u)) : int64_t(int32_t(u));
    i += size_t(n);
    const int type = (prefix >> 2) & 3, tag = prefix >> 4;
    if (type == 1) {  // global
      switch (tag) {
        case 0: g.page = u; break;
        case 1: g.lmin = s; break;
        case 2: g.lmax = s; break;
        case 7: g.size = int(u); break;
        case 8: g.id = int(u); break;
        case 9: g.count = int(u); break;
        default: break;  // physical extents, unit, exponent: not needed here
      }
    } else if (type == 2) {  // local
      uint32_t usage = n == 4 ? u : (g.page << 16) | u;
      if (tag == 0) usages.push_back(usage);
      if (tag == 1) {
        umin = usage;
        have_umin = true;
      }
      if (tag == 2 && have_umin) {
        for (uint32_t x = umin; x <= usage; ++x) usages.push_back(x);
      }
    } else if (type == 0) {  // main
      if (tag == 0xA) {
        collections.push_back(usages.empty() ? 0 : usages.front());
      } else if (tag == 0xC) {
        if (collections.empty()) {
          out.error = "End Collection without Collection";
          return out;
        }
        collections.pop_back();
      } else if (tag == 8 || tag == 9 || tag == 0xB) {
        HidField f;
        f.kind = tag == 8 ? HidField::kInput : tag == 9 ? HidField::kOutput : HidField::kFeature;
        f.report_id = g.id;
        int& at = offsets[{int(f.kind), g.id}];
        f.bit_offset = at;
        f.size = g.size;
        f.count = g.count;
        f.flags = u;
        f.usage_page = g.page;
        f.usages = usages;
        f.collection_usage = collections.empty() ? 0 : collections.back();
        f.logical_min = g.lmin;
        f.logical_max = g.lmax;
        at += g.size * g.count;
        out.fields.push_back(f);
      }
      usages.clear();
      have_umin = false;
    }
  }
  if (!collections.empty()) out.error = "unclosed collection";
  return out;
}

}  // namespace facet::test
