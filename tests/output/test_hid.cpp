#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <cerrno>
#include <cmath>
#include <deque>
#include <nlohmann/json.hpp>

#include "facet/output/hid.h"
#include "facet/output/sink.h"
#include "golden.h"
#include "test_data.h"
#include "hid_descriptor_walker.h"
#include "pose_fixtures.h"

using namespace facet;
using namespace facet::output;
using namespace facet::output::hid;

namespace {

uint16_t u16(const uint8_t* p) { return uint16_t(p[0] | (p[1] << 8)); }
int16_t i16(const uint8_t* p) { return int16_t(u16(p)); }
uint32_t u32(const uint8_t* p) { return uint32_t(p[0]) | uint32_t(p[1]) << 8 | uint32_t(p[2]) << 16 | uint32_t(p[3]) << 24; }

TrackingReport golden_report() {
  tracker::TrackResult r = test::golden_result();
  PoseConverter c;
  return encode_tracking_report(r, c.convert(r));
}

}  // namespace

TEST(HidReport1, FieldsOfTheGoldenResult) {
  TrackingReport b = golden_report();
  EXPECT_EQ(b[0], 1);
  EXPECT_EQ(b[1], 1);
  EXPECT_EQ(u16(&b[2]), 70001 % 65536);
  EXPECT_EQ(u32(&b[4]), uint32_t(5'000'123'456ull % 4'294'967'296ull));
  EXPECT_EQ(b[8], 1);
  EXPECT_EQ(b[9], 204);                    // round(0.8 · 255)
  EXPECT_EQ(u16(&b[10]), 3251);            // round(800.5 + 2100.25 + 300 + 50)
  // Neutral-relative rotation = Ry(20°)·Rx(−10°): w = c10·c5, x = −c10·s5, y = s10·c5, z = s10·s5.
  const double c10 = std::cos(test::deg(10)), s10 = std::sin(test::deg(10));
  const double c5 = std::cos(test::deg(5)), s5 = std::sin(test::deg(5));
  EXPECT_EQ(i16(&b[12]), std::lround(c10 * c5 * 16384));
  EXPECT_EQ(i16(&b[14]), std::lround(-c10 * s5 * 16384));
  EXPECT_EQ(i16(&b[16]), std::lround(s10 * c5 * 16384));
  EXPECT_EQ(i16(&b[18]), std::lround(s10 * s5 * 16384));
  EXPECT_EQ(i16(&b[20]), 125);    // 12.5 mm
  EXPECT_EQ(i16(&b[22]), -303);   // −30.25 mm: half away from zero
  EXPECT_EQ(i16(&b[24]), 6120);   // 612 mm
  for (int i = 0; i < 51; ++i) EXPECT_EQ(b[size_t(26 + i)], 5 * i) << i;
  EXPECT_EQ(b[77], 0);
  EXPECT_EQ(u16(&b[78]), 0);
}

TEST(HidReport1, MatchesGoldenFile) {
  TrackingReport b = golden_report();
  EXPECT_EQ(std::vector<uint8_t>(b.begin(), b.end()), test::read_golden("hid_report1.bin"));
}

TEST(HidReport1, SaturatesAndClamps) {
  tracker::TrackResult r = test::golden_result();
  r.translation_mm = {5000.f, -5000.f, NAN};
  r.confidence = 3.0f;
  r.times_us = {70000.f, 0, 0, 0, 0};
  r.blendshapes[0] = -1.0f;
  r.blendshapes[1] = 2.0f;
  r.blendshapes[2] = NAN;
  PoseConverter c;
  TrackingReport b = encode_tracking_report(r, c.convert(r));
  EXPECT_EQ(i16(&b[20]), 32767);
  EXPECT_EQ(i16(&b[22]), -32768);
  EXPECT_EQ(i16(&b[24]), 0);
  EXPECT_EQ(b[9], 255);
  EXPECT_EQ(u16(&b[10]), 65535);
  EXPECT_EQ(b[26], 0);
  EXPECT_EQ(b[27], 255);
  EXPECT_EQ(b[28], 0);
}

TEST(HidReport1, NeutralIsIdentityQuaternion) {
  tracker::TrackResult r = test::result_with(kLookingIntoCamera);
  PoseConverter c;
  TrackingReport b = encode_tracking_report(r, c.convert(r));
  EXPECT_EQ(i16(&b[12]), 16384);
  EXPECT_EQ(i16(&b[14]), 0);
  EXPECT_EQ(i16(&b[16]), 0);
  EXPECT_EQ(i16(&b[18]), 0);
}

