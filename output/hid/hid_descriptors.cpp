// The report descriptors of DESIGN §4 / §4.1, built once from HID 1.11 short items.
#include <vector>

#include "facet/output/hid.h"

namespace facet::output::hid {
namespace {

// Item prefixes (HID 1.11 §6.2.2): tag << 4 | type << 2; the size code is added by the builder.
enum : uint8_t {
  kInput = 0x80, kFeature = 0xB0, kCollection = 0xA0, kEndCollection = 0xC0,       // main
  kUsagePage = 0x04, kLogicalMin = 0x14, kLogicalMax = 0x24, kPhysicalMin = 0x34,  // global
  kPhysicalMax = 0x44, kUnitExponent = 0x54, kUnit = 0x64, kReportSize = 0x74,
  kReportId = 0x84, kReportCount = 0x94,
  kUsage = 0x08, kUsageMin = 0x18, kUsageMax = 0x28,                                // local
};
// Main item data bits.
enum : uint8_t { kData = 0, kConst = 1, kArray = 0, kVar = 2, kAbs = 0 };
enum : uint8_t { kApplication = 1, kLogical = 2 };

class Builder {
 public:
  // Signed data (logical/physical extents, exponents): the smallest size that holds it.
  Builder& s(uint8_t prefix, int64_t v) {
    if (v >= -128 && v <= 127) return raw(prefix, uint32_t(v), 1);
    if (v >= -32768 && v <= 32767) return raw(prefix, uint32_t(v), 2);
    return raw(prefix, uint32_t(v), 4);
  }
  // Unsigned data (usages, pages, sizes, counts, IDs, units, main-item flags).
  Builder& u(uint8_t prefix, uint32_t v) {
    if (v <= 0xFF) return raw(prefix, v, 1);
    if (v <= 0xFFFF) return raw(prefix, v, 2);
    return raw(prefix, v, 4);
  }
  Builder& end_collection() {
    bytes_.push_back(kEndCollection);
    return *this;
  }
  // One field: `count` values of `bits` each, logical [lmin, lmax], starting at usage `usage`
  // (a usage per value when count > 1, via Usage Minimum/Maximum).
  Builder& field(uint8_t main, uint8_t flags, uint32_t usage, int count, int bits, int64_t lmin,
                 int64_t lmax) {
    if (count == 1) {
      u(kUsage, usage);
    } else {
      u(kUsageMin, usage);
      u(kUsageMax, usage + uint32_t(count - 1));
    }
    s(kLogicalMin, lmin).s(kLogicalMax, lmax);
    u(kReportSize, uint32_t(bits)).u(kReportCount, uint32_t(count));
    return u(main, flags);
  }
  // `count` bytes under one usage (a string).
  Builder& string_field(uint8_t main, uint8_t flags, uint32_t usage, int count) {
    u(kUsage, usage).s(kLogicalMin, 0).s(kLogicalMax, 255);
    u(kReportSize, 8).u(kReportCount, uint32_t(count));
    return u(main, flags);
  }
  std::vector<uint8_t> take() { return std::move(bytes_); }

