#pragma once
// Constructed head poses for the output tests, built from where the head's axes point in the
// camera frame (independent of the Euler code under test).

#include <cmath>

#include "facet/output/pose.h"
#include "facet/tracker/track_result.h"

namespace facet::test {

// Rotation whose columns are the head's x (subject's left), y (up), z (out of the face) axes
// expressed in camera coordinates.
inline output::Quat head_axes_in_camera(const output::Vec3& left, const output::Vec3& up,
                                        const output::Vec3& fwd) {
  output::Mat3 m{{{left.x, up.x, fwd.x}, {left.y, up.y, fwd.y}, {left.z, up.z, fwd.z}}};
  return output::from_matrix(m);
}

inline double deg(double d) { return d * M_PI / 180.0; }

// The subject turns to THEIR left by `a` degrees: the face (+z) swings toward camera +x (image
// right, the subject's left), the left ear moves away from the camera.
inline output::Quat turned_left(double a) {
  double c = std::cos(deg(a)), s = std::sin(deg(a));
  return head_axes_in_camera({c, 0, s}, {0, -1, 0}, {s, 0, -c});
}
// Chin up by `a` degrees: the face tilts toward camera −y (up), the top of the head goes back.
inline output::Quat chin_up(double a) {
  double c = std::cos(deg(a)), s = std::sin(deg(a));
  return head_axes_in_camera({1, 0, 0}, {0, -c, s}, {0, -s, -c});
}
// Head tilts toward the subject's LEFT shoulder by `a` degrees: the top of the head moves toward
// camera +x, the left ear goes down (+y).
inline output::Quat tilted_left(double a) {
  double c = std::cos(deg(a)), s = std::sin(deg(a));
  return head_axes_in_camera({c, s, 0}, {s, -c, 0}, {0, 0, -1});
}

inline tracker::TrackResult result_with(const output::Quat& q, float tx = 0, float ty = 0,
                                        float tz = 600) {
  tracker::TrackResult r;
  r.state = tracker::TrackState::kTracking;
  r.rotation = {float(q.w), float(q.x), float(q.y), float(q.z)};
  r.translation_mm = {tx, ty, tz};
  return r;
}

// The Unix time the golden OpenSeeFace record carries.
inline constexpr double kGoldenUnixTime = 1700000000.25;

// A fixed, fully populated result for the golden packets.
inline tracker::TrackResult golden_result() {
  tracker::TrackResult r;
  r.seq = 70001;  // wraps to 4465 in u16
  r.capture_ns = 5'000'123'456'789;
  r.done_ns = r.capture_ns + 4'200'000;
  r.state = tracker::TrackState::kTracking;
  r.faces_seen = 1;
  r.confidence = 0.8f;
  // yaw +20° (turned left) composed with chin up 10°: built from the axes, like the fixtures.
  output::Quat q = turned_left(20) * output::conjugate(output::kLookingIntoCamera) * chin_up(10);
  r.rotation = {float(q.w), float(q.x), float(q.y), float(q.z)};
  r.translation_mm = {12.5f, -30.25f, 612.0f};
  for (int i = 0; i < tracker::kNumBlendshapes; ++i) r.blendshapes[size_t(i)] = float(i) / 51.0f;
  r.blendshapes[51] = 0.0f;  // tongueOut is never tracked
  for (int i = 0; i < tracker::kNumLandmarks; ++i)
    r.landmarks[size_t(i)] = {200.0f + 3.0f * float(i), 150.0f + 2.0f * float(i % 17)};
  r.focal_px = 640.0f;
  r.frame_width = 640;
  r.frame_height = 480;
  r.times_us = {0.0f, 800.5f, 2100.25f, 300.0f, 50.0f};
  return r;
}

}  // namespace facet::test
