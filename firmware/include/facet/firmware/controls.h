#pragma once
// Controls: the user controls facetd applies to each TrackResult on the tracker thread, before the
// sinks see it (docs/config.md "controls"): One-Euro smoothing, then per-shape gain.
//
// - Smoothing: a One-Euro filter (Casiez, Roussel, Vogel, CHI 2012) per scalar: rotation quaternion
//   (sign-aligned, renormalised), translation, blendshapes, landmarks. Reset whenever the state is
//   not `tracking`, so a re-detected face does not glide in from the old pose.
// - Gain: weight × gain[shape], clamped to [0, 1].
// Recenter and mirror are NOT here: they belong to the pose conversion every sink shares
// (output/include/facet/output/pose.h); the loop forwards recenter requests to the sinks.
//
// Thread safety: apply()/reset() from one thread (the tracker thread).
// Real time: no allocation after construction.

#include <array>

#include "facet/firmware/config.h"
#include "facet/tracker/track_result.h"

namespace facet::firmware {

class OneEuroFilter {
 public:
  OneEuroFilter() = default;
  OneEuroFilter(double min_cutoff_hz, double beta, double d_cutoff_hz)
      : min_cutoff_(min_cutoff_hz), beta_(beta), d_cutoff_(d_cutoff_hz) {}
  // Filters sample x taken at time t (seconds, increasing); the first sample passes through.
  double filter(double x, double t_s);
  void reset() { primed_ = false; }

 private:
  double min_cutoff_ = 1.0, beta_ = 0.0, d_cutoff_ = 1.0;
  bool primed_ = false;
  double x_prev_ = 0, dx_prev_ = 0, t_prev_ = 0;
};

class Controls {
 public:
  explicit Controls(const ControlsConfig& config);

  void apply(tracker::TrackResult& r);
  // Forgets the filter state (after a camera reopen).
  void reset();

 private:
  void smooth(tracker::TrackResult& r);

  ControlsConfig config_;
  static constexpr int kScalars = 4 + 3 + tracker::kNumBlendshapes + 2 * tracker::kNumLandmarks;
  std::array<OneEuroFilter, kScalars> filters_;
  std::array<float, 4> last_q_{1, 0, 0, 0};
  bool filtering_ = false;
};

}  // namespace facet::firmware
