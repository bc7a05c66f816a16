// FunctionFS blobs byte by byte (DESIGN §4.1) and the ep0 handling driven by a fake ep0.
#include <gtest/gtest.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <deque>

#include "facet/output/hid.h"
#include "facet/output/usb/ffs.h"
#include "facet/output/usb/head_tracker_sink.h"

using namespace facet;
using namespace facet::output;
using namespace facet::output::usb;

namespace {

uint32_t le32(const std::vector<uint8_t>& b, size_t at) {
  return uint32_t(b[at]) | uint32_t(b[at + 1]) << 8 | uint32_t(b[at + 2]) << 16 | uint32_t(b[at + 3]) << 24;
}

// The expected bytes, written out from USB 2.0 ch. 9, HID 1.11 §6.2.1 and functionfs.h.
std::vector<uint8_t> expected_speed_set(bool hs) {
  const size_t rd = hid::head_tracker_report_descriptor().size();
  const uint8_t bulk_lo = hs ? 0x00 : 0x40, bulk_hi = hs ? 0x02 : 0x00;
  return {
      // interface 0: HID, 1 endpoint, iInterface 1
      0x09, 0x04, 0x00, 0x00, 0x01, 0x03, 0x00, 0x00, 0x01,
      // HID descriptor: bcdHID 1.11, country 0, one report descriptor of rd bytes
      0x09, 0x21, 0x11, 0x01, 0x00, 0x01, 0x22, uint8_t(rd), uint8_t(rd >> 8),
      // endpoint 0x81 interrupt, 16 bytes, 1 ms
      0x07, 0x05, 0x81, 0x03, 0x10, 0x00, uint8_t(hs ? 4 : 1),
      // interface 1: vendor, 2 endpoints, iInterface 2
      0x09, 0x04, 0x01, 0x00, 0x02, 0xFF, 0x00, 0x00, 0x02,
      // bulk OUT 0x02, bulk IN 0x83
      0x07, 0x05, 0x02, 0x02, bulk_lo, bulk_hi, 0x00,
      0x07, 0x05, 0x83, 0x02, bulk_lo, bulk_hi, 0x00,
  };
}

struct Write {
  std::vector<uint8_t> bytes;
  bool null = false;
};

// ep0 as the kernel presents it: reads return queued event batches or the OUT data of the last
// SETUP. After an IN SETUP a zero-length read stalls (−1/EL2HLT); after an OUT SETUP a
// zero-length read acknowledges a request without data and a zero-length write stalls.
class FakeEp0 final : public Ep0Io {
 public:
  void push_events(std::vector<uint8_t> batch) { reads_.push_back(std::move(batch)); }
  void push_setup(uint8_t type, uint8_t req, uint16_t value, uint16_t index, uint16_t length,
                  std::vector<uint8_t> out_data = {}) {
    push_events({type, req, uint8_t(value), uint8_t(value >> 8), uint8_t(index), uint8_t(index >> 8),
                 uint8_t(length), uint8_t(length >> 8), 4, 0, 0, 0});
    // The data stage (when the test gives one: a stalled request never gets its data).
    if (!(type & 0x80) && !out_data.empty()) reads_.push_back(std::move(out_data));
  }
  void push_event(Ep0Event e) { push_events({0, 0, 0, 0, 0, 0, 0, 0, uint8_t(e), 0, 0, 0}); }

  ssize_t read(void* buf, size_t n) override {
    if (n == 0) {
      if (!last_in_) {
        ++acks;
        return 0;
      }
      ++stalls;
      errno = EL2HLT;
      return -1;
    }
    if (reads_.empty()) {
      errno = EAGAIN;
      return -1;
    }
    auto r = std::move(reads_.front());
    reads_.pop_front();
    if (r.size() == 12 && r[8] == 4) last_in_ = r[0] & 0x80;
    size_t k = std::min(n, r.size());
    std::memcpy(buf, r.data(), k);
    data_reads.push_back(n);
    return ssize_t(k);
  }
  ssize_t write(const void* buf, size_t n) override {
    if (n == 0 && !last_in_) {
      ++stalls;
      errno = EL2HLT;
      return -1;
    }
    const auto* p = static_cast<const uint8_t*>(buf);
    writes.push_back(std::vector<uint8_t>(p, p + n));
    return ssize_t(n);
  }

  std::vector<std::vector<uint8_t>> writes;
  std::vector<size_t> data_reads;
  int stalls = 0, acks = 0;

 private:
  bool last_in_ = false;
  std::deque<std::vector<uint8_t>> reads_;
};

// One handle_once per queued SETUP/event batch.
void run(Ep0Handler& h, int batches) {
  for (int i = 0; i < batches; ++i) ASSERT_TRUE(h.handle_once());
}

hid::UniqueId test_id() { return hid::head_tracker_unique_id("QEMU-0000"); }

}  // namespace