 private:
  Builder& raw(uint8_t prefix, uint32_t v, int n) {
    bytes_.push_back(uint8_t(prefix | (n == 4 ? 3 : n)));
    for (int i = 0; i < n; ++i) bytes_.push_back(uint8_t(v >> (8 * i)));
    return *this;
  }
  std::vector<uint8_t> bytes_;
};

std::vector<uint8_t> build_tracking() {
  Builder b;
  b.u(kUsagePage, 0xFF00).u(kUsage, 0x01).u(kCollection, kApplication);
  b.u(kReportId, kTrackingReportId);
  const uint8_t in = kData | kVar | kAbs;
  b.field(kInput, in, 0x02, 1, 8, 0, 255);                  // layout version
  b.field(kInput, in, 0x03, 1, 16, 0, 65535);               // sequence
  // Capture time: 32 bits. HID logical values are signed 32-bit at most, so the full u32 range is
  // declared as [−2^31, 2^31 − 1]; hosts reinterpret the bits as unsigned µs (it wraps anyway).
  b.field(kInput, in, 0x04, 1, 32, INT32_MIN, INT32_MAX);
  b.field(kInput, in, 0x05, 1, 8, 0, 2);                    // state
  b.field(kInput, in, 0x06, 1, 8, 0, 255);                  // confidence
  b.field(kInput, in, 0x07, 1, 16, 0, 65535);               // tracker time, µs
  b.field(kInput, in, 0x08, 4, 16, -32768, 32767);          // quaternion w x y z, Q14
  b.field(kInput, in, 0x0C, 3, 16, -32768, 32767);          // translation, 0.1 mm
  b.field(kInput, in, 0x10, tracker::kNumBlendshapes, 8, 0, 255);  // blendshapes 0x10..0x43
  // Reserved u16: constant padding, no usage.
  b.u(kReportSize, 16).u(kReportCount, 1).u(kInput, kConst | kVar | kAbs);
  b.end_collection();
  return b.take();
}

std::vector<uint8_t> build_head_tracker() {
  Builder b;
  b.u(kUsagePage, 0x20).u(kUsage, 0xE1).u(kCollection, kApplication);
  // Feature 4, read-only (Constant): Sensor Description (23 bytes) + Persistent Unique ID (16).
  b.u(kReportId, kHeadTrackerInfoReportId);
  b.string_field(kFeature, kConst | kVar | kAbs, 0x0308, 23);
  b.string_field(kFeature, kConst | kVar | kAbs, 0x0302, 16);
  // Feature 3, read/write: two 1-bit selectors and the 6-bit report interval.
  b.u(kReportId, kHeadTrackerReportId);
  b.s(kLogicalMin, 0).s(kLogicalMax, 1).u(kReportSize, 1).u(kReportCount, 1);
  b.u(kUsage, 0x0316).u(kCollection, kLogical);  // Reporting State
  b.u(kUsage, 0x0840).u(kUsage, 0x0841);        //   No Events = 0, All Events = 1
  b.u(kFeature, kData | kArray | kAbs).end_collection();
  b.u(kUsage, 0x0319).u(kCollection, kLogical);  // Power State
  b.u(kUsage, 0x0855).u(kUsage, 0x0851);        //   D4 Power Off = 0, D0 Full Power = 1
  b.u(kFeature, kData | kArray | kAbs).end_collection();
  // Report Interval: logical 0..63 = physical 10..100 ms (seconds, exponent −3).
  b.u(kUsage, 0x030E).s(kLogicalMin, 0).s(kLogicalMax, 63);
  b.s(kPhysicalMin, 10).s(kPhysicalMax, 100).u(kUnit, 0x1001).s(kUnitExponent, 0x0D);
  b.u(kReportSize, 6).u(kReportCount, 1).u(kFeature, kData | kVar | kAbs);
  // Input 3. Custom Value 1: rotation vector, ±32767 = ±π rad (physical ±31416 · 10^−4 rad).
  b.u(kUsage, 0x0544).s(kLogicalMin, -32767).s(kLogicalMax, 32767);
  b.s(kPhysicalMin, -31416).s(kPhysicalMax, 31416).u(kUnit, 0x12).s(kUnitExponent, 0x0C);
  b.u(kReportSize, 16).u(kReportCount, 3).u(kInput, kData | kVar | kAbs);
  // Custom Value 2: angular velocity, ±32767 = ±32 rad/s.
  b.u(kUsage, 0x0545).s(kLogicalMin, -32767).s(kLogicalMax, 32767);
  b.s(kPhysicalMin, -32).s(kPhysicalMax, 32).u(kUnit, 0xF012).s(kUnitExponent, 0);
  b.u(kReportSize, 16).u(kReportCount, 3).u(kInput, kData | kVar | kAbs);
  // Custom Value 3: reset counter, unitless.
  b.u(kUsage, 0x0546).s(kLogicalMin, 0).s(kLogicalMax, 255);
  b.s(kPhysicalMin, 0).s(kPhysicalMax, 0).u(kUnit, 0).s(kUnitExponent, 0);
  b.u(kReportSize, 8).u(kReportCount, 1).u(kInput, kData | kVar | kAbs);
  b.end_collection();
  return b.take();
}

}  // namespace
}  // namespace facet::output::hid

namespace facet::output::hid {

std::span<const uint8_t> tracking_report_descriptor() {
  static const std::vector<uint8_t> d = build_tracking();
  return d;
}

std::span<const uint8_t> head_tracker_report_descriptor() {
  static const std::vector<uint8_t> d = build_head_tracker();
  return d;
}

}  // namespace facet::output::hid
