#pragma once
// TrackResult: what the tracker produces for each processed frame (DESIGN §2), and the ARKit-52
// blendshape order every output uses (DESIGN §3).
//
// Conventions: rotation is a unit quaternion (w, x, y, z) taking head-frame vectors to the camera
// frame (OpenCV camera: x right, y down, z forward). The head frame is the face model's (x toward
// the subject's left, y up, z out of the face), origin at the midpoint of the outer eye corners,
// millimetres. Looking straight into the camera is 180° about x.

#include <array>
#include <cstdint>
#include <string_view>

namespace facet::tracker {

inline constexpr int kNumLandmarks = 68;
inline constexpr int kNumBlendshapes = 52;

enum class TrackState : uint8_t { kSearching = 0, kTracking = 1, kLost = 2 };
std::string_view to_string(TrackState s);

struct Point2f {
  float x = 0, y = 0;
};

// One eye's gaze (issue 33, docs/eyes.md): the eye's rotation in the head frame, degrees; yaw + =
// toward the subject's left, pitch + = up; 0, 0 = straight out of the face.
struct EyeGaze {
  float yaw_deg = 0, pitch_deg = 0;
  Point2f pupil{};    // image pixels; the centre of the eye's six landmarks when not seen
  bool seen = false;  // the pupil was found in this frame (false: held, e.g. through a blink)
};

// Per-stage costs of one frame, microseconds.
struct StageTimes {
  float detect = 0, sample = 0, regress = 0, post_process = 0, dem = 0;
};

struct TrackResult {
  uint64_t seq = 0;
  int64_t capture_ns = 0;  // CLOCK_MONOTONIC
  int64_t done_ns = 0;     // CLOCK_MONOTONIC, when tracking finished
  TrackState state = TrackState::kSearching;
  int faces_seen = 0;
  // 0..1: how likely the landmarks are on the face (tracker_impl.cpp states its definition);
  // 0 when not tracking.
  float confidence = 0;
  // The measures behind it, % of the outer-eye distance of the tracked landmarks (0 when not
  // tracking): fit_residual, the mean distance between the regressed landmarks and the refitted 3D
  // model's projection; mirror_spread, the mean distance between the cascade's run on the image and
  // its run on the mirror image (mirrored back), 0 when mirror tracking is off.
  float fit_residual = 0, mirror_spread = 0;
  // The check against a fresh start (tracker_tuning.h VerifyOptions) when it ran on this frame:
  // the worst landmark group's distance between the fresh run and the tracked landmarks (%, as
  // above; −1 when no check ran), and whether the landmarks were restarted from the detector.
  float verify_distance = -1;
  bool restarted = false;
  std::array<float, 4> rotation{1, 0, 0, 0};  // w, x, y, z: head -> camera
  std::array<float, 3> translation_mm{0, 0, 0};
  std::array<float, kNumBlendshapes> blendshapes{};  // ARKit order, [0, 1]
  std::array<Point2f, kNumLandmarks> landmarks{};    // image pixels, iBUG order
  std::array<EyeGaze, 2> eyes{};  // [0] the subject's right eye (iBUG 36–41), [1] the left (42–47)
  float focal_px = 0;
  int frame_width = 0, frame_height = 0;
  StageTimes times_us;
};

// ARKit blendshape names in output order (DESIGN §3), e.g. kArkitNames[24] == "jawOpen".
extern const std::array<std::string_view, kNumBlendshapes> kArkitNames;

// Index of an ARKit name, or -1.
int arkit_index(std::string_view name);

}  // namespace facet::tracker
