#pragma once
// facetctl's view of HID report 1 (DESIGN §4 "HID report 1"; the byte layout is in
// output/include/facet/output/hid.h): decoding, text and JSON-lines output, and the TrackResult
// that the bridge feeds to the network sinks.
// Thread safety: pure functions.

#include <array>
#include <cstdint>
#include <span>
#include <string>

#include "facet/hal/error.h"
#include "facet/output/pose.h"
#include "facet/tracker/track_result.h"

namespace facet::facetctl {

struct TrackingReport {
  uint8_t version = 0;
  uint16_t seq = 0;
  uint32_t capture_us = 0;           // device clock, wraps
  uint8_t state = 0;                 // 0 searching, 1 tracking, 2 lost
  double confidence = 0;             // 0..1
  uint16_t tracker_us = 0;
  output::Quat rotation;             // neutral-relative, head-frame axes (Q14 decoded)
  output::Vec3 translation_mm;       // camera frame
  std::array<double, tracker::kNumBlendshapes> blendshapes{};  // 0..1
};

// Exactly 80 bytes with report ID 1 and layout version 1; EINVAL naming what is wrong otherwise.
Result<TrackingReport> decode_tracking_report(std::span<const uint8_t> bytes);

// One line: "seq 4465 t 5000123.456 ms tracking conf 0.80 yaw 20.0 pitch 10.0 roll 0.0 ..."
std::string to_text(const TrackingReport& r);
// One JSON object per line (keys: seq, capture_us, state, confidence, tracker_us, rotation
// [w,x,y,z], euler_deg {yaw,pitch,roll}, translation_mm [x,y,z], blendshapes {arkitName: w}).
std::string to_json_line(const TrackingReport& r);

// The result a network sink would have seen on the device: rotation back in the camera frame
// (kLookingIntoCamera · rotation, so the sink's own neutral gives the same relative pose),
// translation, blendshapes, state and confidence; capture time = capture_us · 1000 ns; no
// landmarks (report 1 does not carry them: zeros).
tracker::TrackResult to_track_result(const TrackingReport& r);

}  // namespace facet::facetctl
