#pragma once
// Head-pose conversions shared by every output protocol (DESIGN §2, §5.1). This is the ONE place
// where TrackResult's camera-frame rotation becomes the neutral-relative head pose; each protocol
// then maps HeadPose to its own axes (stated in its header).
//
// Frames (DESIGN §2):
//   camera frame  OpenCV: x right (image right), y down, z forward into the scene.
//   head frame    x toward the subject's left, y up, z out of the face (toward the camera when
//                 looking into it); right-handed.
//   TrackResult::rotation takes head-frame vectors to the camera frame. Looking straight into the
//   camera is 180° about x (kLookingIntoCamera).
//
// HeadPose::rotation is the current head orientation expressed in the NEUTRAL head frame:
// R_rel = R_ref⁻¹ · R, identity when the subject holds the neutral (recentered) pose. Its Euler
// angles, in degrees, are taken in the order yaw (about y) · pitch (about x) · roll (about z):
//   R_rel = Ry(yaw) · Rx(−pitch) · Rz(−roll)
//   yaw   + = the subject turns to their left   (the face's +z swings toward +x)
//   pitch + = chin up                           (the face's +z tilts toward +y)
//   roll  + = head tilts toward the subject's left shoulder (the top of the head moves toward +x)
// Mirror (user option) reflects the pose in the subject's sagittal plane: yaw, roll and camera-x
// translation change sign, pitch does not, and every Left/Right blendshape pair is swapped.
//
// Thread safety: PoseConverter is not thread-safe (each sink owns one); the free functions are.

#include <array>
#include <cstdint>

#include "facet/tracker/neutral_translation.h"
#include "facet/tracker/track_result.h"

namespace facet::output {

struct Quat {
  double w = 1, x = 0, y = 0, z = 0;
};
struct Vec3 {
  double x = 0, y = 0, z = 0;
};
// Row-major 3×3 rotation matrix, m[row][col].
using Mat3 = std::array<std::array<double, 3>, 3>;

Quat operator*(const Quat& a, const Quat& b);
Quat conjugate(const Quat& q);
Quat normalized(const Quat& q);  // identity for a zero quaternion
Vec3 rotate(const Quat& q, const Vec3& v);
Mat3 to_matrix(const Quat& q);
Quat from_matrix(const Mat3& m);  // w >= 0
Quat from_axis_angle(const Vec3& axis, double angle_rad);
// Rotation vector (axis × angle, |v| <= π) of q.
Vec3 to_rotation_vector(const Quat& q);

// 180° about x: head frame → camera frame when the subject looks straight into the camera.
inline constexpr Quat kLookingIntoCamera{0, 1, 0, 0};

struct EulerDeg {
  double yaw = 0, pitch = 0, roll = 0;
};
// The decomposition defined above, and its inverse.
EulerDeg to_euler_deg(const Quat& rel);
Quat from_euler_deg(const EulerDeg& e);

// The mirror of a neutral-relative rotation (reflection x → −x of the head frame).
Quat mirror_rotation(const Quat& rel);
// Index of the other side of a Left/Right ARKit pair (mouthLeft ↔ mouthRight, ...), or i itself.
int mirror_blendshape_index(int i);

struct HeadPose {
  Quat rotation;                // neutral-relative, head-frame axes (after mirror)
  EulerDeg euler;               // of `rotation`, degrees
  Quat camera_rotation;         // kLookingIntoCamera · rotation: head → camera as the protocols
                                // that want a camera-frame pose see it (equals the input pose
                                // when the neutral is exactly kLookingIntoCamera and no mirror)
  Vec3 translation_mm;          // head origin, camera frame (x negated when mirrored)
  Vec3 offset_mm;               // translation_mm minus the neutral translation, camera frame
  std::array<float, tracker::kNumBlendshapes> blendshapes{};  // Left/Right swapped when mirrored
};

class PoseConverter {
 public:
  explicit PoseConverter(bool mirror = false) : mirror_(mirror) {}

  void set_mirror(bool mirror) { mirror_ = mirror; }
  bool mirror() const { return mirror_; }

  // Makes the next tracked result the neutral pose (rotation and translation).
  void request_recenter() { recenter_pending_ = true; }
  // Makes `r` the neutral pose now.
  void recenter(const tracker::TrackResult& r);
  // Incremented (mod 256) by every recenter: the HID head tracker's reset counter.
  uint8_t recenter_count() const { return recenter_count_; }

  // Until the first recenter the neutral rotation is kLookingIntoCamera and the neutral
  // translation is that of the first tracked result converted (so offsets start near zero).
  // The neutral translation follows the tracker's focal length (tracker/neutral_translation.h):
  // when TrackResult::focal_px changes, the neutral is re-expressed at the new f, so a camera
  // re-estimate does not move offset_mm with the head still.
  // Non-tracking results convert with the same math (their pose is whatever the tracker left).
  HeadPose convert(const tracker::TrackResult& r);

 private:
  bool mirror_ = false;
  bool recenter_pending_ = false;
  uint8_t recenter_count_ = 0;
  Quat ref_rotation_ = kLookingIntoCamera;
  tracker::NeutralTranslation ref_translation_;
};

}  // namespace facet::output
