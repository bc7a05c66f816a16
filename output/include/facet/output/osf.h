#pragma once
// OpenSeeFace sink (DESIGN §5.1): the binary record OpenSeeFace's facetracker.py sends to
// VSeeFace and other OSF clients, default port 11573.
//
// Wire: one datagram per tracked result holding one packed little-endian 1785-byte record (none
// while not tracking):
//   @0    f64      time, Unix seconds (capture time mapped from CLOCK_MONOTONIC to the realtime clock)
//   @8    i32      face id (option face_id)
//   @12   f32 × 2  width, height (frame pixels)
//   @20   f32 × 2  right-eye open, left-eye open = 1 − eyeBlinkRight, 1 − eyeBlinkLeft
//   @28   u8       3D fit success (1 while tracking)
//   @29   f32      fit error: 0 (facet has no PnP reprojection error to report)
//   @33   f32 × 4  quaternion x, y, z, w        } of OSF's rotation matrix M, see below
//   @49   f32 × 3  Euler angles, degrees        }
//   @61   f32 × 3  translation (OSF model units, OSF camera axes)
//   @73   f32 × 68 confidence per point (TrackResult::confidence for all)
//   @345  f32 × 68 × 2  (x, y) image pixels, OSF point order (below)
//   @889  f32 × 70 × 3  3D points (OSF's sent axes: x = subject's right, y down, z into the face)
//   @1729 f32 × 14 features: eye_l, eye_r, eyebrow_steepness_l, eyebrow_updown_l, eyebrow_quirk_l,
//                  eyebrow_steepness_r, eyebrow_updown_r, eyebrow_quirk_r, mouth_corner_updown_l,
//                  mouth_corner_inout_l, mouth_corner_updown_r, mouth_corner_inout_r, mouth_open,
//                  mouth_wide (each −1…1, _l = the subject's left)
//
// What the reference sender does (emilianavt/OpenSeeFace facetracker.py and tracker.py, read for
// this sink): landmarks are held as (row, column) and the camera matrix is
// [[w, 0, w/2], [0, w, h/2], [0, 0, 1]] applied to them, so its solvePnP works in a TRANSPOSED
// image frame C' = (x' = image down, y' = image right, z' = forward); its 3D model has x toward
// the subject's RIGHT, y up, z out of the face, origin at the nose tip (point 30). The record
// carries quaternion = matrix_to_quaternion(M) — which yields the quaternion of Mᵀ, in x, y, z, w
// order — and Euler = cv2.RQDecomp3x3(M), with M the PnP rotation (model → C'), and tvec.
// facet reproduces that: with R = HeadPose::camera_rotation (head → OpenCV camera),
//   M = P · R · S,  P = swap of camera x and y,  S = diag(−1, 1, 1) (facet's head x is the
//   subject's left);  at the neutral pose M = [[0,−1,0],[−1,0,0],[0,0,−1]].
//   tvec = P · (t + R·o) / k, o = the nose tip in facet's head frame, k = mm per OSF model unit.
//   OSF's model has its outer eye corners 0.6318 units apart; facet takes that span as 90 mm
//   (k = 142.45 mm/unit, an adult average, not measured per user) and the nose tip 0.2983 units
//   below and 0.2851 units in front of the eye-corner midpoint (OSF's model, scaled by k).
// The 2D points: OSF's 66 points are NOT iBUG-68 minus the inner mouth corners in iBUG order —
// its tracker.py model and feature code put the mouth as: 48–52 = iBUG 49–53 (upper outer lip
// without corners), 53–57 = iBUG 55–59 (lower outer), 58 = iBUG 48 (right corner), 59–61 = iBUG
// 61–63 (inner upper), 62 = iBUG 54 (left corner), 63–65 = iBUG 65–67 (inner lower); 0–47 are
// iBUG 0–47; 66, 67 = right, left pupil. facet has no pupil tracker: a pupil is sent at the mean
// of its eye's six landmarks. (DESIGN §5.1 says "iBUG without 60 and 64"; the reference disagrees
// — see kOsfToIbug.)
// The 3D points are facet's own estimate: each landmark back-projected to the depth of the head
// origin and expressed in OSF's model axes/units; 68, 69 = right, left eyeball centre (the pupil
// pushed 0.385 × eye width behind it, as OSF does). The features are derived from the
// blendshapes (formulas in osf_sink.cpp); OSF's own are adaptive per user.
// Mirror applies to the pose and the blendshape-derived fields; 2D/3D points stay as seen.
// *unverified*: how a given receiver (VSeeFace) weights the 3D points and features.
//
// Options ("sinks.osf"):
//   host     IPv4 string  "127.0.0.1"
//   port     int 1–65535  11573
//   rate_hz  number 0–1000  0 (= every result)
//   mirror   bool  false
//   face_id  int 0–1000000  0
// Thread safety: the encoder is a pure function; the sink is single-threaded.

#include <array>
#include <cstdint>

#include "facet/output/pose.h"
#include "facet/tracker/track_result.h"

namespace facet::output::osf {

inline constexpr int kDefaultPort = 11573;
inline constexpr size_t kRecordSize = 1785;
inline constexpr int kPupilRight = -1, kPupilLeft = -2;
// OSF point index → iBUG index (or kPupilRight / kPupilLeft).
extern const std::array<int, 68> kOsfToIbug;

using Record = std::array<uint8_t, kRecordSize>;
Record encode(const tracker::TrackResult& r, const HeadPose& pose, double unix_time, int face_id);

}  // namespace facet::output::osf
