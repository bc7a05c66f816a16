#pragma once
// facetd --calibrate NAME: the per-user mode's guided calibration on the device (issue 34,
// docs/per-user.md), and the users folder's run-time side (the selected user's tracker).
//
// The calibration: the camera's frames through the generic Tracker, one prompt at a time
// (train::calibration_prompts: head poses, then expressions); a frame is accepted for the prompt
// when the face is tracked, the head pose is within the tolerance of the prompt's (per axis), the face is not
// blurred (its mean |Laplacian| at least blur_ratio × the median of the last 31 tracked frames')
// and, for an expression prompt, the tracker's outputs show it (train::shows_expression). A prompt
// not completed within prompt_frames frames is skipped. Then the user fit (train::fit_user), the
// training set and the user cascade, trained here; the check: every 5th captured frame is held out of training, and the user cascade's NME
// on them (from the previous frame's points, against their fit-refined labels) must not exceed the
// generic tracking cascade's, nor the fit residual max_fit_residual. Only then is NAME.user
// written (atomically); a cancel (the flag, set by SIGINT/SIGTERM) or a failed step writes nothing
// and leaves an existing NAME.user as it was.
// Thread safety: one calibration at a time; `cancel` may be set from any thread.

#include <atomic>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "facet/firmware/board.h"
#include "facet/firmware/config.h"
#include "facet/hal/frame.h"
#include "facet/tracker/user_tracker.h"

namespace facet::firmware {

// What the calibration is doing (the control channel's calibrate-status, facetctl calibrate).
struct CalibrationProgress {
  // "capturing", "looking" (the still look), "fitting", "training", "checking", then one of the ends
  // "ok", "refused", "cancelled", "failed" (the same word as the calibrate= line).
  std::string state = "capturing";
  std::string prompt, instruction;  // capturing: the current prompt (calibration_prompts)
  int prompt_index = 0, prompts = 0;  // capturing: 1-based
  int accepted = 0, hold = 0;         // capturing: the prompt's frames accepted, needed
                                      // (unguided: the frames kept so far, the most it keeps)
  int captured = 0;                   // frames accepted in all
  int watched = 0, watch = 0;         // the unguided capture: frames of the source watched, to
                                      // watch (--unguided N); 0 for the guided one
  double progress = 0;                // the current step's share done, 0–1 (training: the ferns)
  std::string message;                // an end's reason, or the file written
  bool finished() const { return state == "ok" || state == "refused" || state == "cancelled" || state == "failed"; }
};
nlohmann::json to_json(const CalibrationProgress& p);

struct CalibrateRequest {
  std::string name, camera_uri, users_dir;
  TrackerConfig tracker;     // the generic model (its camera's optics when known)
  int timeout_ms = 1000;     // one wait for a frame
  int prompt_frames = 150;   // frames a prompt waits before it is skipped (5 s at 30 fps)
  int pose_hold = 3, expression_hold = 5;  // accepted frames per prompt
  double pose_tol_deg = 7;        // max |Δyaw|, |Δpitch|, |Δroll| from a pose prompt's target, or
  double pose_tol_share = 0.35;   // this share of the target angle when larger (per axis)
  double expression_tol_deg = 12; // the same for the (frontal) expression prompts
  double blur_ratio = 0.6;
  int min_frames = 30;            // fewer accepted frames: the calibration is refused
  double max_fit_residual = 5;    // % of the eye distance
  int threads = 2;                // training threads
  // > 0: the unguided capture instead of the prompts (trn::UnguidedCapture): frames chosen from the
  // camera's next unguided_frames (e.g. the first part of a recorded clip), for a person who does
  // not follow prompts; the same checks, fit, training and check after it.
  int unguided_frames = 0;
  // Called on the calibration's thread at each prompt, accepted frame, step, 1 % of the training and
  // at the end (whatever the end). Empty: none (stderr and the calibrate= line only).
  std::function<void(const CalibrationProgress&)> on_progress;
  // Called on the calibration's thread for every frame of the capture the tracker ran on, once it
  // is judged (after on_progress when it was accepted): the frame, the generic tracker's result and
  // the progress. Must not throw. Empty: none. The HDMI prompt screen (calibrate_screen.h) uses it.
  std::function<void(const hal::FramePtr&, const tracker::TrackResult&, const CalibrationProgress&)> on_frame;
};

// Runs the calibration; prints progress and prompts on stderr, one key=value line on stdout
// (calibrate=ok|refused|cancelled|failed ...). The exit status: 0 written, 1 otherwise.
int run_calibration(const CalibrateRequest& request, const std::atomic<bool>& cancel);

// The users folder: `override_dir` when given, else the data partition's users/ beside the
// board's user config, else (a board without one: the host) <root>/build/users.
std::string users_dir(const BoardProfile& board, const std::string& override_dir);

// facetd --list-users / --delete-user: one line per user, then a key=value line; exit status.
int list_users_command(const std::string& dir, const std::string& selected);
int delete_user_command(const std::string& dir, const std::string& name);

// The tracker of a run: the generic one (make_tracker) when no user is selected; the user's
// (tracker::create_user_tracker) when `user` names a file that loads; a user whose file is absent
// or refused runs the generic model with a warning naming why (nothing changes for a user who
// never calibrated).
Result<std::unique_ptr<tracker::Tracker>> make_run_tracker(const TrackerConfig& config, const std::string& user,
                                                           const std::string& dir);

}  // namespace facet::firmware
