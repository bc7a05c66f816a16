#pragma once
// RestOffset: the tracked person's rest expression n, so that the reported weights are relative
// to the person's own neutral face (TrackerOptions::relative_to_rest): w' = clamp((w − n)/(1 − n),
// 0, 1), computed from the refit's ICT weights before the ARKit mapping. A steady rest offset
// reads ≈ 0 and a full expression still 1 (its range is stretched, not cut); a weight at its bound
// 1 stays 1, and frame-to-frame noise of the refit around the rest is not removed.
//
// The refit explains a person's neutral face partly with expressions (identity the strong DEM
// prior does not absorb): at neutral truth the tracker reads browDown ≈ 0.2, mouthShrugLower
// ≈ 0.24 on synthetic renders, mouthRollLower ≈ 0.5 on the franck clip. n is, per ICT weight, a
// quantile of the refit's weight over an exponentially weighted window of tracked frames (time
// constant 1800 frames, 60 s at 30 fps):
//  - the 10 % quantile for the shapes a face spends much of its time in or that must keep every
//    bit of their range: jawOpen and mouthClose (a person who talks has the jaw open most of the
//    time; a mean or median would eat speech) and eyeBlink_L/R (blinks are a few % of frames);
//  - the 30 % quantile for the others: measured on the synthetic renders and franck
//    (docs/experiments/2026-12-14-tracker_eval.md), the refit's rest-shape weights are not a constant per weight but
//    drop to 0 whenever another expression takes over the same landmarks (a smile zeroes
//    mouthShrugLower), so most weights are 0 in more than 10 % of the frames and a 10 % quantile
//    removes almost nothing. An expression held for longer than ~1.2 time constants (72 s)
//    without a break becomes the rest.
// (Centring the refit's prior on n instead was measured and not taken: it feeds back and ratchets
// n up; docs/experiments/2026-12-14-tracker_eval.md.)
// The estimate starts from a prior of `prior_frames` frames at 0, so the first frames of a face
// pass through unchanged (n stays 0 until (1 − q)/q · prior_frames frames have been seen: 7 for
// q = 0.3, 27 for q = 0.1) and a face that starts with a smile is not stuck with it as its rest:
// n falls again once ~30 % of the window was more relaxed.
// Storage: a fixed histogram per expression (kBins bins over [0, 1]); nothing allocates, and the
// rest is a deterministic function of the weights observed since reset().
// Thread safety: one thread at a time (the tracker's).

#include <array>

#include "facet/tracker/dde_shape.h"

namespace facet::tracker {

struct RestOffsetOptions {
  double quantile = 0.3;         // the rest level of a weight: this quantile of its recent values
  double active_quantile = 0.1;  // the same for jawOpen, mouthClose, eyeBlink_L/R
  double window_frames = 1800;   // time constant of the exponential window, frames
  double prior_frames = 3;      // mass at 0 after reset(), frames (decays like the frames')
  double max_rest = 0.8;        // n ≤ this: a weight is never rescaled by more than 1/(1 − max_rest)
};

class RestOffset {
 public:
  static constexpr int kBins = 100;
  explicit RestOffset(const RestOffsetOptions& options = {});
  // Forgets the person (new face, tracker reset): back to the prior.
  void reset();
  // Adds the frame's weights (absolute, [0, 1]) to the estimate and updates the rest levels.
  void observe(const ExpressionVector& e);
  // e relative to the rest levels: clamp((e − n) / (1 − n), 0, 1).
  ExpressionVector relative(const ExpressionVector& e) const;
  // The current rest level per expression (0 after reset()).
  const ExpressionVector& rest() const { return rest_; }
  int frames() const { return frames_; }

 private:
  RestOffsetOptions opt_;
  // Histogram masses in units of `increment_`: a new frame adds increment_ (which grows by
  // 1/decay per frame) instead of every bin decaying each frame; rescaled when it grows large.
  std::array<std::array<double, kBins>, kNumIctExpressions> hist_{};
  std::array<double, kNumIctExpressions> zero_{};  // mass exactly at 0 (prior + weights at 0)
  ExpressionVector rest_ = ExpressionVector::Zero();
  double increment_ = 1, total_ = 0;
  int frames_ = 0;
  std::array<double, kNumIctExpressions> quantile_{};  // per expression
};

}  // namespace facet::tracker
