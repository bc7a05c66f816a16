#pragma once
// Gaze (issue 33): the pupil centre of each eye, found in the eye opening the tracked landmarks
// give, turned into an eye rotation through the face model's eyeball and the head pose, then into
// ARKit's eyeLook* weights.
//
// Pupil: a means-of-gradients centre (Timm & Barth 2011) on a 32 × 16 grid resampled along the eye
// line (outer to inner corner, −10 % … 110 % of the corner distance L; ±30 % of L across), the
// candidates inside the polygon of the eye's six landmarks, each weighted by its darkness. Float;
// about 2 × 10⁵ multiply-adds per eye (docs/eyes.md has the measured cost).
// Eye rotation: the eyeball centre is the model's (the centroid of its eyeball vertices) relative
// to the midpoint of the eye corners, placed with the frame's identity, expression and pose; the
// pupil is the point at kPupilRadiusMm from it on the camera ray through the pupil pixel (shifted
// by the corners' displacement D, so the eyeball sits on the tracked eye, not on the model's).
//
// Eyes: index 0 = the subject's right eye (iBUG 36–41), 1 = the left (42–47), as ARKit's
// ...Right / ...Left. Angles in degrees in the head frame (DESIGN §2): yaw + = toward the subject's
// left (+x), pitch + = up (+y); 0, 0 = along the head's +z (straight out of the face).
//
// Thread safety: a GazeEstimator belongs to one tracker thread; after construction it allocates
// nothing.

#include <Eigen/Core>
#include <array>
#include <limits>

#include "facet/hal/frame.h"
#include "facet/tracker/dde_shape.h"
#include "facet/tracker/face_model.h"
#include "facet/tracker/track_result.h"

