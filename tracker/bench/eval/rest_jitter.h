#pragma once
// facet-eval synthetic's rest jitter (issue 32, "a still head reads still"): how much the output moves
// while the rendered head and expression do not, before and after the One-Euro smoothing as facetd
// runs it (tracker/smoothing.h ResultSmoother, its default parameters = facetd's default config).
//
// A still run is a stretch of consecutive frames of one sequence whose scripted pose and expression
// are equal (the default script has none longer than one frame: append_still adds one). Its first
// `settle` frames are skipped (the filter's memory of the motion before, and the tracker's). Over
// the tracked frames of the rest, per run, RMS around the run's mean and RMS frame to frame, pooled:
//   landmarks:   per point, % of the truth's outer-eye distance (36–45), as NME;
//   rotation:    the angle between each frame's rotation and the run's mean rotation, degrees;
//   translation: |t − mean t|, mm (the render camera's, --focal).
// Thread safety: one object per run, one thread.

#include <string>
#include <vector>

#include "eval/eval_synthetic.h"
#include "facet/tracker/smoothing.h"
#include "facet/tracker/track_result.h"

namespace facet::tracker::tools {

// Appends `frames` frames of segment "still": the script's rest (frontal, neutral), where it ends.
void append_still(std::vector<SequenceStep>& steps, int frames);

// The depth of a still head while the face moves (issue 32, "a still head reads still"; the franck
// figure of facet-eval video has no truth): runs of consecutive frames whose scripted head pose is
// the same while the expression changes (the default script's jawOpen … eyeBlink_L exercises:
// 6 × segment frames), tracked throughout. Per run, after `settle` frames, translation z as the sinks
// see it: re-expressed at the run's first focal length (z · f₀ / f, what NeutralTranslation does when
// DEM moves f), raw and after facetd's One-Euro filter (RestJitter's, which feeds it); and the truth's z. Reported: per-run range
// (max − min; median and max over the runs) and σ around each run's mean, pooled; mm.
// Thread safety: one object per run, one thread.
class StillPoseDepth {
 public:
  explicit StillPoseDepth(int settle = 8) : settle_(settle) {}
  void begin();  // a new sequence
  // Frame `r` scripted as `step`, `filtered` = r through the One-Euro filter.
  void add(const SequenceStep& step, const TrackResult& r, const TrackResult& filtered, const SyntheticFrame& truth);
  void finish() { close_run(); }
  // "still_pose_depth runs=R frames=N z_range_mm median raw=… filtered=… truth=… max raw=… filtered=…
  // truth=… z_sd_mm raw=… filtered=…"; runs=0 when no run was long enough.
  std::string summary() const;

 private:
  void close_run();

  int settle_;
  bool has_prev_ = false;
  SequenceStep prev_;
  int run_length_ = 0;
  double f0_ = 0;                    // the run's first focal length, px
  std::vector<double> run_[3];       // raw, filtered, truth z of the current run's measured frames
  std::vector<double> ranges_[3];    // per closed run
  double sq_[2] = {};                // pooled squares around the run means: raw, filtered
  long n_ = 0;
};

class RestJitter {
 public:
  explicit RestJitter(int settle = 8, const SmoothingOptions& smoothing = {});
  // A new sequence (the tracker was reset): no run continues across it, the filter forgets.
  void begin();
  // Frame `r` of the sequence, scripted as `step`, rendered as `truth`. Runs the smoother as facetd
  // does (reset when not tracking).
  void add(const SequenceStep& step, const TrackResult& r, const SyntheticFrame& truth);
  // Ends the current run (call after the last frame, before summary()).
  void finish() { close_run(), pose_depth_.finish(); }
  // "rest_jitter frames=N runs=R settle=S around_mean landmarks_pct raw=… filtered=… rotation_deg …
  // translation_mm … frame_to_frame landmarks_pct … rotation_deg … translation_mm …"; frames=0 when no
  // still run had frames past its settling.
  std::string summary() const;
  // The same frames' StillPoseDepth line (every script has its runs: no --still needed).
  std::string pose_depth_summary() const { return pose_depth_.summary(); }

 private:
  struct Sample {
    std::array<float, 4> q;
    std::array<float, 3> t;
    std::array<Point2f, kNumLandmarks> lm;
  };
  void close_run();

  int settle_;
  ResultSmoother smoother_;
  bool has_prev_step_ = false;
  SequenceStep prev_step_;
  int run_length_ = 0;                     // frames in the current still run so far
  std::vector<Sample> run_[2];             // raw, filtered: the current run's measured frames
  std::vector<double> run_eye_;            // the truth's eye distance per measured frame
  // Pooled sums of squares: [raw/filtered][landmarks, rotation, translation], around the mean and frame to frame.
  double mean_sq_[2][3] = {}, step_sq_[2][3] = {};
  long mean_n_ = 0, step_n_ = 0, landmark_n_ = 0, landmark_step_n_ = 0;
  int runs_ = 0;
  StillPoseDepth pose_depth_;
};

}  // namespace facet::tracker::tools
