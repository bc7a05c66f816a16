#include <algorithm>
#include <cmath>
#include <cstring>

#include "facet/output/hid.h"

namespace facet::output::hid {
namespace {

void put_u16(uint8_t* p, uint16_t v) {
  p[0] = uint8_t(v);
  p[1] = uint8_t(v >> 8);
}
void put_u32(uint8_t* p, uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = uint8_t(v >> (8 * i));
}
void put_i16(uint8_t* p, int16_t v) { put_u16(p, uint16_t(v)); }

}  // namespace

int16_t saturate_i16(double v) {
  if (std::isnan(v)) return 0;
  if (v >= 32767.0) return 32767;
  if (v <= -32768.0) return -32768;
  return int16_t(std::lround(v));
}

uint8_t unit_to_u8(double v) {
  if (!(v > 0)) return 0;  // also NaN
  if (v >= 1) return 255;
  return uint8_t(std::lround(v * 255.0));
}

TrackingReport encode_tracking_report(const tracker::TrackResult& r, const HeadPose& pose) {
  TrackingReport b{};
  b[0] = kTrackingReportId;
  b[1] = kTrackingLayoutVersion;
  put_u16(&b[2], uint16_t(r.seq & 0xFFFF));
  put_u32(&b[4], uint32_t(uint64_t(r.capture_ns / 1000)));
  b[8] = uint8_t(r.state);
  b[9] = unit_to_u8(r.confidence);
  const auto& t = r.times_us;
  double us = double(t.detect) + t.sample + t.regress + t.post_process + t.dem;
  b[10] = 0;
  put_u16(&b[10], !(us > 0) ? 0 : (us >= 65535 ? 65535 : uint16_t(std::lround(us))));
  const Quat& q = pose.rotation;
  put_i16(&b[12], saturate_i16(q.w * 16384.0));
  put_i16(&b[14], saturate_i16(q.x * 16384.0));
  put_i16(&b[16], saturate_i16(q.y * 16384.0));
  put_i16(&b[18], saturate_i16(q.z * 16384.0));
  put_i16(&b[20], saturate_i16(pose.translation_mm.x * 10.0));
  put_i16(&b[22], saturate_i16(pose.translation_mm.y * 10.0));
  put_i16(&b[24], saturate_i16(pose.translation_mm.z * 10.0));
  for (int i = 0; i < tracker::kNumBlendshapes; ++i)
    b[size_t(26 + i)] = unit_to_u8(pose.blendshapes[size_t(i)]);
  put_u16(&b[78], 0);
  return b;
}

std::array<uint8_t, kHeadTrackerStateSize> encode_head_tracker_state(const HeadTrackerState& s) {
  return {kHeadTrackerReportId, uint8_t((s.reporting ? 1 : 0) | (s.powered ? 2 : 0) |
                                        ((s.interval_raw & 0x3F) << 2))};
}

Result<HeadTrackerState> decode_head_tracker_state(std::span<const uint8_t> bytes) {
  if (bytes.size() != kHeadTrackerStateSize)
    return fail(EINVAL, "hid: feature report 3 must be 2 bytes, got " + std::to_string(bytes.size()));
  if (bytes[0] != kHeadTrackerReportId)
    return fail(EINVAL, "hid: feature report 3 has report ID " + std::to_string(bytes[0]));
  HeadTrackerState s;
  s.reporting = bytes[1] & 1;
  s.powered = bytes[1] & 2;
  s.interval_raw = uint8_t(bytes[1] >> 2);
  return s;
}

std::array<uint8_t, kHeadTrackerInfoSize> encode_head_tracker_info() {
  std::array<uint8_t, kHeadTrackerInfoSize> b{};
  b[0] = kHeadTrackerInfoReportId;
  static constexpr char kDesc[] = "#AndroidHeadTracker#1.0";
  static_assert(sizeof(kDesc) - 1 == 23);
  std::memcpy(&b[1], kDesc, 23);
  // bytes 24..39: persistent unique ID, all zero for a standalone tracker (§4.1)
  return b;
}

Vec3 to_android_axes(const Vec3& v) { return {-v.x, v.z, v.y}; }

HeadTrackerInput encode_head_tracker_input(const Vec3& rv, const Vec3& w, uint8_t reset_counter) {
  HeadTrackerInput b{};
  b[0] = kHeadTrackerReportId;
  // Logical range is ±32767 (the descriptor's), so −32768 is never sent.
  const double kRv = 32767.0 / M_PI, kW = 32767.0 / 32.0;
  auto sym = [](double v) { return std::max<int16_t>(-32767, saturate_i16(v)); };
  put_i16(&b[1], sym(rv.x * kRv));
  put_i16(&b[3], sym(rv.y * kRv));
  put_i16(&b[5], sym(rv.z * kRv));
  put_i16(&b[7], sym(w.x * kW));
  put_i16(&b[9], sym(w.y * kW));
  put_i16(&b[11], sym(w.z * kW));
  b[13] = reset_counter;
  return b;
}

}  // namespace facet::output::hid