// The MS OS Extended Compat ID feature for the control interface (functionfs.h "OSDesc").
std::vector<uint8_t> expected_os_desc(uint8_t intf) {
  std::vector<uint8_t> d = {intf, 35, 0, 0, 0, 0x01, 0x00, 0x04, 0x00, 0x01, 0x00,  // header
                            intf, 0x00, 'W', 'I', 'N', 'U', 'S', 'B', 0, 0};       // compat ID
  d.insert(d.end(), 14, 0);  // sub-compatible ID, reserved
  return d;
}

TEST(FfsBlobs, DescriptorsV2FullAndHighSpeed) {
  auto b = ffs_descriptors({});
  ASSERT_GE(b.size(), 24u);
  EXPECT_EQ(le32(b, 0), 3u);         // FUNCTIONFS_DESCRIPTORS_MAGIC_V2
  EXPECT_EQ(le32(b, 4), b.size());   // length
  EXPECT_EQ(le32(b, 8), 1u | 2u | 8u);  // HAS_FS_DESC | HAS_HS_DESC | HAS_MS_OS_DESC
  EXPECT_EQ(le32(b, 12), 6u);        // FS descriptors
  EXPECT_EQ(le32(b, 16), 6u);        // HS descriptors
  EXPECT_EQ(le32(b, 20), 1u);        // OS descriptors
  std::vector<uint8_t> want;
  auto fs = expected_speed_set(false), hs = expected_speed_set(true), os = expected_os_desc(1);
  want.insert(want.end(), fs.begin(), fs.end());
  want.insert(want.end(), hs.begin(), hs.end());
  want.insert(want.end(), os.begin(), os.end());
  EXPECT_EQ(std::vector<uint8_t>(b.begin() + 24, b.end()), want);
}

TEST(FfsBlobs, WithoutWinusbThereIsNoOsDescriptor) {
  FfsLayout l;
  l.winusb = false;
  auto b = ffs_descriptors(l);
  EXPECT_EQ(le32(b, 8), 3u);
  std::vector<uint8_t> want;
  auto fs = expected_speed_set(false), hs = expected_speed_set(true);
  want.insert(want.end(), fs.begin(), fs.end());
  want.insert(want.end(), hs.begin(), hs.end());
  EXPECT_EQ(std::vector<uint8_t>(b.begin() + 20, b.end()), want);
  // Nor without the control interface (the OS descriptor names it).
  l.winusb = true;
  l.control = false;
  EXPECT_EQ(le32(ffs_descriptors(l), 8), 3u);
}

TEST(FfsBlobs, ControlOnlyDropsTheHidInterface) {
  FfsLayout l;
  l.head_tracker = false;
  auto b = ffs_descriptors(l);
  EXPECT_EQ(le32(b, 12), 3u);
  EXPECT_EQ(le32(b, 16), 3u);
  EXPECT_EQ(b[24 + 2], 0x00);   // the control interface becomes interface 0
  EXPECT_EQ(b[24 + 8], 0x01);   // and its string is the first
  EXPECT_EQ(l.ep_index_control_out(), 1);
  EXPECT_EQ(l.ep_index_control_in(), 2);
  auto os = expected_os_desc(0);
  EXPECT_EQ(std::vector<uint8_t>(b.end() - long(os.size()), b.end()), os);
  // Nothing of class 0x21 (HID) is left: 6.1's FunctionFS refuses 0x21 outside HID/CCID anyway.
  size_t i = 24;
  for (int n = 0; n < 6; ++n) {
    EXPECT_NE(b[i + 1], 0x21);
    i += b[i];
  }
  EXPECT_EQ(i, b.size() - os.size());
}

TEST(FfsBlobs, StringsBlob) {
  auto b = ffs_strings({});
  std::vector<uint8_t> want = {0x02, 0, 0, 0, 0, 0, 0, 0, 0x02, 0, 0, 0, 0x01, 0, 0, 0, 0x09, 0x04};
  for (const char* s : {"facet head tracker", "facet control"}) {
    want.insert(want.end(), s, s + std::strlen(s) + 1);
  }
  want[4] = uint8_t(want.size());
  EXPECT_EQ(b, want);
}

TEST(FfsEp0, ReportDescriptorAndHidDescriptor) {
  FakeEp0 io;
  HeadTracker ht(test_id());
  Ep0Handler h(io, {}, &ht);
  io.push_setup(0x81, 0x06, 0x2200, 0, 0x1000);  // GET_DESCRIPTOR(report), host asks for more
  io.push_setup(0x81, 0x06, 0x2200, 0, 9);       // ... or less: truncated to wLength
  io.push_setup(0x81, 0x06, 0x2100, 0, 9);       // GET_DESCRIPTOR(HID)
  run(h, 3);
  ASSERT_EQ(io.writes.size(), 3u);
  auto rd = hid::head_tracker_report_descriptor();
  EXPECT_EQ(io.writes[0], std::vector<uint8_t>(rd.begin(), rd.end()));
  EXPECT_EQ(io.writes[1], std::vector<uint8_t>(rd.begin(), rd.begin() + 9));
  EXPECT_EQ(io.writes[2][1], 0x21);
  EXPECT_EQ(io.writes[2][7] | io.writes[2][8] << 8, int(rd.size()));
  EXPECT_EQ(io.stalls, 0);
}

