// Both report descriptors read by an independent parser (hid_fields.h), each field checked against
// the layouts of DESIGN §4 / §4.1 — the descriptor facet gives configfs and the one it answers
// GET_DESCRIPTOR(0x22) with on the FunctionFS interface.
#include <gtest/gtest.h>

#include "facet/output/hid.h"
#include "hid_fields.h"

using namespace facet;
using facet::test::HidField;

namespace {

struct Want {
  HidField::Kind kind;
  int id, byte_offset, size, count;
  std::vector<uint32_t> usages;
  int64_t lmin, lmax;
  bool constant;
};

void check(const std::vector<HidField>& got, const std::vector<Want>& want) {
  ASSERT_EQ(got.size(), want.size());
  for (size_t i = 0; i < want.size(); ++i) {
    const HidField& g = got[i];
    const Want& w = want[i];
    SCOPED_TRACE("field " + std::to_string(i));
    EXPECT_EQ(g.kind, w.kind);
    EXPECT_EQ(g.report_id, w.id);
    // Byte-aligned fields: the byte in the report (the ID is byte 0); bit fields: −1 − their bit offset.
    EXPECT_EQ(g.bit_offset % 8 == 0 ? 1 + g.bit_offset / 8 : -1 - g.bit_offset, w.byte_offset);
    EXPECT_EQ(g.size, w.size);
    EXPECT_EQ(g.count, w.count);
    EXPECT_EQ(g.usages, w.usages);
    EXPECT_EQ(g.logical_min, w.lmin);
    EXPECT_EQ(g.logical_max, w.lmax);
    EXPECT_EQ((g.flags & 1) != 0, w.constant);
  }
}

std::vector<uint32_t> range(uint32_t page, uint32_t first, int n) {
  std::vector<uint32_t> v;
  for (int i = 0; i < n; ++i) v.push_back(page << 16 | (first + uint32_t(i)));
  return v;
}

}  // namespace

TEST(HidFields, Report1FieldByField) {
  auto p = test::parse_hid_fields(output::hid::tracking_report_descriptor());
  ASSERT_EQ(p.error, "");
  const auto in = HidField::kInput;
  check(p.fields, {
                      {in, 1, 1, 8, 1, range(0xFF00, 0x02, 1), 0, 255, false},             // layout version
                      {in, 1, 2, 16, 1, range(0xFF00, 0x03, 1), 0, 65535, false},          // sequence
                      {in, 1, 4, 32, 1, range(0xFF00, 0x04, 1), INT32_MIN, INT32_MAX, false},  // capture µs
                      {in, 1, 8, 8, 1, range(0xFF00, 0x05, 1), 0, 2, false},               // state
                      {in, 1, 9, 8, 1, range(0xFF00, 0x06, 1), 0, 255, false},             // confidence
                      {in, 1, 10, 16, 1, range(0xFF00, 0x07, 1), 0, 65535, false},         // tracker µs
                      {in, 1, 12, 16, 4, range(0xFF00, 0x08, 4), -32768, 32767, false},    // quaternion Q14
                      {in, 1, 20, 16, 3, range(0xFF00, 0x0C, 3), -32768, 32767, false},    // translation
                      {in, 1, 26, 8, 52, range(0xFF00, 0x10, 52), 0, 255, false},          // blendshapes
                      {in, 1, 78, 16, 1, {}, 0, 255, true},                                // reserved
                  });
  const HidField& last = p.fields.back();
  EXPECT_EQ(1 + (last.bit_offset + last.size * last.count) / 8, int(output::hid::kTrackingReportSize));
  for (const auto& f : p.fields) EXPECT_EQ(f.collection_usage, 0xFF000001u);  // vendor usage 1
}

TEST(HidFields, HeadTrackerFieldByField) {
  auto p = test::parse_hid_fields(output::hid::head_tracker_report_descriptor());
  ASSERT_EQ(p.error, "");
  const auto in = HidField::kInput, ft = HidField::kFeature;
  check(p.fields, {
                      {ft, 4, 1, 8, 23, range(0x20, 0x0308, 1), 0, 255, true},     // Sensor Description
                      {ft, 4, 24, 8, 16, range(0x20, 0x0302, 1), 0, 255, true},    // Persistent Unique ID
                      {ft, 3, 1, 1, 1, {0x200840, 0x200841}, 0, 1, false},         // Reporting State
                      {ft, 3, -2, 1, 1, {0x200855, 0x200851}, 0, 1, false},        // Power State (bit 1)
                      {ft, 3, -3, 6, 1, range(0x20, 0x030E, 1), 0, 63, false},     // Report Interval (bits 2–7)
                      {in, 3, 1, 16, 3, range(0x20, 0x0544, 1), -32767, 32767, false},  // rotation vector
                      {in, 3, 7, 16, 3, range(0x20, 0x0545, 1), -32767, 32767, false},  // angular velocity
                      {in, 3, 13, 8, 1, range(0x20, 0x0546, 1), 0, 255, false},         // reset counter
                  });
  EXPECT_EQ(p.fields[2].collection_usage, 0x200316u);  // selectors inside Reporting State
  EXPECT_EQ(p.fields[3].collection_usage, 0x200319u);  // and Power State
  EXPECT_EQ(p.fields[5].collection_usage, 0x2000E1u);  // the application collection: Other: Custom
  // Report lengths with the ID byte, as Android checks them.
  EXPECT_EQ(1 + (p.fields[1].bit_offset + 8 * 16) / 8, int(output::hid::kHeadTrackerInfoSize));
  EXPECT_EQ(1 + (p.fields[4].bit_offset + 6) / 8, int(output::hid::kHeadTrackerStateSize));
  EXPECT_EQ(1 + (p.fields[7].bit_offset + 8) / 8, int(output::hid::kHeadTrackerInputSize));
}

TEST(HidFields, TheParserRejectsMalformedDescriptors) {
  EXPECT_NE(test::parse_hid_fields(std::vector<uint8_t>{0x05, 0x01, 0xA1}).error, "");  // item past the end
  EXPECT_NE(test::parse_hid_fields(std::vector<uint8_t>{0xC0}).error, "");              // stray End Collection
  EXPECT_NE(test::parse_hid_fields(std::vector<uint8_t>{0xA1, 0x01}).error, "");        // unclosed
}