namespace facet::tracker {

// Distance from the eyeball centre to the pupil's apparent centre (the iris plane; ICT's eyeball
// shell has radius 12.2 mm at the cornea's apex, its iris spans ≈ 29° around the gaze axis).
inline constexpr double kPupilRadiusMm = 10.5;
// The pupil locator reads vertical gaze short: the lids hide the iris's top and bottom, which
// pulls the found centre toward the middle of the opening (raw pitch gain 0.64–0.70 against 1.06–1.08
// for yaw on `facet-eval synthetic --gaze`). The measured pitch is multiplied by this. Swept on that
// script (docs/eyes.md): 1.3 gave the lowest median error; 1.5 brings the gain to ≈ 0.94 but
// amplifies the noise more. The synthetic lids do not follow the gaze as real ones do, so this is
// a calibration on rendered eyes.
inline constexpr double kPitchGain = 1.3;
// eyeLook weight 1 = this many degrees of eye rotation (the angles the iFacialMocap and OpenSeeFace
// sinks turn the weights back into: 30° across, 25° up/down).
inline constexpr double kEyeLookFullYawDeg = 30, kEyeLookFullPitchDeg = 25;

// The eyeball centres in the head frame (mm) for identity u and expression e: the model's centre
// offset from the eye-corner midpoint, added to the corners of (u, e). [0] right eye, [1] left.
struct EyeballModel {
  explicit EyeballModel(const FaceModel& model);
  std::array<Eigen::Vector3d, 2> centres(const FaceModel& model, const Eigen::VectorXd& u,
                                         const ExpressionVector& e) const;
  std::array<Eigen::Vector3d, 2> offset;  // eyeball centre − corner midpoint, mean face, mm
};

// The eye corners (outer, inner in image order: 36, 39 and 42, 45) of eye `eye`.
inline constexpr int kEyeFirstLandmark[2] = {36, 42};

struct PupilFix {
  bool found = false;
  Eigen::Vector2d px = Eigen::Vector2d::Zero();  // image pixels
  double aperture = 0;  // mean lid gap / corner distance of the six landmarks
};

// Scratch of locate_pupil (the grid, its gradients); sized once.
struct PupilWorkspace {
  static constexpr int kW = 32, kH = 16;
  std::array<float, kW * kH> grey{}, smooth{}, gx{}, gy{};
  std::array<uint8_t, kW * kH> inside{};
};

// The pupil of eye `eye` (0 right, 1 left) from the 68 tracked points `s`. found = false when
// the eye opening is too narrow (aperture < kMinAperture: closed or nearly) or off the image.
PupilFix locate_pupil(const hal::LumaView& img, const Landmarks2d& s, int eye, PupilWorkspace& ws);
inline constexpr double kMinAperture = 0.12;

// The eye's opening read from the image (issue 33 item 3: the cascade closes the tracked lid points
// by only part of a blink, and in a wink it closes both eyes alike). A band of kLidCols × kLidRows
// samples, columns from 15 % to 85 % of the corner line, rows from kLidAcrossMm[0] to [1] across it
// (mm at the eye's depth, + = image-down for a level eye), independent of the tracked lid points:
//  - vertical_edges: Σ gx² / Σ (gx² + gy²) of the band's gradients along / across the eye line. An
//    open eye's iris and pupil make edges across the eye line (≈ 0.25–0.45); a closed eye is the
//    lash line and the lid, edges along it (≈ 0.1–0.2).
//  - mm: per column, the run of samples darker than halfway between the column's darkest sample and
//    the band's median (skin) that holds the darkest one; the longest run, mm (lashes + iris + pupil
//    when open, the lash line when closed).
// Both depend on the person (skin, iris, lashes): BlinkEstimator reads them relative to their own
// running median.
struct LidGap {
  bool valid = false;  // false: the band is off the image, the eye too small, or flat (RMS gradient < 1 grey level)
  double mm = 0;
  double vertical_edges = 0;
};
inline constexpr int kLidCols = 24, kLidRows = 14;
inline constexpr double kLidAcrossMm[2] = {-6.0, 5.0};
inline constexpr float kLidMinContrast = 12;  // grey levels (skin − darkest) below which a column has no run
// `px_per_mm`: the image scale at the eye (focal / the eyeball centre's depth).
LidGap measure_lid_gap(const hal::LumaView& img, const Landmarks2d& s, int eye, double px_per_mm);

// Per-eye blink weights from the lid measures: openness o = kEdgesWeight · vertical_edges / its
// median + (1 − kEdgesWeight) · mm / its median, medians over the eye's last kRestFrames valid
// frames (the person's open eye: eyes are open most of the time); eyeBlink = clamp((kOpen − o) /
// (kOpen − kClosed), 0, 1). kOpen, kClosed, kEdgesWeight: measured on the synthetic blink/wink
// scripts (docs/eyes.md). Allocates nothing.
class BlinkEstimator {
 public:
  static constexpr int kRestFrames = 300;
  static constexpr double kOpen = 0.8, kClosed = 0.5;
  // o's weight on vertical_edges (the rest on mm): re-derived in session 16 on main's tracking, where
  // the dark run of one eye read only 0.73 of its open median at a full blink (docs/eyes.md).
  static constexpr double kEdgesWeight = 0.7;
  void reset() { n_ = {0, 0}, next_ = {0, 0}; }
  // The weight of eye `eye` (0 right, 1 left) for this frame's measure; NaN when !gap.valid
  // (nothing is learnt from it).
  double update(int eye, const LidGap& gap);