TEST(FfsEp0, FeatureReportsAndSetReport) {
  FakeEp0 io;
  HeadTracker ht(test_id());
  Ep0Handler h(io, {}, &ht);
  io.push_setup(0xA1, 0x01, 0x0304, 0, 40);  // GET_REPORT(feature 4)
  io.push_setup(0xA1, 0x01, 0x0303, 0, 2);   // GET_REPORT(feature 3): all off
  // SET_REPORT(feature 3): reporting + power, interval raw 9 (10 + 9·90/63 ≈ 22.9 ms)
  io.push_setup(0x21, 0x09, 0x0303, 0, 2, {0x03, uint8_t(0x03 | 9 << 2)});
  io.push_setup(0xA1, 0x01, 0x0303, 0, 2);
  run(h, 4);
  ASSERT_EQ(io.writes.size(), 3u);
  const auto& info = io.writes[0];
  ASSERT_EQ(info.size(), 40u);
  EXPECT_EQ(info[0], 4);
  EXPECT_EQ(std::string(info.begin() + 1, info.begin() + 24), "#AndroidHeadTracker#1.0");
  auto id = test_id();
  EXPECT_EQ(std::vector<uint8_t>(info.begin() + 24, info.end()), std::vector<uint8_t>(id.begin(), id.end()));
  EXPECT_EQ(io.writes[1], (std::vector<uint8_t>{0x03, 0x00}));
  EXPECT_EQ(io.writes[2], (std::vector<uint8_t>{0x03, uint8_t(0x03 | 9 << 2)}));
  EXPECT_TRUE(ht.state().active());
  EXPECT_EQ(ht.state().interval_raw, 9);
  // The SET_REPORT data was read with exactly its wLength.
  EXPECT_NE(std::find(io.data_reads.begin(), io.data_reads.end(), 2u), io.data_reads.end());
}

TEST(FfsEp0, UnknownAndMalformedRequestsStall) {
  FakeEp0 io;
  HeadTracker ht(test_id());
  Ep0Handler h(io, {}, &ht);
  io.push_setup(0xC1, 0x55, 0, 0, 4);           // vendor IN to the HID interface
  io.push_setup(0x41, 0x55, 0, 0, 0);           // vendor OUT
  io.push_setup(0xA1, 0x01, 0x0305, 0, 8);      // GET_REPORT of a report that does not exist
  io.push_setup(0xA1, 0x01, 0x0203, 0, 8);      // GET_REPORT(output 3): no such report
  io.push_setup(0x21, 0x09, 0x0303, 0, 3);      // SET_REPORT(feature 3) with the wrong length
  io.push_setup(0x21, 0x09, 0x0304, 0, 40);     // SET_REPORT of the read-only feature 4
  io.push_setup(0xA1, 0x01, 0x0304, 1, 40);     // GET_REPORT to interface 1 (control): not ep0's
  io.push_setup(0x81, 0x06, 0x2300, 0, 64);     // GET_DESCRIPTOR of an unknown class type
  io.push_setup(0x82, 0x00, 0, 0x81, 2);        // endpoint recipient
  run(h, 9);
  EXPECT_EQ(io.stalls, 9);
  EXPECT_TRUE(io.writes.empty());
  EXPECT_EQ(h.counters().stalled, 9u);
  EXPECT_FALSE(ht.state().reporting);
}

TEST(FfsEp0, IdleAndProtocolRequests) {
  FakeEp0 io;
  HeadTracker ht(test_id());
  Ep0Handler h(io, {}, &ht);
  io.push_setup(0x21, 0x0A, 0x0400, 0, 0);  // SET_IDLE 4 · 4 ms: acknowledged by a zero-length read
  io.push_setup(0xA1, 0x02, 0, 0, 1);       // GET_IDLE
  io.push_setup(0xA1, 0x03, 0, 0, 1);       // GET_PROTOCOL
  io.push_setup(0x21, 0x0B, 0, 0, 0);       // SET_PROTOCOL(boot): no boot protocol → stall
  run(h, 4);
  ASSERT_EQ(io.writes.size(), 2u);
  EXPECT_EQ(io.writes[0], std::vector<uint8_t>{4});
  EXPECT_EQ(io.writes[1], std::vector<uint8_t>{1});
  EXPECT_EQ(io.acks, 1);    // SET_IDLE
  EXPECT_EQ(io.stalls, 1);  // SET_PROTOCOL(boot)
}

