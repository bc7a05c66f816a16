#pragma once
// The HDMI screen of facetd's guided calibration (issue 34, docs/per-user.md "Display"): when the
// config enables the display sink, the calibration (facetd --calibrate, and calibrate-begin over
// USB) opens that sink — created from the same options as a run's (create_sink "display", with the
// board's card and connector applied by the caller) — with its prompt overlay
// (output/display/prompt_overlay.h) and shows on it:
//  - capture: the prompt's number ("3 / 17"), its instruction, the frames accepted of it and the
//    tracker's reading of the head pose (or "no face found"); the bar: the capture's share done;
//    the avatar takes the pose and expression asked for, as the user's mirror image; the camera
//    picture with the landmarks bottom-right (the sink's pip option); the unguided capture
//    (--unguided N, no prompts): the frames watched of N and those kept so far, the bar N's share
//    watched, the tracked avatar;
//  - looking, fitting, training, checking: the step (n of 4) and its progress; a neutral avatar;
//  - the end: ok (the file written), refused or failed (why), cancelled; on a kms display it stays
//    up for kEndHoldMs before the sink closes (the console comes back).
// No display sink enabled: open() returns nullptr and nothing changes. A display that does not
// open (no font, no card): a warning naming why, nullptr, and the prompts are on stderr only.
// Threading: open() on any thread; then one thread at a time (the calibration's); it renders
// on the calling thread (a frame costs the sink's render time, docs/display.md).

#include <memory>
#include <vector>

#include "calibrate.h"
#include "facet/firmware/config.h"
#include "facet/output/display/prompt_overlay.h"
#include "facet/output/sink.h"

namespace facet::firmware {

// The overlay for a progress; `tracked` (nullable) is the capture frame's result, for the pose line.
// The target pose and expression come from the prompt's name (train::calibration_prompts).
void fill_prompt_overlay(const CalibrationProgress& p, const tracker::TrackResult* tracked,
                         output::display::PromptOverlay& out);

class CalibrationScreen {
 public:
  static constexpr int kEndHoldMs = 3000;
  static std::unique_ptr<CalibrationScreen> open(const std::vector<SinkConfig>& sinks);
  ~CalibrationScreen();

  // Sets rq.on_frame and chains rq.on_progress (the one already set runs first). The screen must
  // outlive the calibration.
  void attach(CalibrateRequest& rq);
  void show_frame(const hal::FramePtr& frame, const tracker::TrackResult& result, const CalibrationProgress& p);
  // Renders the steps after the capture and the end (capture progress is shown with the frames).
  void show_progress(const CalibrationProgress& p);
  uint64_t frames_shown() const { return shown_; }

 private:
  CalibrationScreen(std::unique_ptr<output::Sink> sink, bool kms);
  void publish(const tracker::TrackResult& r, const hal::FramePtr& frame);
  std::unique_ptr<output::Sink> sink_;
  bool kms_ = false, failed_ = false;
  output::display::PromptOverlay overlay_;
  uint64_t shown_ = 0;
};

}  // namespace facet::firmware
