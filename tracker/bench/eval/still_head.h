#pragma once
// facet-eval video's still-head measure (issue 32): does the head translation stay put while the
// face in the image keeps its size?
//
// Over the tracked frames: the face's size is the outer-eye-corner distance (landmarks 36–45, px);
// the "same size" frames are those within ±band of its median over the clip. Over them, the spread of
// translation z (max − min, and the 5–95 % quantile range, mm) three ways:
//   tracker:     TrackResult::translation_mm z as the tracker reports it;
//   sink_fixed:  z minus the first tracked frame's z (a neutral that ignores the camera estimate:
//                the sinks before NeutralTranslation);
//   sink:        facetd's path: the One-Euro smoothing with the default config (tracker/smoothing.h,
//                its z re-expressed at a new f), then NeutralTranslation's offset z (what
//                PoseConverter's offset_mm.z sends: the neutral re-expressed at each new focal length).
// And the step of each at a focal change (the largest): the median z over the 10 tracked frames after
// it minus that over the 10 before.
// Thread safety: none needed (one per run).

#include <cstdio>
#include <string>
#include <vector>

#include "facet/tracker/neutral_translation.h"
#include "facet/tracker/smoothing.h"
#include "facet/tracker/track_result.h"

namespace facet::tracker::tools {

class StillHead {
 public:
  explicit StillHead(double band = 0.02) : band_(band) {}
  // dlib: dlib's 68 points on the same frame (x0 y0 x1 y1 …, px), or empty where dlib found no face:
  // an independent size, the RMS radius of its rigid points (eye corners 36/39/42/45, nose 27–35).
  void add(const TrackResult& r, const std::vector<float>& dlib = {});
  // One line: "still_head band=2% eye_px_median=… frames=N of=M focal_changes=K focal_step_mm tracker=…
  // sink_fixed=… sink=… z_range_mm (the same three) z_p5_p95_mm (the same three)".
  std::string summary() const;
  // The same question asked locally in time, against dlib's independent size: non-overlapping windows
  // of `frames` tracked frames (taken greedily from the start) over which dlib's rigid-point radius
  // (a 7-frame running mean) varies by at most `size_band` of its window mean and the head stays
  // within ±10° yaw and pitch; over each, the sinks' z range (max − min). One line: "still_windows
  // frames=30 size_within=1% windows=N sink_z_range_mm median=… p90=… max=…" (windows=0: none).
  std::string windows_summary(int frames, double size_band) const;
  // Per-frame rows (frame, state, focal_px, eye_px, tz, sink_fixed_z, sink_z, yaw, pitch, dlib_rigid_px,
  // tracker_rigid_px; NaN where dlib found no face), with a header; for --poses.
  bool write_table(const std::string& path) const;

 private:
  struct Row {
    uint64_t seq;
    bool tracked;
    double focal, eye_px, z, fixed_z, sink_z;
    double yaw, pitch;  // degrees, the tracker's
    double dlib_rigid_px, rigid_px;  // RMS radius of the rigid points, dlib's (NaN: no face) and the tracker's
  };
  double band_;
  std::vector<Row> rows_;
  NeutralTranslation neutral_;
  ResultSmoother smoother_;  // facetd's default smoothing, reset when not tracking (controls.cpp)
  bool has_first_ = false;
  double first_z_ = 0;
};

}  // namespace facet::tracker::tools
