#pragma once
// Controls: the user controls facetd applies to each TrackResult on the tracker thread, before the
// sinks see it (docs/config.md "controls"): One-Euro smoothing, then per-shape gain.
//
// - Smoothing: tracker::ResultSmoother (tracker/smoothing.h: a One-Euro filter per scalar of the
//   rotation, translation, blendshapes and landmarks). Reset whenever the state is not `tracking`,
//   so a re-detected face does not glide in from the old pose.
// - Gain: weight × gain[shape], clamped to [0, 1].
// Recenter and mirror are NOT here: they belong to the pose conversion every sink shares
// (output/include/facet/output/pose.h); the loop forwards recenter requests to the sinks.
//
// Thread safety: apply()/reset() from one thread (the tracker thread).
// Real time: no allocation after construction.

#include <array>

#include "facet/firmware/config.h"
#include "facet/tracker/smoothing.h"
#include "facet/tracker/track_result.h"

namespace facet::firmware {

using tracker::OneEuroFilter;

class Controls {
 public:
  explicit Controls(const ControlsConfig& config);

  void apply(tracker::TrackResult& r);
  // Forgets the filter state (after a camera reopen).
  void reset();

 private:
  ControlsConfig config_;
  tracker::ResultSmoother smoother_;
};

}  // namespace facet::firmware
