#include <algorithm>
#include <cmath>
#include <cstring>

#include "facet/hal/crc32.h"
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

std::array<uint8_t, kHeadTrackerInfoSize> encode_head_tracker_info(const UniqueId& id) {
  std::array<uint8_t, kHeadTrackerInfoSize> b{};
  b[0] = kHeadTrackerInfoReportId;
  static constexpr char kDesc[] = "#AndroidHeadTracker#1.0";
  static_assert(sizeof(kDesc) - 1 == 23);
  std::memcpy(&b[1], kDesc, 23);
  std::memcpy(&b[24], id.data(), id.size());
  return b;
}

UniqueId head_tracker_unique_id(const std::string& serial) {
  // Four CRC-32s of the serial under different prefixes: 128 bits that only depend on the serial.
  UniqueId u{};
  for (uint32_t i = 0; i < 4; ++i) {
    std::string name = "facet-head-tracker/" + std::to_string(i) + "/" + serial;
    uint32_t c = hal::crc32({reinterpret_cast<const uint8_t*>(name.data()), name.size()});
    for (int k = 0; k < 4; ++k) u[size_t(4 * i + uint32_t(k))] = uint8_t(c >> (24 - 8 * k));
  }
  u[6] = uint8_t((u[6] & 0x0F) | 0x80);  // version 8 (custom)
  u[8] = uint8_t((u[8] & 0x3F) | 0x80);  // variant 10xx
  return u;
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

bool HeadTrackerEncoder::encode(const tracker::TrackResult& r, const HeadPose& p, uint8_t recenter_count,
                                HeadTrackerInput& out) {
  if (r.state != tracker::TrackState::kTracking) return false;
  Vec3 w{};
  if (has_prev_ && r.capture_ns > prev_ns_) {
    // Rotation from the previous head frame to the current one, in the current head frame.
    Vec3 d = to_rotation_vector(conjugate(prev_rot_) * p.rotation);
    double dt = double(r.capture_ns - prev_ns_) * 1e-9;
    w = {d.x / dt, d.y / dt, d.z / dt};
  }
  if (has_prev_ && recenter_count != prev_count_) w = {};  // the reference jumped
  has_prev_ = true;
  prev_rot_ = p.rotation;
  prev_ns_ = r.capture_ns;
  prev_count_ = recenter_count;
  out = encode_head_tracker_input(to_android_axes(to_rotation_vector(p.rotation)), to_android_axes(w), recenter_count);
  return true;
}

}  // namespace facet::output::hid