TEST(HidDescriptors, ReportSizesMatchTheLayouts) {
  test::ReportSizes t = test::walk_hid_descriptor(tracking_report_descriptor());
  ASSERT_TRUE(t.error.empty()) << t.error;
  EXPECT_EQ(t.collections_open, 0);
  ASSERT_EQ(t.input_bits.size(), 1u);
  EXPECT_EQ(t.input_bits.at(1) / 8 + 1, 80);  // with the ID byte
  EXPECT_EQ(t.input_bits.at(1) % 8, 0);
  EXPECT_TRUE(t.feature_bits.empty());

  test::ReportSizes h = test::walk_hid_descriptor(head_tracker_report_descriptor());
  ASSERT_TRUE(h.error.empty()) << h.error;
  EXPECT_EQ(h.collections_open, 0);
  EXPECT_EQ(h.max_depth, 2);
  EXPECT_EQ(h.input_bits.at(3) / 8 + 1, 14);
  EXPECT_EQ(h.feature_bits.at(3) / 8 + 1, 2);
  EXPECT_EQ(h.feature_bits.at(4) / 8 + 1, 40);
  EXPECT_EQ(h.input_bits.count(4), 0u);
}

TEST(HidDescriptors, StartWithTheirUsagePages) {
  auto t = tracking_report_descriptor();
  ASSERT_GE(t.size(), 5u);
  EXPECT_EQ(t[0], 0x06);  // Usage Page, 2 bytes
  EXPECT_EQ(t[1], 0x00);
  EXPECT_EQ(t[2], 0xFF);  // 0xFF00 vendor
  EXPECT_EQ(t[3], 0x09);
  EXPECT_EQ(t[4], 0x01);
  auto h = head_tracker_report_descriptor();
  EXPECT_EQ(h[0], 0x05);
  EXPECT_EQ(h[1], 0x20);  // Sensor page
  EXPECT_EQ(h[2], 0x09);
  EXPECT_EQ(h[3], 0xE1);  // Other: Custom
}

TEST(HeadTracker, FeatureReports) {
  auto info = encode_head_tracker_info();
  EXPECT_EQ(info[0], 4);
  EXPECT_EQ(std::string(info.begin() + 1, info.begin() + 24), "#AndroidHeadTracker#1.0");
  for (size_t i = 24; i < 40; ++i) EXPECT_EQ(info[i], 0);

  HeadTrackerState s{true, true, 63};
  auto b = encode_head_tracker_state(s);
  EXPECT_EQ(b[0], 3);
  EXPECT_EQ(b[1], 0xFF);
  auto d = decode_head_tracker_state(b);
  ASSERT_TRUE(d);
  EXPECT_TRUE(d->active());
  EXPECT_DOUBLE_EQ(d->period_ms(), 100.0);
  const uint8_t only_power[2] = {3, 0x02 | (0 << 2)};
  auto p = decode_head_tracker_state(only_power);
  ASSERT_TRUE(p);
  EXPECT_FALSE(p->active());
  EXPECT_DOUBLE_EQ(p->period_ms(), 10.0);
  const uint8_t wrong_len[3] = {3, 0, 0};
  EXPECT_FALSE(decode_head_tracker_state(wrong_len));
  const uint8_t wrong_id[2] = {4, 0};
  EXPECT_FALSE(decode_head_tracker_state(wrong_id));
}

TEST(HeadTracker, InputReportScaling) {
  auto b = encode_head_tracker_input({M_PI, -M_PI / 2, 0}, {32.0, -64.0, 1.0}, 7);
  EXPECT_EQ(b[0], 3);
  EXPECT_EQ(i16(&b[1]), 32767);
  EXPECT_EQ(i16(&b[3]), -16384);  // −π/2: −16383.5 rounds away from zero
  EXPECT_EQ(i16(&b[5]), 0);
  EXPECT_EQ(i16(&b[7]), 32767);
  EXPECT_EQ(i16(&b[9]), -32767);  // saturates at the logical minimum, never −32768
  EXPECT_EQ(i16(&b[11]), 1024);   // 1 rad/s = 32767/32 = 1023.97
  EXPECT_EQ(b[13], 7);
  // Turning left (+y in facet's head frame) is +z (up axis) in Android's axes.
  Vec3 a = to_android_axes({0, 0.3, 0});
  EXPECT_DOUBLE_EQ(a.z, 0.3);
  EXPECT_DOUBLE_EQ(a.x, 0);
}

TEST(HeadTracker, MatchesGoldenFile) {
  tracker::TrackResult r = test::golden_result();
  PoseConverter c;
  HeadPose p = c.convert(r);
  auto b = encode_head_tracker_input(to_android_axes(to_rotation_vector(p.rotation)), {0.5, -0.25, 0.125}, 2);
  EXPECT_EQ(std::vector<uint8_t>(b.begin(), b.end()), test::read_golden("hid_head_tracker3.bin"));
}

// ─── Writer ───

