#pragma once
// Temporal smoothing of TrackResults: a One-Euro filter (Casiez, Roussel, Vogel, CHI 2012) per
// scalar of the rotation quaternion (sign-aligned, renormalised), translation, blendshapes and
// landmarks. facetd runs it on the tracker thread before the sinks (firmware/controls.h, the
// `controls.smoothing` config); the bench (facet-eval synthetic --still) measures it as shipped.
// Thread safety: one thread at a time per object. Real time: no allocation.

#include <array>

#include "facet/tracker/track_result.h"

namespace facet::tracker {

// The filter's parameters (docs/config.md `controls.smoothing`); the defaults are facetd's.
struct SmoothingOptions {
  bool enabled = true;
  double min_cutoff_hz = 1.0;  // cutoff at rest: lower = smoother, more lag
  double beta = 0.05;          // speed coefficient: higher = less lag on fast moves
  double d_cutoff_hz = 1.0;    // cutoff of the derivative estimate
};

class OneEuroFilter {
 public:
  OneEuroFilter() = default;
  OneEuroFilter(double min_cutoff_hz, double beta, double d_cutoff_hz)
      : min_cutoff_(min_cutoff_hz), beta_(beta), d_cutoff_(d_cutoff_hz) {}
  // Filters sample x taken at time t (seconds, increasing); the first sample passes through.
  double filter(double x, double t_s);
  void reset() { primed_ = false; }
  // Re-expresses the filter's memory in another unit (value and speed times k).
  void rescale(double k) { x_prev_ *= k, dx_prev_ *= k; }

 private:
  double min_cutoff_ = 1.0, beta_ = 0.0, d_cutoff_ = 1.0;
  bool primed_ = false;
  double x_prev_ = 0, dx_prev_ = 0, t_prev_ = 0;
};

// Smooths the pose, blendshapes (kept in [0, 1]) and landmarks of successive tracked results, timed
// by capture_ns. The caller resets it when the face is not tracked (a re-detected face must not
// glide in from the old pose); `enabled` is the caller's to honour. When focal_px changes (DEM's
// re-estimate) the translation's memory is re-expressed at the new f (neutral_translation.h: z
// scales by f_new / f_old), so the filter does not glide z across the change either.
class ResultSmoother {
 public:
  explicit ResultSmoother(const SmoothingOptions& o = {});
  void smooth(TrackResult& r);
  void reset();

 private:
  static constexpr int kScalars = 4 + 3 + kNumBlendshapes + 2 * kNumLandmarks;
  std::array<OneEuroFilter, kScalars> filters_;
  std::array<float, 4> last_q_{1, 0, 0, 0};
  float last_focal_px_ = 0;
  bool filtering_ = false;
};

}  // namespace facet::tracker
