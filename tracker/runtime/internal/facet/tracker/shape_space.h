#pragma once
// ShapeSpace: how a regressed vector acts on a face, for the cascaded regressor (regressor.h).
//
// A *state* is what the cascade updates (for ESR the 68 image landmarks; for DDE the shape vector
// P = (R, t, e, D)). The regressor only needs three things from it: the 68 landmarks of a state (to
// place its shape-indexed points), the residual between a true and a current state expressed in the
// *normalised frame* of the current shape (training), and the update of a state by a regressed delta
// given in that frame (runtime). The normalised frame is the similarity that maps the model's mean 2D
// shape onto the current landmarks (ESR: regress in a pose-free frame so that one fern output fits
// faces of any size and in-plane rotation).
//
// Units: the residual/delta vectors have dim() components in the space's own units; the regressor
// divides them by RegressorModel::output_scale so every component is comparable (ESR space: all
// scales are 1, units are mean-shape units; see LandmarkSpace).
//
// Thread safety: implementations are immutable after construction; all methods are const and may be
// called from several threads at once.

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "facet/tracker/track_result.h"

namespace facet::tracker {

// x' = [a -b; b a]·x + (tx, ty): scale s = hypot(a, b), rotation atan2(b, a).
struct Similarity {
  float a = 1, b = 0, tx = 0, ty = 0;

  void apply(float x, float y, float& ox, float& oy) const {
    ox = a * x - b * y + tx;
    oy = b * x + a * y + ty;
  }
  // The linear part only (for displacement vectors).
  void apply_linear(float x, float y, float& ox, float& oy) const {
    ox = a * x - b * y;
    oy = b * x + a * y;
  }
  Similarity inverse() const;
  float scale() const;
};

// Least-squares similarity taking `from` onto `to` (n points, x/y interleaved). Degenerate input
// (all `from` points equal) gives the translation-only fit.
Similarity fit_similarity(std::span<const float> from, std::span<const float> to);

// iBUG-68 index of the point that lands on index i when the face is mirrored left-right
// (e.g. 36 <-> 45, 48 <-> 54, 8 <-> 8). An involution.
const std::array<uint8_t, kNumLandmarks>& mirror_permutation();

// Mirrors 68 landmarks (x/y interleaved) of an image `width` pixels wide: x' = width - 1 - x at the
// remapped index.
void mirror_landmarks(std::span<const float> in, int width, std::span<float> out);

class ShapeSpace {
 public:
  virtual ~ShapeSpace() = default;
  // Floats in one state.
  virtual int state_size() const = 0;
  // Components of the regressed vector.
  virtual int dim() const = 0;
  // The 68 landmarks of `state` in image pixels, x/y interleaved (2·68 floats).
  virtual void landmarks(std::span<const float> state, std::span<float> out) const = 0;
  // Training: residual truth − current in the normalised frame `frame` of `current` (dim() floats).
  virtual void residual(std::span<const float> truth, std::span<const float> current,
                        const Similarity& frame, std::span<float> out) const = 0;
  // Runtime: state += delta (dim() floats, the space's units) given in the normalised frame `frame`.
  virtual void apply(std::span<float> state, std::span<const float> delta,
                     const Similarity& frame) const = 0;
};

// The ESR parametrisation: the state is the 68 image landmarks (136 floats); the regressed vector is
// the 136 landmark offsets in the mean-shape frame (frame⁻¹ applied to the image offsets).
class LandmarkSpace final : public ShapeSpace {
 public:
  int state_size() const override { return 2 * kNumLandmarks; }
  int dim() const override { return 2 * kNumLandmarks; }
  void landmarks(std::span<const float> state, std::span<float> out) const override;
  void residual(std::span<const float> truth, std::span<const float> current,
                const Similarity& frame, std::span<float> out) const override;
  void apply(std::span<float> state, std::span<const float> delta,
             const Similarity& frame) const override;
};

}  // namespace facet::tracker
