#pragma once
// The per-user mode of 3D shape regression (Cao et al. 2013; survey §3; issue 34), bench side:
// from a calibration capture (frames of one person with the generic Tracker's landmarks on them)
//  1. the user model: one identity u and the camera's f fitted jointly over all captured frames,
//     per-frame pose and expression (fit_user: DEM's joint solve and focal search, DemAdapter,
//     over every frame instead of DEM's 8), no manual correction;
//  2. the user's training set: every captured frame with its landmarks refined by that fit (the
//     3D part plus a share of D) and its re-posed, re-expressed views (the profiler's warp, as
//     facet-profile augments the training faces: the expressions are the user's own captured ones);
//  3. the user's tracking cascade: the shipped tracking cascade's training recipe on that set,
//     quantised to the fixed-point runtime (train_user_cascade).
// At run time the Tracker runs the user cascade as its tracking cascade
// (TrackerOptions::tracking_regressor_path) with u held (TrackerTuning::identity) and f known
// (TrackerOptions::camera); the detection cascade stays the generic one.
//
// Deterministic for the given seeds and thread count. Thread safety: pure functions.

#include <Eigen/Core>
#include <memory>
#include <opencv2/core.hpp>
#include <span>
#include <string>
#include <vector>

#include "facet/hal/error.h"
#include "facet/tracker/cascade.h"
#include "facet/tracker/face_detector.h"
#include "facet/tracker/face_model.h"
#include "facet/tracker/fitter.h"
#include "facet/tracker/fixed_regressor.h"
#include "facet/tracker/track_result.h"
#include "model/fits_file.h"
#include "train/pairs.h"
#include "train/profiler.h"
#include "train/trainer.h"

namespace facet::tracker::train {

// One prompt of the guided calibration capture: a head pose to hold (degrees, DESIGN §2: yaw + =
// the subject turns to their left, pitch + = chin up, roll + = toward the left shoulder) and, for
// the expression prompts (frontal), the ICT expression weights asked for.
struct CalibrationPrompt {
  std::string name;         // "front", "yaw+15", ..., "smile"
  std::string instruction;  // what the user is told
  double yaw_deg = 0, pitch_deg = 0, roll_deg = 0;
  std::vector<std::pair<std::string, double>> expression;  // ICT name, weight
  bool is_expression() const { return !expression.empty(); }
};
// The prompts, in order: front; yaw ±15°, ±30°; pitch ±15°; roll ±10°; the four diagonals
// (yaw ±20°, pitch ±10°), neutral; then mouth_stretch (jawOpen 0.9, mouthStretch 0.5), smile
// (mouthSmile 0.9), brow_raise (browInnerUp, browOuterUp 0.9), wink_left (eyeBlink_L 1).
std::vector<CalibrationPrompt> calibration_prompts();

// Whether the generic Tracker's ARKit outputs (`arkit`: kNumBlendshapes weights, 0..1, in the
// ARKit order of track_result.h) show what `prompt` asked for; a pose prompt asks for nothing
// (true). mouth_stretch: jawOpen >= 0.25; smile: the mean of mouthSmileLeft/Right >= 0.25;
// brow_raise: browInnerUp, or the mean of browOuterUpLeft/Right, >= 0.2; wink_left: eyeBlinkLeft
// >= 0.25 and at least 0.125 above eyeBlinkRight (a blink of both eyes is not a wink). The levels
// are where the generic tracker's readings of the prompts' renders separate from the neutral
// prompts' (docs/per-user.md, "The expression prompts' check"): each accepts 85-100 % of its own
// frames and 1.6-5.5 % of the neutral ones.
bool shows_expression(const CalibrationPrompt& prompt, std::span<const float> arkit);

// One accepted calibration frame: the image (BGR 8-bit) and the generic Tracker's 68 points on it.
struct CapturedFrame {
  std::string prompt;  // what the user was asked to do ("yaw+30", "smile", ...)
  cv::Mat image;
  Landmarks2d landmarks;
};

// A captured frame's landmarks from a still look: the detection cascade `detect` with `inits`
// starts, each also mirrored (as the Tracker after a detection), from the box the detector would
// give for the tracked points, averaged with the tracked points themselves with weight
// `tracked_weight` (0: the fresh look alone). A captured frame is still and one of ~60, so it can
// afford the detection's effort; the two looks' errors are partly independent.
// `from_points`: the cascade starts at the tracked points themselves (a tracking cascade, e.g. the
// user's own in a second round) instead of the mean shape in their box.
Landmarks2d capture_landmarks(const Cascade& detect, const cv::Mat& bgr, const Landmarks2d& tracked, int inits = 9,
                              double tracked_weight = 0.5, bool from_points = false);

// A face's sharpness: the mean |Laplacian| (3×3) of the luma `grey` (8-bit) over the landmarks' box;
// 0 when the box is under 8 px. A blurred frame of the same face scores less (the captures' check).
double face_sharpness(const cv::Mat& grey, const Landmarks2d& landmarks);

// The unguided capture: frames of a person who follows no prompts (a recorded clip such as
// franck's; issue 34's "calibrate on the first part of franck"), chosen from what the generic
// Tracker tracks for the coverage of head poses and expressions and for sharpness. The guided
// capture's checks otherwise: the face tracked (and not just restarted), not blurred (sharpness at
// least blur_ratio × the median of the last 31 tracked frames'). Bins: yaw × pitch
// (euler_deg_from_rotation of the TrackResult's rotation: the prompts' convention, degrees), each
// keeping its `per_pose_bin` sharpest frames; and per expression (the tracker's jawOpen, smile (the
// mean of both sides), browInnerUp, each eye's blink, mouthPucker, mouthFunnel, when ≥
// expression_min) its `per_expression` strongest. Frames kept in one bin are at least `min_gap`
// frames apart (not one moment twice). frames() takes every bin's best, then every bin's second, ...
// (the frontal bin first) up to max_frames. The names ("seen:front" for the frontal bin,
// "seen:yaw+10_pitch-8", "seen:jawOpen") are no prompt's: the user fit puts no prompt prior on them,
// nothing having been asked. Holds only the kept frames' images. Thread safety: one thread.
struct UnguidedOptions {
  double yaw_bin_deg = 8, pitch_bin_deg = 6;  // bin widths; bin 0 is centred on 0
  int per_pose_bin = 3, per_expression = 4;
  double expression_min = 0.3;
  int min_gap = 12;
  int max_frames = 60;
  double blur_ratio = 0.6;
};
inline constexpr const char* kUnguidedFront = "seen:front";

class UnguidedCapture {
 public:
  explicit UnguidedCapture(const UnguidedOptions& options = {});
  // One frame of the source: its position `index` (increasing), its luma (8-bit; copied when kept)
  // and the generic Tracker's result on it. Returns whether the frame was kept (for now: a later,
  // better one may displace it).
  bool offer(long index, const cv::Mat& grey, const TrackResult& result);
  struct Selected {
    CapturedFrame frame;    // BGR image, the tracked points
    Landmarks2d previous;   // the last tracked frame's points before it (a tracking check's start)
    long index = 0;
    double yaw = 0, pitch = 0, roll = 0;
  };
  std::vector<Selected> frames() const;
  // Counts so far: frames offered, tracked, refused as blurred; bins filled.
  long offered() const { return offered_; }
  long tracked() const { return tracked_; }
  long blurred() const { return blurred_; }
  size_t pose_bins() const { return pose_.size(); }
  size_t expression_bins() const;
  // The frames kept so far: how many frames() would return now (distinct frames over the bins, at
  // most max_frames). Cheap (no image copied).
  int kept() const;