 private:
  std::array<std::array<float, kRestFrames>, 2> edges_{}, mm_{};
  std::array<int, 2> n_{0, 0}, next_{0, 0};
};

// Eye rotation from a pupil pixel: yaw, pitch (degrees, the file comment's convention).
// `centre_head`: the eyeball centre (head frame, mm); `shift_px`: added to the eyeball's projection
// (the corners' D). Returns false when the ray misses the pupil sphere (the angle is then that of
// the sphere's silhouette point nearest the ray).
bool eye_rotation_deg(const Eigen::Vector2d& pupil_px, const Eigen::Vector3d& centre_head, const Eigen::Vector2d& shift_px,
                      const DdeShape& shape, const PinholeCamera& camera, double* yaw_deg, double* pitch_deg);

// The eight eyeLook* weights (ARKit order, written into `arkit`) of the two eyes' rotations.
void write_eye_look(const std::array<EyeGaze, 2>& eyes, std::array<float, kNumBlendshapes>& arkit);

// Per frame: both pupils, the rotations, the blink hold. While an eye is closed (its pupil not
// found, or the refit's eyeBlink above kBlinkHold) it keeps its last rotation; both eyes' rotations
// are averaged (they move together; one estimate per eye is noisier by √2) over the eyes seen.
class GazeEstimator {
 public:
  // `relative_to_rest`: the output is the rotation relative to the person's rest gaze, the running
  // mean of the measured rotation over the last ≈ kRestFrames frames with the eyes seen, shrunk
  // toward 0 over the first frames (kRestPriorFrames) (a person
  // mostly looks at their screen, near the camera; the eyeball's place in the model is not theirs:
  // on franck the raw gaze sat at 17° up). false = the measured rotation.
  explicit GazeEstimator(const FaceModel& model, bool relative_to_rest = false)
      : model_(&model), eyeball_(model), relative_(relative_to_rest) {}
  void reset() { have_ = false, rest_n_ = rest_seen_ = 0, rest_yaw_ = rest_pitch_ = 0, blinks_.reset(), blink_ = {kNoBlink, kNoBlink}; }
  static constexpr int kRestFrames = 300;
  // The rest starts from a prior of this many frames at 0 (the measured rotation is the rest), as
  // RestOffset's prior_frames: rest = n · mean / (n + kRestPriorFrames), n = frames with the eyes
  // seen since reset(). Without it the first frame was the whole rest and the next second's glances
  // moved it (synthetic gaze script, head still: 90th percentile 16.8°). The cost: a person whose
  // measured rotation is biased reads the bias at first (franck, 22° up: 18° on the first frame,
  // 3° by the 10th; docs/eyes.md).
  static constexpr double kRestPriorFrames = 3;
  // `s`: the tracked 68 points; `shape`, `identity`, `camera`: the frame's refit and DEM state.
  std::array<EyeGaze, 2> update(const hal::LumaView& img, const Landmarks2d& s, const DdeShape& shape,
                                const Eigen::VectorXd& identity, const PinholeCamera& camera);
  static constexpr double kBlinkHold = 0.5;
  // The frame's eyeBlink per eye from the image (BlinkEstimator), [0] right, [1] left; NaN where
  // the eye could not be measured. An eye whose image blink is above kBlinkHold is held too.
  const std::array<double, 2>& blinks() const { return blink_; }
  // eyeBlinkRight / eyeBlinkLeft in `arkit` (the refit's weights) become max(the refit's, blinks())
  // where blinks() has a value: the image reads the blinks and winks the cascade misses, the refit
  // the narrow eyes whose open band looks like a closed one (docs/eyes.md).
  void write_blinks(std::array<float, kNumBlendshapes>& arkit) const;
  static constexpr double kNoBlink = std::numeric_limits<double>::quiet_NaN();
  // Weight of the new frame in the exponential smoothing of the angles: kSmoothing for a change of
  // 0, rising linearly to 1 (no smoothing) at a change of kSaccadeDeg.
  static constexpr double kSmoothing = 0.5, kSaccadeDeg = 8;

 private:
  const FaceModel* model_;
  EyeballModel eyeball_;
  PupilWorkspace ws_;
  BlinkEstimator blinks_;
  std::array<double, 2> blink_{kNoBlink, kNoBlink};
  bool relative_ = false, have_ = false;
  double yaw_ = 0, pitch_ = 0;
  int rest_n_ = 0, rest_seen_ = 0;
  double rest_yaw_ = 0, rest_pitch_ = 0;
};

}  // namespace facet::tracker
