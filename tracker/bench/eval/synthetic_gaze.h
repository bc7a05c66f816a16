#pragma once
// facet-eval synthetic --gaze (issue 33): eyes that look somewhere, with exact truth, and the
// scoring of the Tracker's gaze and per-eye blinks against it.
//
// How the eyes are drawn: the eye opening of the rendered frame (the polygon of the truth's six
// eye landmarks, the photo's own eye carried by the warp) is repainted with an eyeball of radius
// kEyeballRadiusMm around the face model's eyeball centre (gaze.h EyeballModel, placed with the
// fit's identity, the frame's expression and pose, and shifted by the eye corners' D as the
// runtime does): sclera, an iris of kIrisHalfAngleDeg around the gaze axis with a darker limbus,
// a pupil; colours from the opening's own pixels (sclera = its bright part), 3 × 3 supersampled,
// blended by the polygon's coverage. A blink narrows the polygon and so hides the iris.
// The script (gaze_sequence): gaze sweeps up to ±25° across and ±15° up/down with the head still,
// the same with the head turning ±20° of yaw, then blinks of both eyes, of the left alone and of
// the right alone, each while looking off-centre (the hold is measured there).
//
// Thread safety: pure functions.

#include <array>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "eval/eval_synthetic.h"
#include "facet/tracker/gaze.h"

namespace facet::tracker::tools {

inline constexpr double kEyeballRadiusMm = 12.2, kIrisHalfAngleDeg = 29, kPupilHalfAngleDeg = 10;

// The gaze script: frames = segment_frames × 10 (see the file comment).
std::vector<SequenceStep> gaze_sequence(const SequenceOptions& o);

// Repaints both eye openings of `image` (BGR) looking at (yaw, pitch) degrees (head frame, gaze.h
// convention). `landmarks`: the frame's truth; `truth`: its pose, expression and D.
void paint_eyes(cv::Mat& image, const FaceModel& model, const EyeballModel& eyeball, const FitRecord& fit,
                const DdeShape& truth, const Landmarks2d& landmarks, double yaw_deg, double pitch_deg);

// The unit gaze vector (head frame) of yaw, pitch degrees.
Eigen::Vector3d gaze_vector(double yaw_deg, double pitch_deg);

// One frame's gaze against its truth, per eye (0 right, 1 left).
struct GazeEval {
  bool scored = false;  // tracked, and the truth's eyes open (both eyeBlink < 0.3)
  double truth_yaw = 0, truth_pitch = 0;
  std::array<double, 2> yaw{}, pitch{}, err_deg{};
  std::array<bool, 2> seen{};
};
GazeEval evaluate_gaze(const SequenceStep& step, const TrackResult& r);

// The "gaze" lines and the summary line's gaze fields (median and 90th percentile of the angular
// error over the scored frames of both eyes; yaw and pitch gain of tracked against truth).
void print_gaze(const std::vector<SequenceStep>& steps, const std::vector<GazeEval>& all,
                const std::vector<std::string>& segments);

}  // namespace facet::tracker::tools