TEST(FfsEp0, DisableTurnsReportingOffAndEventsAreTracked) {
  FakeEp0 io;
  HeadTracker ht(test_id());
  Ep0Handler h(io, {}, &ht);
  io.push_event(Ep0Event::kBind);
  io.push_event(Ep0Event::kEnable);
  io.push_setup(0x21, 0x09, 0x0303, 0, 2, {0x03, 0x03});
  run(h, 3);
  EXPECT_TRUE(h.bound());
  EXPECT_TRUE(h.enabled());
  EXPECT_TRUE(ht.state().active());
  io.push_event(Ep0Event::kDisable);
  run(h, 1);
  EXPECT_FALSE(h.enabled());
  EXPECT_FALSE(ht.state().active());
  io.push_events({1, 2, 3});  // a short read: counted, skipped
  io.push_events({0, 0, 0, 0, 0, 0, 0, 0, 99, 0, 0, 0});  // an unknown event type
  run(h, 2);
  EXPECT_EQ(h.counters().bad_events, 2u);
}

TEST(FfsEp0, WithoutHeadTrackerEverySetupStalls) {
  FakeEp0 io;
  FfsLayout l;
  l.head_tracker = false;
  Ep0Handler h(io, l, nullptr);
  io.push_setup(0x81, 0x06, 0x2200, 0, 64);
  io.push_setup(0x21, 0x09, 0x0303, 0, 2, {3, 3});
  run(h, 2);
  EXPECT_EQ(io.stalls, 2);
}

TEST(HeadTrackerSchedule, ReportsOnlyWhileReportingAndPoweredAtThePeriod) {
  HeadTracker ht(test_id());
  hid::HeadTrackerInput r{};
  r[0] = 3;
  r[1] = 42;
  hid::HeadTrackerInput out{};
  int64_t wait = 0;
  ht.offer(r);
  EXPECT_FALSE(ht.next_report(0, out, wait));  // off at plug-in
  // Reporting without power, and power without reporting: still nothing.
  for (uint8_t bits : {uint8_t(0x01), uint8_t(0x02)}) {
    FakeEp0 io;
    Ep0Handler h(io, {}, &ht);
    io.push_setup(0x21, 0x09, 0x0303, 0, 2, {0x03, bits});
    ASSERT_TRUE(h.handle_once());
    EXPECT_FALSE(ht.next_report(1'000'000, out, wait)) << int(bits);
  }
  FakeEp0 io;
  Ep0Handler h(io, {}, &ht);
  io.push_setup(0x21, 0x09, 0x0303, 0, 2, {0x03, uint8_t(0x03 | 63 << 2)});  // 100 ms
  ASSERT_TRUE(h.handle_once());
  const int64_t t0 = 5'000'000'000;
  ASSERT_TRUE(ht.next_report(t0, out, wait));
  EXPECT_EQ(out[1], 42);
  EXPECT_EQ(wait, 100'000'000);
  // New results arrive every 10 ms; only one per 100 ms goes out.
  int sent = 0;
  for (int64_t t = t0 + 10'000'000; t <= t0 + 1'000'000'000; t += 10'000'000) {
    ht.offer(r);
    if (ht.next_report(t, out, wait)) ++sent;
  }
  EXPECT_EQ(sent, 10);
  // Nothing new offered: nothing sent, even when due.
  EXPECT_FALSE(ht.next_report(t0 + 3'000'000'000, out, wait));
  EXPECT_EQ(ht.sent(), 11u);
}

TEST(HeadTrackerSchedule, ADroppedReportCountsAsTheSinksDropped) {
  // FfsFunction calls report_dropped() when a write was not polled within its bound; facetctl
  // stats shows it as the usb_head_tracker sink's `dropped`.
  HeadTracker ht(test_id());
  auto sink = make_head_tracker_sink(ht);
  EXPECT_EQ(sink->counters().dropped, 0u);
  ht.report_dropped();
  ht.report_dropped();
  EXPECT_EQ(ht.dropped(), 2u);
  EXPECT_EQ(sink->counters().dropped, 2u);
  EXPECT_EQ(sink->counters().published, 0u);
}

TEST(HeadTrackerSchedule, UniqueIdIsAStableVersion8Uuid) {
  auto a = hid::head_tracker_unique_id("QEMU-0000"), b = hid::head_tracker_unique_id("QEMU-0000");
  auto c = hid::head_tracker_unique_id("RPI-10000000abcdef");
  EXPECT_EQ(a, b);
  EXPECT_NE(a, c);
  EXPECT_NE(a, hid::UniqueId{});
  EXPECT_EQ(a[6] >> 4, 8);
  EXPECT_EQ(a[8] >> 6, 2);
}
