#pragma once
// Tracker: the per-frame face tracker (DESIGN §1): searching → tracking → lost state machine over
// the face detector, the landmark cascades, the DDE post-processing (refit of pose and expression)
// and DEM adaptation. One TrackResult per frame.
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

// A camera whose optics are known (the board profile's camera, a configured webcam): its horizontal
// field of view, and the sensor's aspect ratio when the delivered frame may be a crop of it.
// Model: the frame is the sensor's image scaled to cover the frame and centre-cropped (what
// libcamera's ISP and most webcams do for a mode of another aspect), so the field of view spans
// max(w, h · sensor_aspect) pixels. focal = that span / 2 / tan(hfov / 2), square pixels.
struct CameraIntrinsics {
  double hfov_deg = 0;       // across the sensor's full width, (0, 180); 0 = unknown
  double sensor_aspect = 0;  // sensor width / height; 0 = the frame's own (hfov spans the frame's width)
  bool known() const { return hfov_deg > 0; }
  // The focal length in pixels for a w × h frame; 0 when unknown or w, h <= 0.
  double focal_px(int width, int height) const;
};

// What the device may set (facetd's `tracker` config section, docs/config.md). Model paths are
// files; empty = the shipped model in shipped_models_dir().
struct TrackerOptions {
  // Detection cascade, run in a detection's frame: a fixed-point file (.qmodel) when fixed_point,
  // a float one (.model) otherwise. Default: landmarks_detect.qmodel / landmarks_reference.model.
  std::string regressor_path;
  // Tracking cascade, run from the previous frame's face. Default: landmarks_track.qmodel when
  // fixed_point, none otherwise; "none" = the detection cascade tracks too.
  std::string tracking_regressor_path;
  std::string face_model_path;  // the face model (.fmodel); default face.fmodel
  bool fixed_point = true;      // true: the firmware's fixed-point cascades; false: the float reference
  int detect_every = 0;         // frames between detector cross-checks while tracking, >= 0; 0 = never
  // DEM re-estimation on a worker thread, adopted by the first frame after it finishes (no frame
  // waits for it); false = in line, so results are a function of the frames alone (tests, bench).
  bool dem_async = true;
  bool mirror_tracking = true;  // tracked frames also run on the mirror image and average (2x cost)
  // Weights relative to the person's rest face (rest_offset.h): a low quantile of each weight
  // over the last minute of tracked frames reads as 0; false = the refit's weights as they are.
  bool relative_to_rest = true;
  // The camera, when known: f comes from it at each frame's size and DEM does not re-estimate f.
  // Unknown (the default, e.g. the host's webcam): DEM estimates f from the tracked faces.
  CameraIntrinsics camera;
};

// The folder of the shipped models: $FACET_MODEL_DIR when set, else <share>/models (hal/data.h
// share_dir(): the install prefix's share/facet, or the build tree's mirror of it).
std::string shipped_models_dir();

// The model files `options` names, defaults filled in from shipped_models_dir(): what Tracker::create
// loads. `tracking` is empty when no tracking cascade runs.
struct TrackerModelPaths {
  std::string detect, tracking, face_model;
};
TrackerModelPaths tracker_model_paths(const TrackerOptions& options);


class Tracker {
 public:
  virtual ~Tracker() = default;
  // Loads the models named by `options`; an error names the file that is missing or malformed.
  static Result<std::unique_ptr<Tracker>> create(const TrackerOptions& options);

  // Tracks one frame; fills every TrackResult field (DESIGN §2). Errors only for unusable input
  // (empty or zero-size luma plane); a frame without a face is a result in state searching/lost.
  virtual Result<TrackResult> track(const hal::Frame& frame) = 0;
  // Forgets the face (back to searching), e.g. after a camera reopen.
  virtual void reset() = 0;
};

}  // namespace facet::tracker
