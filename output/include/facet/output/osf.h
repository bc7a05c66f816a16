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
// iBUG 0–47; 66, 67 = right, left pupil: TrackResult::eyes' pupil where the tracker saw it, else
// the mean of its eye's six landmarks. (DESIGN §5.1 says "iBUG without 60 and 64"; the reference disagrees
// — see kOsfToIbug.)
// The 3D points (70): OpenSeeFace's tracker.py (Tracker.estimate_depth, FaceInfo.normalize_pts3d)
// sends its landmarks back-projected INTO ITS MODEL FRAME ("rotation and translation compensated",
// OpenSee.cs): x toward the subject's right, y up, z out of the face, model units, then xy moved so
// the nose tip (30) is at 0, the nose line turned vertical, x and y scaled so the eye corners /
// jaw width (0–16, 36–39, 42–45) and the nose steps (27→30) match its base model; facetracker.py
// packs each as (x, −y, −z). 68, 69 = right, left eyeball centre: the eye-corner midpoint moved
// 0.385 × the corner distance behind (model −z); 66, 67 = the pupils. OpenSee.cs reads each as
// Unity (x, −y, z) (readVector3) and its gaze as LookRotation(pupil − eyeball centre, x negated).
// facet sends the SAME frame from its face model (facet/tracker/face_model.h): the 68 model
// landmarks for the result's expression (the model's mean identity; the ICT weights recovered from
// the ARKit ones by inverting DESIGN §3's table: an ARKit weight that is the mean of two ICT
// shapes sets both), in the head frame, x negated (the model's +x is the subject's left), origin
// moved to the nose tip, and scaled per axis as normalize_pts3d does, with the scales taken once
// from the neutral model (x: 0–16, 36–39, 42–45; y: 27→30; z: the mean of the two), so the face
// keeps its real depth (the nose tip in front of the eyes and the jaw behind them) and its shape
// follows the expression. The pupils sit on the eyeball's surface straight ahead of its centre,
// turned by the eye rotation of the eyeLook* shapes (the iFacialMocap formula: 25° × (down − up),
// 30° × (toward the subject's left − right)), which the tracker sets from the pupils (gaze.h,
// docs/eyes.md). Without a face model (open() could not load
// it) the sink does not start.
// Mirror applies to the pose and the blendshape-derived fields (the 3D points' expression among
// them); the 2D points stay as seen.
// *unverified*: how a given receiver (VSeeFace) weights the 3D points and features.
//
// Options ("sinks.osf"):
//   host     IPv4 string  "127.0.0.1"
//   port     int 1–65535  11573
//   rate_hz  number 0–1000  0 (= every result)
//   mirror   bool  false
//   face_id  int 0–1000000  0
//   face_model string  ""  the .fmodel for the 3D points ("" = the shipped one,
//            tracker::default_face_model_path())
// Thread safety: the encoder is a pure function; the sink is single-threaded.

#include <array>
#include <cstdint>
#include <string>

#include "facet/output/pose.h"
#include "facet/tracker/face_model.h"
#include "facet/tracker/track_result.h"

namespace facet::output::osf {

inline constexpr int kDefaultPort = 11573;
inline constexpr size_t kRecordSize = 1785;
inline constexpr int kPupilRight = -1, kPupilLeft = -2;
// OSF point index → iBUG index (or kPupilRight / kPupilLeft).
extern const std::array<int, 68> kOsfToIbug;

using Record = std::array<uint8_t, kRecordSize>;
// 68 landmarks of the face model, facet head frame, millimetres.
using ModelLandmarks = std::array<Vec3, tracker::kNumLandmarks>;
// 70 points in OSF's sent convention (see above), OSF point order.
using Points3D = std::array<Vec3, 70>;

// OSF's base-model spans that normalize_pts3d scales to (tracker.py's face_3d).
inline constexpr double kBaseWidths[3] = {0.9103539385344, 0.184675472167312, 0.184675472167312};
inline constexpr double kBaseNoseSteps[3] = {0.098503901377988, 0.090984684444668, 0.103844017393155};

// Millimetres per OSF unit along x, y, z, from the neutral model landmarks.
Vec3 mm_per_unit(const ModelLandmarks& neutral_mm);
// The 70 points from the model landmarks of this result, the scales above and the eyeLook* shapes
// of `blendshapes` (ARKit order).
Points3D points_3d(const ModelLandmarks& lm_mm, const Vec3& mm_per_unit,
                   const std::array<float, tracker::kNumBlendshapes>& blendshapes);

// The face model's landmarks for a set of ARKit weights: the model's mean identity; each ICT
// expression weight is the ARKit weight it feeds. Immutable after load (const calls thread-safe).
class FaceShape {
 public:
  // `path` "" = the shipped face model. Errors name the file.
  static Result<FaceShape> load(const std::string& path);
  ModelLandmarks landmarks(const std::array<float, tracker::kNumBlendshapes>& arkit) const;
  const Vec3& mm_per_unit() const { return scale_; }
  Points3D points(const std::array<float, tracker::kNumBlendshapes>& arkit) const {
    return points_3d(landmarks(arkit), scale_, arkit);
  }

 private:
  explicit FaceShape(tracker::FaceModel m) : model_(std::move(m)) {}
  tracker::FaceModel model_;
  Vec3 scale_;
};

Record encode(const tracker::TrackResult& r, const HeadPose& pose, double unix_time, int face_id,
              const Points3D& points);

}  // namespace facet::output::osf