 private:
  struct Entry {
    double score = 0;
    std::shared_ptr<const Selected> frame;
  };
  bool insert(std::vector<Entry>& bin, const Entry& e, int cap) const;
  UnguidedOptions o_;
  std::vector<std::pair<std::string, std::vector<Entry>>> pose_, expression_;
  std::vector<double> recent_sharpness_;
  Landmarks2d last_points_ = Landmarks2d::Zero();
  bool have_last_ = false;
  long offered_ = 0, tracked_ = 0, blurred_ = 0;
};

struct UserFitOptions {
  double lambda_identity = 5;  // per captured frame (DemOptions::lambda_identity)
  bool adapt_focal = true;     // false: f is the start camera's
  double min_focal_px = 200, max_focal_px = 20000;
  int focal_steps = 8;                       // golden-section steps on log f
  int contour_rounds = 1, iterations = 15;   // solver effort of each joint solve (DEM's)
  // The prompt as a prior on each frame's expression (fitter.h ExpressionPrior): a pose prompt's
  // frame toward the neutral face (weight `neutral_prior` on every weight but the eyes', which blink
  // whatever was asked), an expression prompt's toward the weights asked for (`prompt_prior` on
  // those). When either is > 0, u is solved once more jointly with the priors at DEM's f, from DEM's
  // u. Both 0: the landmarks and the L1 prior alone (DEM's own fit). The defaults: docs/per-user.md
  // (session 16's comparison on 4 faces).
  double prompt_prior = 3000, neutral_prior = 100;
};

struct UserModel {
  Eigen::VectorXd identity;      // u, the face model's K modes
  PinholeCamera camera;          // the capture's camera with the fitted (or given) f
  std::vector<FitRecord> frames; // per captured frame: its P = (R, t, e), D = observed − 3D part
  double mean_nme_3d = 0;        // % : mean over frames of the 3D part's NME against the landmarks
};

// Each frame's prior from its prompt (UserFitOptions::prompt_prior, neutral_prior; a frame of an
// unknown prompt gets none); empty when both weights are 0.
std::vector<ExpressionPrior> prompt_priors(std::span<const CapturedFrame> frames, double prompt_prior, double neutral_prior);

// Fails when no frame is given or the joint solve fails. `start`: the frames' camera (its size;
// its f is the search's start, or the result when !adapt_focal).
Result<UserModel> fit_user(const FaceModel& model, std::span<const CapturedFrame> frames, const PinholeCamera& start,
                           const UserFitOptions& options = {});

// How far apart two identities' faces are: the NME (% of b's outer-eye distance) between their
// neutral frontal landmarks at `cam`, 700 mm away. Coefficients of u are not all observable from 68
// points (notes/fit-feasibility.md); the landmark shape they make is what the tracker uses.
double identity_shape_nme(const FaceModel& model, const Eigen::VectorXd& a, const Eigen::VectorXd& b,
                          const PinholeCamera& cam);

struct UserSetOptions {
  // Share of the joint fit's D kept in a frame's training landmarks: 0 = the model's landmarks of
  // the fitted (u, R, t, e) (the tracker's noise refined away), 1 = the tracker's points as they are.
  double keep_displacement = 0.5;
  int views_per_frame = 6;     // re-posed views of each captured frame
  double yaw_deg = 25, pitch_deg = 12, roll_deg = 8;  // view offsets U(−a, a) (the result clamped to ±45°, ±25°)
  // true: a view's expression is expression_view's (profiler.h: another captured frame's with p = 1/2,
  // then the eyes closed to U(0.4, 1) with p = 0.6), as facet-profile's expression views; false: another
  // captured frame's fitted expression with p_other_expression, else the frame's own.
  bool profiler_expressions = true;
  double p_other_expression = 0.5;
  // Share of the views whose expression is instead one of the face model's own: one ICT expression
  // (with its other side with p = 0.7), eyeLook* excepted, at U(0.3, 1); the capture's prompts show
  // four expressions, the runtime sees all of them (and the captured ones beyond their capture).
  double p_model_expression = 0.5;
  // Share of the views (drawn before p_model_expression's) whose expression is a brow movement alone:
  // browInnerUp, browOuterUp or browDown (one of the three; both sides with p = 0.7) at U(0.3, 1). The
  // capture's brow raise is inner and outer together, and the model's expressions raise a brow in
  // ~4 % of the views: the user cascade's brows hardly moved on an inner raise. 0.15: browInnerUp's
  // gain 0.067 -> 0.194 (generic 0.149) on 4 faces, NME 3.23 -> 3.13 % (docs/per-user.md, session 17).
  double p_brow_expression = 0.15;
  // keep_displacement for the expression prompts' frames (< 0: keep_displacement): with the prompt
  // prior the 3D part holds what was asked where the generic landmarks under-read it.
  double keep_displacement_expression = 0.25;
  uint64_t seed = 1;
};

struct UserTrainingSet {
  std::vector<cv::Mat> images;                 // BGR, the captured frames first, then the views
  std::vector<std::vector<float>> landmarks;   // 136 floats per image, px
  int frames = 0, views = 0, skipped_frames = 0;  // skipped: the fit failed check_fit (no views)
};

// `frames` and `user.frames` in the same order.
Result<UserTrainingSet> user_training_set(const Profiler& profiler, std::span<const CapturedFrame> frames,
                                          const UserModel& user, const UserSetOptions& options = {});

// The shipped tracking cascade's recipe (tracker/models/README.md, landmarks_track.qmodel) with a
// smaller fern count: 80 % tracking pairs from the truth moved towards another image's shape by
// U[0, 1] and jittered by σ 0.06, thresholds by the best split, learning rate 0.85, points around
// the landmarks from 0.6 to 0.2 eye distances; quantised at `rank`.
struct UserTrainOptions {
  TrainOptions train;
  PairOptions pairs;
  bool mirror = true;  // also the mirrored images (a wink captured on one side serves the other)
  int rank = 32;
  UserTrainOptions();
};

struct UserTrainReport {
  size_t images = 0, pairs = 0;
  int detected = 0;
  double energy_kept = 0;  // quantisation (QuantizeReport)
};

Result<FixedModel> train_user_cascade(const UserTrainingSet& set, FaceDetector& detector, const UserTrainOptions& options,
                                      UserTrainReport* report = nullptr, const TrainProgress& progress = {});

}  // namespace facet::tracker::train
