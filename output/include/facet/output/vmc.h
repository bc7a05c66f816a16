#pragma once
// VMC sink (DESIGN §5.1): the VMC protocol (OSC 1.0 over UDP) as a Performer/Assistant sends it
// to a Marionette (VSeeFace, Warudo, VNyan, ... listen on 39539).
//
// Per result, OSC bundles (time tag 1 = immediately), each at most 1500 bytes; the messages are
// split over as many bundles as needed (about 3 per frame with both name sets), in this order:
//   /VMC/Ext/OK ,iiii        loaded 1, calibration state 3 (calibrated), calibration mode 0,
//                            tracking 1 while tracking else 0
//   /VMC/Ext/T ,f            capture time, seconds (CLOCK_MONOTONIC)
//   — while tracking only —
//   /VMC/Ext/Root/Pos ,sfffffff  "root", position p.x p.y p.z, rotation 0 0 0 1
//   /VMC/Ext/Bone/Pos ,sfffffff  "Neck", 0 0 0, neck rotation q.x q.y q.z q.w
//   /VMC/Ext/Bone/Pos ,sfffffff  "Head", 0 0 0, head rotation (local to the neck)
//   /VMC/Ext/Blend/Val ,sf   × 52 Perfect Sync names (ARKit names with a capital first letter,
//                            "EyeBlinkLeft", "JawOpen", ..., "TongueOut"), when perfect_sync
//   /VMC/Ext/Blend/Val ,sf   × 12 VRM 0.x presets, when vrm_presets:
//        Blink = mean(eyeBlinkLeft, eyeBlinkRight), Blink_L = eyeBlinkLeft, Blink_R = eyeBlinkRight,
//        A = jawOpen·(1 − round), I = wide·(1 − jawOpen), U = mouthPucker·(1 − jawOpen),
//        E = wide·jawOpen, O = mouthFunnel·jawOpen, Joy = mean(mouthSmileLeft, Right),
//        Angry = mean(browDownLeft, Right), Sorrow = max(mean(mouthFrownLeft, Right), browInnerUp·0.5),
//        Fun = mean(cheekSquintLeft, Right)
//        with round = max(mouthFunnel, mouthPucker), wide = mean(mouthStretchLeft, Right)
//        (facet's own mapping; each clamped to [0, 1])
//   /VMC/Ext/Blend/Apply ,   once, last message of the last bundle
// Checked against the VMC protocol specification (protocol.vmc.info, Marionette spec: OK v2.7
// with 4 ints, T, Root/Pos "root" position then quaternion, Bone/Pos per Unity HumanBodyBones name,
// Blend/Val + Blend/Apply, names case-sensitive) — the page, not a receiver's code.
//
// Unity conversion (VMC values are Unity local transforms: left-handed, +X right, +Y up, +Z
// forward, metres, quaternion x y z w). The avatar faces the user, and the rule of §5.1 is that
// the avatar turns to ITS OWN left when the user turns to theirs. facet's head frame (x = the
// subject's left, y up, z out of the face) maps to the avatar's Unity frame (X = the avatar's
// right, Y up, Z its forward) by X = −x: the rotation matrix becomes S·R·S (S = diag(−1, 1, 1)),
// i.e. quaternion (w, x, y, z) → Unity (x, −y, −z, w). Consequences, derived from Unity's
// conventions: user turns left (yaw +) → Unity rotation about Y by −yaw (Unity's + is a right
// turn); chin up (pitch +) → about X by −pitch (Unity's +X tips the nose down); tilt toward the
// left shoulder (roll +) → about Z by +roll. Mirror reverses yaw and roll (and swaps the sides).
// The neck carries neck_ratio of the rotation (slerp from identity), the head the rest; bone
// rotations are meant for a normalized (VRM) rig whose rest pose is identity. The root moves with
// the head's offset from the neutral: p = (−Δx, −Δy, −Δz) / 1000 m from the camera-frame offset
// (toward the camera = avatar forward).
//
// Options ("sinks.vmc"):
//   host          IPv4 string  "127.0.0.1"
//   port          int 1–65535  39539
//   rate_hz       number 0–1000  0 (= every result)
//   mirror        bool  false
//   neck_ratio    number 0–1  0.3
//   perfect_sync  bool  true
//   vrm_presets   bool  true
// Thread safety: the encoder is a pure function; the sink is single-threaded.

#include <cstdint>
#include <string>
#include <vector>

#include "facet/output/pose.h"
#include "facet/tracker/track_result.h"

namespace facet::output::vmc {

inline constexpr int kDefaultPort = 39539;
inline constexpr size_t kMaxBundleBytes = 1500;

struct Options {
  double neck_ratio = 0.3;
  bool perfect_sync = true;
  bool vrm_presets = true;
};

// The avatar's Unity rotation for a neutral-relative head rotation: (x, y, z, w).
struct UnityQuat {
  float x = 0, y = 0, z = 0, w = 1;
};
UnityQuat to_unity(const Quat& rel);

// "eyeBlinkLeft" → "EyeBlinkLeft".
std::string perfect_sync_name(int arkit_index);

std::vector<std::vector<uint8_t>> encode(const tracker::TrackResult& r, const HeadPose& pose,
                                         const Options& o);

}  // namespace facet::output::vmc
