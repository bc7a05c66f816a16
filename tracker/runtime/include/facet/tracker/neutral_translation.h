#pragma once
// NeutralTranslation: the neutral head position that pose-sending sinks subtract (output/pose.h
// PoseConverter), kept in step with the Tracker's camera estimate.
//
// Why: where the camera is unknown, DEM re-estimates the focal length f (TrackResult::focal_px)
// while the face is tracked. The same image then yields another depth: a face of fixed size s px
// is at z = f · S / s, so z scales by f_new / f_old, while x = (u − cx) · z / f and y stay. A
// neutral taken before the change would make every later offset jump (15 cm of TZ on the franck
// clip with nobody moving); re-expressing the neutral at the new f keeps the offsets continuous.
// Thread safety: not thread-safe (each sink owns one, inside its PoseConverter).

#include <array>

#include "facet/tracker/track_result.h"

namespace facet::tracker {

// `t` (mm, camera frame) as estimated with focal `from_px`, re-expressed for focal `to_px` (the same
// image): z scales by to / from, x and y stay. Unchanged when either focal length is not > 0.
std::array<double, 3> translation_at_focal(const std::array<double, 3>& t, double from_px, double to_px);

class NeutralTranslation {
 public:
  // `r`'s translation (at r.focal_px) becomes the neutral.
  void set(const TrackResult& r);
  void clear() { has_ = false; }
  bool has() const { return has_; }
  // r's translation minus the neutral, camera frame, mm; the neutral is first re-expressed at
  // r.focal_px when that differs from the focal it was held at (and kept so). Zero without a neutral.
  std::array<double, 3> offset(const TrackResult& r);
  const std::array<double, 3>& neutral_mm() const { return t_; }

 private:
  bool has_ = false;
  std::array<double, 3> t_{0, 0, 0};
  double focal_px_ = 0;  // the focal the neutral is expressed at; 0 = unknown (never rescaled)
};

}  // namespace facet::tracker