namespace {

// Fake syscalls: a scripted sequence of write results (errno values, 0 = success).
class FakeOps final : public FdOps {
 public:
  std::deque<int> write_results;
  std::deque<int> poll_results;
  int writes = 0, polls = 0;
  ssize_t write(int, const void*, size_t n) override {
    ++writes;
    int e = write_results.empty() ? 0 : write_results.front();
    if (!write_results.empty()) write_results.pop_front();
    if (e == 0) return ssize_t(n);
    errno = e;
    return -1;
  }
  int poll_out(int) override {
    ++polls;
    int r = poll_results.empty() ? 1 : poll_results.front();
    if (!poll_results.empty()) poll_results.pop_front();
    return r;
  }
};

}  // namespace

TEST(HidWriter, EagainDropsAndCounts) {
  FakeOps ops;
  ops.write_results = {0, EAGAIN, EAGAIN, 0};
  HidWriter w(-1, false, ops);
  TrackingReport b = golden_report();
  for (int i = 0; i < 4; ++i) EXPECT_TRUE(w.write(b));
  EXPECT_EQ(w.counters().written, 2u);
  EXPECT_EQ(w.counters().dropped_busy, 2u);
  EXPECT_FALSE(w.host_gone());
  EXPECT_EQ(ops.polls, 0);
}

TEST(HidWriter, EshutdownWaitsWithPollWithoutWriting) {
  FakeOps ops;
  ops.write_results = {ESHUTDOWN, 0};
  ops.poll_results = {0, 0, 1};
  HidWriter w(-1, false, ops);
  TrackingReport b = golden_report();
  EXPECT_TRUE(w.write(b));  // ESHUTDOWN: dropped, host gone
  EXPECT_TRUE(w.host_gone());
  EXPECT_TRUE(w.write(b));  // poll says not writable: no write attempted
  EXPECT_TRUE(w.write(b));
  EXPECT_EQ(ops.writes, 1);
  EXPECT_TRUE(w.write(b));  // poll says writable: written, host back
  EXPECT_EQ(ops.writes, 2);
  EXPECT_FALSE(w.host_gone());
  EXPECT_EQ(w.counters().dropped_host_gone, 3u);
  EXPECT_EQ(w.counters().written, 1u);
  EXPECT_EQ(ops.polls, 3);
}

TEST(HidWriter, OtherErrorsAreReported) {
  FakeOps ops;
  ops.write_results = {EIO};
  HidWriter w(-1, false, ops);
  auto r = w.write(golden_report());
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, EIO);
  EXPECT_EQ(w.counters().errors, 1u);
}

TEST(HidWriter, RealFifoFillsUpWithEagainAndNeverBlocks) {
  std::string dir = test::scratch_dir("hid_fifo");
  std::string path = dir + "/hidg";
  ASSERT_EQ(mkfifo(path.c_str(), 0600), 0);
  int reader = ::open(path.c_str(), O_RDONLY | O_NONBLOCK);  // a FIFO needs a reader for O_WRONLY
  ASSERT_GE(reader, 0);
  auto w = HidWriter::open(path);
  ASSERT_TRUE(w) << w.error().message;
  TrackingReport b = golden_report();
  // A pipe holds 64 KiB by default: 819 reports of 80 bytes, then EAGAIN. Bounded loop.
  for (int i = 0; i < 2000; ++i) ASSERT_TRUE((*w)->write(b));
  EXPECT_GT((*w)->counters().written, 0u);
  EXPECT_GT((*w)->counters().dropped_busy, 0u);
  EXPECT_EQ((*w)->counters().written + (*w)->counters().dropped_busy, 2000u);
  // Reading one report frees space: the next write goes through.
  uint8_t buf[80];
  ASSERT_EQ(::read(reader, buf, sizeof buf), 80);
  EXPECT_EQ(std::vector<uint8_t>(buf, buf + 80), std::vector<uint8_t>(b.begin(), b.end()));
  uint64_t before = (*w)->counters().written;
  // Free enough for a whole report even if the pipe accounts by pages.
  for (int i = 0; i < 100; ++i) (void)!::read(reader, buf, sizeof buf);
  ASSERT_TRUE((*w)->write(b));
  EXPECT_EQ((*w)->counters().written, before + 1);
  ::close(reader);
}

TEST(HidSink, WritesReportsToAFile) {
  register_builtin_sinks();
  std::string path = test::scratch_dir("hid_file") + "/reports.bin";
  auto s = create_sink("hid", {{"path", path}});
  ASSERT_TRUE(s) << s.error().message;
  ASSERT_TRUE((*s)->open());
  tracker::TrackResult r = test::golden_result();
  ASSERT_TRUE((*s)->publish(r, nullptr));
  r.seq += 1;
  ASSERT_TRUE((*s)->publish(r, nullptr));
  (*s)->close();
  struct stat st {};
  ASSERT_EQ(::stat(path.c_str(), &st), 0);
  EXPECT_EQ(st.st_size, 160);
  EXPECT_EQ((*s)->counters().errors, 0u);
  // facetd reads the counters for its summary after close(): they must still be there.
  EXPECT_EQ((*s)->counters().published, 2u);
  EXPECT_EQ((*s)->counters().dropped, 0u);
}
