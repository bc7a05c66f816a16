#pragma once
// facet-eval synthetic --script robustness: what the landmark benchmarks cannot show — occluders,
// lighting changes and fast head motion — on the synthetic renders, whose truth stays exact.
//
// A face's sequence: the re-posed photo (eval_synthetic.h) holding a neutral face with a gentle
// sway (yaw ±3°, 50-frame period), interrupted by events, each with 10 clear frames before and 15
// after:
//   hand over the mouth and chin (6, 15, 30 frames), over one eye (6, 15), over the image-left half
//   of the face (6, 15); an object (a rectangle of another photo's background) over the mouth (15);
//   a shadow band sweeping across (20); the brightness stepped to ×0.45 and to ×1.7 (15 each); a
//   fast yaw to 25° and back, a fast roll to 20° and back (12 each: 3 frames out, 6 held, 3 back);
//   a lean toward the camera (the frame zoomed ×1.2 about the face over 8 frames, held 8, back over
//   8: the depth z / 1.2, 17 % nearer, weak perspective); the face gone (the frame shows only another
//   photo's background) for 15 frames, last.
// A hand is a palm ellipse and four finger capsules in the face's skin tone, textured with the
// luma of a non-face region (a top corner) of another photo of the folder, its edge blurred;
// occluders slide in over their first 3 frames and out over their last 3.
//
// Per event: NME before (mean of the 8 frames before it), during (over the points the occluder
// leaves visible, and over those it covers), after (the 15 frames after it), the frames until recovery (the first frame after
// the event whose NME ≤ 1.2 × the face's clean level — the mean of the 8 frames before its first
// event, so that an earlier event's lasting damage is not forgiven; −1 when none of the 15),
// displaced (mean of the last 5 after-frames > 1.2 × the clean level), the mean confidence before / during / after, and whether the
// tracker left `tracking` during the event (it should for "gone", and re-acquire after); for the lean,
// the depth error: the mean over its frames of |(z/z_truth) / (z/z_truth)_before − 1|, %, the tracked
// z taken at the before-frames' focal length (a DEM change of f is not a depth error).
//
// Thread safety: none needed (one run per process).

#include <array>
#include <cmath>
#include <string>
#include <vector>

#include "eval/eval_synthetic.h"

namespace facet::tracker::tools {

// Clear frames before each event and after it; the frames the "before" level is taken over.
inline constexpr int kEventLead = 10, kEventTail = 15, kEventBefore = 8;

enum class EventKind { kHand, kObject, kShadow, kBrightness, kFastYaw, kFastRoll, kGone, kLean };

struct ScriptEvent {
  EventKind kind = EventKind::kHand;
  std::string region;  // hands and objects: "mouth", "eye", "half"; else ""
  double factor = 1;   // kBrightness: the luma gain; kLean: the zoom at its nearest
  int start = 0, frames = 0;  // first frame index and length
  std::string name() const;   // e.g. "hand_mouth_15", "brightness_0.45_15"
};

struct RobustnessScript {
  std::vector<SequenceStep> steps;
  std::vector<ScriptEvent> events;
};

// The script described above (the head poses of the fast-motion events are in the steps).
RobustnessScript robustness_script();

// Draws the events active at frame `i` into `frame` (BGR) and marks the landmarks an occluder
// covers (`visible[k]` false). `texture`: a BGR patch of real non-face image content.
void apply_events(const RobustnessScript& script, size_t i, const cv::Mat& texture, SyntheticFrame& frame,
                  std::array<bool, kNumLandmarks>& visible);

// The per-event figures of one face's tracked sequence.
struct EventResult {
  std::string name;
  double nme_clean = 0;  // the face's level before its first event
  double nme_before = 0, nme_during_visible = 0, nme_after = 0, nme_end = 0;
  double nme_during_hidden = 0;  // over the covered points (NaN when none): do they follow the occluder?
  int recovery_frames = -1;  // -1: not within the after window
  bool displaced = false, left_tracking = false;
  double conf_before = 0, conf_during = 0, conf_after = 0;
  double depth_err_pct = std::nan("");  // kLean only (see the file comment)
};
std::vector<EventResult> score_events(const RobustnessScript& script, const std::vector<FrameEval>& evals,
                                      const std::vector<std::array<bool, kNumLandmarks>>& visible);

struct RobustnessRun {
  const std::vector<Candidate>& faces;
  const train::FaceSet& set;
  const train::Profiler& profiler;
  RenderMode mode;
  Tracker& tracker;
  FrameOutputs& out;
};
// Tracks every face through the script; prints "event" lines per face and event, "event_type"
// lines pooled over faces, the confidence AUC and a summary line. Returns the exit code.
int run_robustness(const RobustnessRun& run);

}  // namespace facet::tracker::tools
