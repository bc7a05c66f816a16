#include "report_decode.h"

#include <nlohmann/json.hpp>

#include <cstdio>

#include "facet/output/hid.h"

namespace facet::facetctl {
namespace {

uint16_t u16(const uint8_t* p) { return uint16_t(p[0] | p[1] << 8); }
int16_t i16(const uint8_t* p) { return int16_t(u16(p)); }
uint32_t u32(const uint8_t* p) { return uint32_t(p[0]) | uint32_t(p[1]) << 8 | uint32_t(p[2]) << 16 | uint32_t(p[3]) << 24; }

const char* state_name(uint8_t s) { return s == 0 ? "searching" : s == 1 ? "tracking" : s == 2 ? "lost" : "unknown"; }

}  // namespace

Result<TrackingReport> decode_tracking_report(std::span<const uint8_t> b) {
  if (b.size() != output::hid::kTrackingReportSize)
    return fail(EINVAL, "report 1: " + std::to_string(b.size()) + " bytes, expected 80 (with the report ID)");
  if (b[0] != output::hid::kTrackingReportId) return fail(EINVAL, "report 1: report ID " + std::to_string(b[0]));
  if (b[1] != output::hid::kTrackingLayoutVersion)
    return fail(EINVAL, "report 1: layout version " + std::to_string(b[1]) + " (facetctl reads version 1)");
  TrackingReport r;
  r.version = b[1];
  r.seq = u16(&b[2]);
  r.capture_us = u32(&b[4]);
  r.state = b[8];
  r.confidence = b[9] / 255.0;
  r.tracker_us = u16(&b[10]);
  r.rotation = {i16(&b[12]) / 16384.0, i16(&b[14]) / 16384.0, i16(&b[16]) / 16384.0, i16(&b[18]) / 16384.0};
  r.translation_mm = {i16(&b[20]) / 10.0, i16(&b[22]) / 10.0, i16(&b[24]) / 10.0};
  for (int i = 0; i < tracker::kNumBlendshapes; ++i) r.blendshapes[size_t(i)] = b[size_t(26 + i)] / 255.0;
  return r;
}

std::string to_text(const TrackingReport& r) {
  output::EulerDeg e = output::to_euler_deg(output::normalized(r.rotation));
  char buf[256];
  std::snprintf(buf, sizeof buf,
                "seq %5u t %12.3f ms %-9s conf %.2f yaw %6.1f pitch %6.1f roll %6.1f xyz %7.1f %7.1f %7.1f mm",
                r.seq, r.capture_us / 1000.0, state_name(r.state), r.confidence, e.yaw, e.pitch, e.roll,
                r.translation_mm.x, r.translation_mm.y, r.translation_mm.z);
  std::string s = buf;
  // The three strongest shapes.
  std::array<int, 3> top{-1, -1, -1};
  for (int i = 0; i < tracker::kNumBlendshapes; ++i) {
    for (int k = 0; k < 3; ++k) {
      if (top[size_t(k)] < 0 || r.blendshapes[size_t(i)] > r.blendshapes[size_t(top[size_t(k)])]) {
        for (int j = 2; j > k; --j) top[size_t(j)] = top[size_t(j - 1)];
        top[size_t(k)] = i;
        break;
      }
    }
  }
  for (int i : top) {
    if (i < 0 || r.blendshapes[size_t(i)] <= 0) continue;
    std::snprintf(buf, sizeof buf, " %s %.2f", std::string(tracker::kArkitNames[size_t(i)]).c_str(),
                  r.blendshapes[size_t(i)]);
    s += buf;
  }
  return s;
}

std::string to_json_line(const TrackingReport& r) {
  output::EulerDeg e = output::to_euler_deg(output::normalized(r.rotation));
  nlohmann::ordered_json j;
  j["seq"] = r.seq;
  j["capture_us"] = r.capture_us;
  j["state"] = state_name(r.state);
  j["confidence"] = r.confidence;
  j["tracker_us"] = r.tracker_us;
  j["rotation"] = {r.rotation.w, r.rotation.x, r.rotation.y, r.rotation.z};
  j["euler_deg"] = {{"yaw", e.yaw}, {"pitch", e.pitch}, {"roll", e.roll}};
  j["translation_mm"] = {r.translation_mm.x, r.translation_mm.y, r.translation_mm.z};
  nlohmann::ordered_json shapes;
  for (int i = 0; i < tracker::kNumBlendshapes; ++i)
    shapes[std::string(tracker::kArkitNames[size_t(i)])] = r.blendshapes[size_t(i)];
  j["blendshapes"] = shapes;
  return j.dump();
}

tracker::TrackResult to_track_result(const TrackingReport& r) {
  tracker::TrackResult t;
  t.seq = r.seq;
  t.capture_ns = int64_t(r.capture_us) * 1000;
  t.done_ns = t.capture_ns;
  t.state = r.state <= 2 ? tracker::TrackState(r.state) : tracker::TrackState::kLost;
  t.faces_seen = t.state == tracker::TrackState::kTracking ? 1 : 0;
  t.confidence = float(r.confidence);
  output::Quat cam = output::kLookingIntoCamera * output::normalized(r.rotation);
  t.rotation = {float(cam.w), float(cam.x), float(cam.y), float(cam.z)};
  t.translation_mm = {float(r.translation_mm.x), float(r.translation_mm.y), float(r.translation_mm.z)};
  for (int i = 0; i < tracker::kNumBlendshapes; ++i) t.blendshapes[size_t(i)] = float(r.blendshapes[size_t(i)]);
  t.times_us.regress = float(r.tracker_us);
  return t;
}

}  // namespace facet::facetctl
