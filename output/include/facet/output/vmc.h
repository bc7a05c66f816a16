#pragma once
// VMC sink (DESIGN §5.1): the VMC protocol (OSC 1.0 over UDP) as a Performer/Assistant sends it
// to a Marionette (VSeeFace, Warudo, VNyan, ... listen on 39539).
//
// Per result, OSC bundles (time tag 1 = immediately), each at most 1500 bytes; the messages are
// split over as many bundles as needed (2 per frame with one name set), in this order:
//   /VMC/Ext/OK ,iiii        loaded 1, calibration state 3 (calibrated), calibration mode 0,
//                            tracking 1 while tracking else 0
//   /VMC/Ext/T ,f            the sender's relative time (the spec: "the sender's current relative
//                            time, mainly used to check the link is alive"): seconds of capture time
//                            since the sink's first result, modulo 16384 s, so a float32 keeps a resolution
//                            of 2^-9 s (1.95 ms) or better however long facetd runs (a wrap every
//                            4 h 33 min; EVMC4U only stores it, ExternalReceiver.GetRemoteTime)
//   — while tracking only —
//   /VMC/Ext/Root/Pos ,sfffffff  "root", position p.x p.y p.z, rotation 0 0 0 1
//   /VMC/Ext/Bone/Pos ,sfffffff  "Neck", neck_position, neck rotation q.x q.y q.z q.w
//   /VMC/Ext/Bone/Pos ,sfffffff  "Head", head_position, head rotation (local to the neck)
//   /VMC/Ext/Blend/Val ,sf   one name set, option `blendshapes`:
//     "perfect_sync" (default)  the 52 ARKit names with a capital first letter ("EyeBlinkLeft",
//                               "JawOpen", ..., "TongueOut"): Perfect Sync avatars (VSeeFace,
//                               Warudo, VNyan, EVMC4U with such a VRM)
//     "vrm0"                    the 12 VRM 0.x presets below, for avatars without Perfect Sync
//     "both"                    both sets — a Perfect Sync avatar then gets each blink and the mouth
//                               twice (it has the presets too), so only for mixed setups
//     VRM 0.x presets: Blink = mean(eyeBlinkLeft, eyeBlinkRight), Blink_L = eyeBlinkLeft,
//        Blink_R = eyeBlinkRight, A = jawOpen·(1 − round), I = wide·(1 − jawOpen),
//        U = mouthPucker·(1 − jawOpen), E = wide·jawOpen, O = mouthFunnel·jawOpen,
//        Joy = mean(mouthSmileLeft, Right), Angry = mean(browDownLeft, Right),
//        Sorrow = max(mean(mouthFrownLeft, Right), browInnerUp·0.5), Fun = mean(cheekSquintLeft, Right)
//        with round = max(mouthFunnel, mouthPucker), wide = mean(mouthStretchLeft, Right)
//        (facet's own mapping; each clamped to [0, 1]). EVMC4U also maps these to VRM 1.0 names
//        (ExternalReceiver.SetBlend: joy → happy, a → aa, blink_l → blinkleft, ...), case-insensitively.
//   /VMC/Ext/Blend/Apply ,   once, last message of the last bundle
// Checked against the VMC protocol specification (protocol.vmc.info, Marionette spec: OK v2.7
// with 4 ints, T, Root/Pos "root" position then quaternion, Bone/Pos per Unity HumanBodyBones name,
// Blend/Val + Blend/Apply, names case-sensitive) and against EVMC4U's receiver
// (gpsnmeajp/EasyVirtualMotionCaptureForUnity, EVMC4U/ExternalReceiver.cs).
//
// Bone positions: a receiver applies them. EVMC4U caches each Bone/Pos (ProcessMessage) and, with
// BonePositionSynchronize on (its default), BoneSynchronizeSingle sets the bone's
// Transform.localPosition to the sent position and localRotation to the sent rotation. A position
// of 0 puts the neck inside the chest and the head inside the neck. A tracker that knows only the
// head therefore sends the rest-pose local positions of a humanoid rig: Neck relative to its parent
// (UpperChest or Chest) and Head relative to the Neck, in metres. facet cannot know the avatar's
// own bone lengths; the defaults (0, 0.10, 0) and (0, 0.08, 0) are those of a typical adult VRM
// rig (VRoid-like proportions, not measured per avatar): the head ends up above the chest, at
// most a few centimetres off the avatar's own proportions. For exact proportions, switch off the
// receiver's bone-position sync (EVMC4U: BonePositionSynchronize; its rotations still apply).
//
// Eyes: no LeftEye/RightEye bones are sent (their rest positions in the head are avatar-specific
// and EVMC4U would apply the position too). The gaze reaches the avatar through the EyeLook*
// Perfect Sync shapes, which are 0 until the tracker tracks pupils (issue 33).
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
//   blendshapes   "perfect_sync" | "vrm0" | "both"  "perfect_sync"
//   neck_length_m number 0–0.5  0.10   Neck bone local position (0, this, 0), metres
//   head_length_m number 0–0.5  0.08   Head bone local position (0, this, 0), metres
// Thread safety: the encoder is a pure function; the sink is single-threaded.

#include <cstdint>
#include <string>
#include <vector>

#include "facet/output/pose.h"
#include "facet/tracker/track_result.h"

namespace facet::output::vmc {

inline constexpr int kDefaultPort = 39539;
inline constexpr size_t kMaxBundleBytes = 1500;

inline constexpr double kTimeWrapS = 16384.0;  // /VMC/Ext/T wraps here (2^14 s)

enum class NameSet { kPerfectSync, kVrm0, kBoth };

struct Options {
  double neck_ratio = 0.3;
  NameSet blendshapes = NameSet::kPerfectSync;
  double neck_length_m = 0.10;
  double head_length_m = 0.08;
};

// The /VMC/Ext/T value for `elapsed_ns` of capture time since the sink opened (≥ 0).
float relative_time_s(int64_t elapsed_ns);

// The avatar's Unity rotation for a neutral-relative head rotation: (x, y, z, w).
struct UnityQuat {
  float x = 0, y = 0, z = 0, w = 1;
};
UnityQuat to_unity(const Quat& rel);

// "eyeBlinkLeft" → "EyeBlinkLeft".
std::string perfect_sync_name(int arkit_index);

// `time_s`: the /VMC/Ext/T value (relative_time_s).
std::vector<std::vector<uint8_t>> encode(const tracker::TrackResult& r, const HeadPose& pose,
                                         const Options& o, float time_s);

}  // namespace facet::output::vmc
