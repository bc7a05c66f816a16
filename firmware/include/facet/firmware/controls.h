#pragma once
// Controls: the user controls facetd applies to each TrackResult before the sinks see it
// (docs/config.md "controls"): One-Euro smoothing, recenter, mirror, per-shape gain — in that order.
//
// - Smoothing: a One-Euro filter (Casiez, Roussel, Vogel, CHI 2012) per scalar: rotation quaternion
//   (sign-aligned, renormalised), translation, blendshapes, landmarks. Reset whenever the state is
//   not `tracking`, so a re-detected face does not glide in from the old pose.
// - Recenter: the rotation R0 of the recentering frame becomes the zero pose: R' = Rx(180°)·R0⁻¹·R
//   (applied on the camera side, so a turn about the head's own axis stays a pure turn).
//   Translation and landmarks are left in camera/image coordinates (the overlay draws them).
// - Mirror: Left/Right blendshape pairs swapped; rotation conjugated by the x reflection
//   (w, x, y, z) → (w, x, −y, −z), i.e. yaw and roll negated; x translation negated (DESIGN §2).
// - Gain: weight × gain[shape] (by output name, after mirror), clamped to [0, 1].
//
// Thread safety: apply()/reset() from one thread (the tracker thread); request_recenter() from any.
// Real time: no allocation after construction.

#include <array>
#include <atomic>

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
  // Forget filter state and pending recenter bookkeeping (after a camera reopen).
  void reset();
  // Recenters on the next tracked frame.
  void request_recenter() { recenter_requested_.store(true, std::memory_order_relaxed); }
  bool recentered() const { return have_center_; }

 private:
  void smooth(tracker::TrackResult& r);

  ControlsConfig config_;
  std::array<int, tracker::kNumBlendshapes> mirror_of_{};
  static constexpr int kScalars = 4 + 3 + tracker::kNumBlendshapes + 2 * tracker::kNumLandmarks;
  std::array<OneEuroFilter, kScalars> filters_;
  std::array<float, 4> last_q_{1, 0, 0, 0};
  bool filtering_ = false;
  std::atomic<bool> recenter_requested_{false};
  bool have_center_ = false;
  std::array<float, 4> center_{1, 0, 0, 0};  // Rx(180°)·R0⁻¹, applied on the left
};

}  // namespace facet::firmware
