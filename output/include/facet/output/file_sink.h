#pragma once
// File sink "file": JSON Lines of every TrackResult and an overlay video.
//
// JSON Lines: one object per published result, one line each, written with one write() (never
// buffered), so a crash leaves only whole lines; a short write (a full disk) is cut back to the
// last whole line and is an error. The file is fdatasync'ed at close. Fields:
//   seq            integer   TrackResult::seq
//   capture_ns     integer   CLOCK_MONOTONIC capture time
//   done_ns        integer   CLOCK_MONOTONIC time tracking finished
//   state          string    "searching" | "tracking" | "lost"
//   faces_seen     integer
//   confidence     number    0–1
//   rotation       [w, x, y, z]   head → camera unit quaternion, as the tracker gave it (DESIGN §2:
//                                 camera x right, y down, z forward; head x = the subject's left,
//                                 y up, z out of the face); null when state is not "tracking"
//   translation_mm [x, y, z]      head origin (outer eye-corner midpoint) in the camera frame,
//                                 millimetres; null when not tracking
//   pose           {"yaw", "pitch", "roll"}  degrees, relative to looking straight into the camera
//                  (no recentering; facet/output/pose.h: yaw + = the subject turns to their left,
//                  pitch + = chin up, roll + = head tilts toward the left shoulder); derived, not
//                  read back; null when not tracking
//   A result that is not tracking has no pose: the three fields are null, never a made-up angle.
//   blendshapes    {name: weight}  the 52 ARKit names of DESIGN §3, in that order
//   landmarks      [[x, y] × 68]   image pixels, iBUG order
//   focal_px       number
//   frame_width, frame_height  integers
//   times_us       {"detect", "sample", "regress", "post_process", "dem"}  microseconds
// Numbers are written with round-trip precision (a float read back is bit-identical).
//
// Overlay video (facet/output/video_writer.h: fragmented MP4 for .mp4/.m4v/.mov, Matroska for
// .mkv, MJPEG AVI for .avi; a killed run leaves a playable .mp4 or .mkv): the frame
// (its native BGR buffer when the camera gives BGR, YUYV and NV12 converted to colour, else the
// luma plane), the 68 landmarks, the head axes projected from the head origin (x red = the
// subject's left, y green = up, z blue = out of the face, 50 mm long; pinhole with focal_px and
// the image centre), the state and the top blendshapes as labelled bars. Results without a frame
// add no video frame. The size is fixed by the first frame; later frames are resized to it. After
// a video write error the video stops (one error, not one per frame) and the JSON Lines go on.
// Every write or close error counts in counters().errors (facetd then exits non-zero).
//
// Restarts: open() keeps the previous run's output. A non-empty regular file at either path is
// renamed name.1.ext (the one before that name.2.ext, ...; beyond keep_runs the oldest is
// removed), so a run never truncates another's results. FIFOs and devices are written in place.
//
// Options ("sinks.file"):
//   jsonl  string  "out/results.jsonl"   "" = no JSON Lines
//   video  string  "out/overlay.mp4"     "" = no video
//   fps    number  1–240   the camera's  the video's nominal frame rate (30 when the camera
//                          frame rate      does not say)
//   top_blendshapes  int 0–52  3         how many of the largest weights the overlay lists
//   keep_runs  int 0–100  5              previous runs kept per file (0: the previous is removed)
// Parent folders are created by open(). Thread safety: single-threaded like every sink.

#include <nlohmann/json_fwd.hpp>

#include "facet/hal/error.h"
#include "facet/tracker/track_result.h"

namespace facet::output {

// The JSON object of one result (the fields above).
nlohmann::json result_to_json(const tracker::TrackResult& r);
// Reads back every field above except "pose"; EINVAL naming the field when one is missing or
// has the wrong type.
Result<tracker::TrackResult> result_from_json(const nlohmann::json& j);

}  // namespace facet::output
