#pragma once
// Tracker: the per-frame face tracker (DESIGN §1): searching → tracking → lost state machine over
// the face detector, the DDE regressor, post-processing and DEM adaptation. One TrackResult per frame.
//
// Ownership: the caller owns the Tracker (std::unique_ptr from create()). The Tracker reads the
// frame's luma plane during track() only and keeps no reference to it.
// Thread safety: one thread at a time calls track()/reset(); distinct Trackers are independent.
// Real time: after the first frames (warm-up), track() allocates nothing.

#include <memory>
#include <string>

#include "facet/hal/error.h"
#include "facet/hal/frame.h"
#include "facet/tracker/track_result.h"

namespace facet::tracker {

struct TrackerOptions {
  std::string regressor_path;   // DDE model file; empty = the shipped tracker/models/dde.model
  // The tracking cascade, run from the previous frame's face: trained on starts near the truth
  // (moved towards other faces' shapes), it follows the face where the detection cascade, trained
  // on box starts, walks off a face it has found (docs/regressor.md). Empty = the shipped
  // tracker/models/dde_track.qmodel when fixed_point, none otherwise; "none" = the detection
  // cascade does both.
  std::string tracking_regressor_path;
  std::string face_model_path;  // face.fmodel; empty = the shipped tracker/models/face.fmodel
  bool fixed_point = true;      // the firmware runtime (fixed-point); false = float reference
  int detect_every = 0;         // frames between detector cross-checks while tracking (0 = never)
  // DEM re-estimation (tens of ms, the first one with the focal search hundreds) on a worker
  // thread, adopted at the first frame after it finishes: no tracked frame waits for it.
  // false = in line, so results are a deterministic function of the frames (tests, evaluation).
  bool dem_async = true;
  // Test-time mirroring (regressor.h run_mirror_averaged) in tracked frames too, not only in the
  // frame after a detection: twice the regression cost per frame, for steadier and closer
  // landmarks (franck clip and frame times in docs/fixed_point.md). false = one run per frame.
  bool mirror_tracking = true;
  // Tracked frames run the cascade's stages [track_first_stage, T) from the previous frame's face:
  // the early stages correct detector-box errors and move a nearly right start off (measured in
  // docs/fixed_point.md). Clamped to the model's stage count; 0 = every stage.
  int track_first_stage = 0;
  // Weights relative to the person's own rest face (rest_offset.h): per ICT weight, a low quantile
  // of its values over the last ~60 s of tracked frames (10 % for jawOpen, mouthClose and the
  // blinks, 30 % for the others) is the rest level n and the output is clamp((w − n)/(1 − n), 0, 1),
  // so the rest face reads less and a full expression still 1. Landmarks and pose are unchanged.
  // Forgotten with the face (reset(), a re-detection that restarts the identity). false = the
  // refit's weights as they are.
  bool relative_to_rest = true;
  // The brows' expression prior scaled by how little they move the landmarks (refit.h
  // RefitOptions::motion_prior_floor / _yaw_deg): at least this share of the prior, back to the
  // full prior as |yaw| reaches brow_prior_yaw_deg (0 = at every yaw). 1 = the same prior as every
  // shape.
  double brow_prior_floor = 1;
  double brow_prior_yaw_deg = 0;
  // Weight of the jaw landmarks in the refit of pose and expression (refit.h
  // RefitOptions::jaw_weight); the other landmarks weigh 1. The regressed jaw follows the inner
  // points in head turns, and at weight 1 the refit turned the head back and explained the rest
  // with expressions (docs/tracker_eval.md, session 9): 0.5 halves that; lower weights cost blinks.
  double refit_jaw_weight = 0.5;
  // The same for the eye landmarks (RefitOptions::eye_weight): at 2 the blinks of the synthetic
  // set read 0.32 / 0.49 instead of 0.19 / 0.34 and the pose is closer; at 3 franck's left eye
  // read eyeWide at rest (docs/tracker_eval.md, session 9).
  double refit_eye_weight = 2;
  // The expression prior grows with the head's turn, to 1 + this times itself beyond 25° of yaw
  // (from 10°; refit.h RefitOptions::turn_prior_gain): the refit reads the less reliable landmarks
  // of a turned face as a frown. At 3 the synthetic set's frown in turns goes (0.50 → 0.05), but
  // on franck the outputs rise a little (eyeWideLeft 0.030 → 0.044; docs/tracker_eval.md,
  // session 10), so it is off by default. 0 = the same prior at any pose.
  double refit_turn_prior = 0;
};

class Tracker {
 public:
  virtual ~Tracker() = default;
  static Result<std::unique_ptr<Tracker>> create(const TrackerOptions& options);

  // Tracks one frame; fills every TrackResult field (DESIGN §2). Errors only for unusable input
  // (empty or zero-size luma plane); a frame without a face is a result in state searching/lost.
  virtual Result<TrackResult> track(const hal::Frame& frame) = 0;
  // Forgets the face (back to searching), e.g. after a camera reopen.
  virtual void reset() = 0;
};

}  // namespace facet::tracker
