#pragma once
// opentrack sink (DESIGN §5.1): "UDP over network" input of opentrack, default port 4242.
//
// Wire: one 48-byte datagram per tracked result: six little-endian IEEE doubles
//   x, y, z (cm), yaw, pitch, roll (degrees)
// Never NaN or infinity: a non-finite value is sent as 0 (opentrack's receiver drops a sample with
// any NaN). Nothing is sent while not tracking.
//
// Conventions, checked against opentrack's own code (opentrack/opentrack on GitHub):
//   * layout: tracker-udp/ftnoir_tracker_udp.cpp reads sizeof(double[6]) into its pose in the
//     order TX, TY, TZ, Yaw, Pitch, Roll and drops the datagram if any value is NaN.
//   * signs: two opentrack trackers with known source frames agree — tracker-steamvr/steamvr.cpp
//     (SteamVR: x right, y up, z back) computes yaw = atan2(R20, R00), pitch = atan2(−R12, R11),
//     roll = asin(R10), TX = −x, TY = y, TZ = z; tracker-neuralnet computes the same from its
//     camera model. Worked through, opentrack's axes are:
//       yaw   + = the user turns to their RIGHT        → yaw   = −HeadPose yaw
//       pitch + = chin up                               → pitch = +HeadPose pitch
//       roll  + = tilt toward the user's LEFT shoulder  → roll  = +HeadPose roll
//       x + = the user moves to their left (camera +x) → x = offset.x / 10
//       y + = up (camera −y)                            → y = −offset.y / 10
//       z + = away from the screen/camera (camera +z)   → z = offset.z / 10
//   where offset = HeadPose::offset_mm (relative to the recentered neutral; opentrack recenters
//   on its own too).
//
// Options ("sinks.opentrack"):
//   host     IPv4 string  "127.0.0.1"
//   port     int 1–65535  4242
//   rate_hz  number 0–1000  0 (= every result; otherwise at most this many per second of capture
//            time, the rest dropped and counted)
//   mirror   bool  false
// Thread safety: the encoder is a pure function; the sink is single-threaded.

#include <array>
#include <cstdint>

#include "facet/output/pose.h"

namespace facet::output::opentrack {

inline constexpr int kDefaultPort = 4242;
inline constexpr size_t kPacketSize = 48;

struct Pose6 {
  double x_cm = 0, y_cm = 0, z_cm = 0, yaw_deg = 0, pitch_deg = 0, roll_deg = 0;
};
Pose6 to_opentrack(const HeadPose& p);
std::array<uint8_t, kPacketSize> encode(const HeadPose& p);

}  // namespace facet::output::opentrack
