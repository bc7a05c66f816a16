#pragma once
// Training of the cascaded fern regressor (regressor.h): ESR's boosted ferns with correlation-based
// feature selection, for any ShapeSpace (ESR landmarks or DDE's P).
//
// Per stage t: P shape-indexed points (random in the padded box of the mean shape, each bound to the
// Delaunay triangle of the mean shape whose centroid is nearest, by barycentric coordinates, which
// may be negative: DDE §4.3); their grey levels on every sample; the P×P pixel covariance (once per
// stage). Per fern: F random Gaussian directions Y_f in the (scaled) residual space, c = r·Y_f, the
// covariance of c with every pixel, and for each f the pair (m, n) maximising
// corr(c, I_m − I_n) = (cov(c,I_m) − cov(c,I_n)) / sqrt(var(c)·(C_mm + C_nn − 2 C_mn)),
// so the P² pair features are never formed (ESR). Threshold: the q-quantile of the pair's
// differences over the samples, q ~ U[0.2, 0.8], plus 0.5 (differences are integers: no ties).
// Bin output: Σ_{i∈Ω_b} r_i / (|Ω_b| + β) = mean · 1/(1 + β/|Ω_b|) (ESR's shrinkage). Residuals are
// updated after every fern; the stage's summed output moves each sample's state at stage end.
//
// Threads: `threads` std::threads split the samples in fixed contiguous blocks and partial sums are
// combined in block order, so a given seed and thread count give identical models.

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <functional>
#include <random>
#include <span>
#include <vector>

#include "facet/hal/frame.h"
#include "facet/tracker/regressor.h"
#include "facet/tracker/shape_space.h"

namespace facet::tracker::train {

// One guess-truth pair on one image, with its photometric augmentation.
struct TrainSample {
  int image = 0;                // index into the image list
  std::vector<float> truth;     // ShapeSpace state
  std::vector<float> current;   // initial guess; training moves it stage by stage
  std::array<uint8_t, 256> lut; // grey-level mapping (gain, gamma, bias) applied to samples
  float noise = 0;              // σ (grey levels) of Gaussian noise added to each sampled value
  TrainSample() { for (int i = 0; i < 256; ++i) lut[size_t(i)] = uint8_t(i); }
};

struct TrainOptions {
  int stages = 10, ferns = 500, depth = 5, points = 400;
  float beta = 1000;     // shrinkage of bin outputs
  float padding = 0.1f;  // point box = mean shape's box grown by this fraction per side
  // > 0: the points are drawn around the landmarks instead (landmark_points), within this radius
  // (a fraction of the mean shape's outer-eye-corner distance) at the first stage, going linearly
  // to point_radius_last (0 = the same) at the last: coarse to fine, as LBF's local regions.
  float point_radius_first = 0, point_radius_last = 0;
  // Locality prior on the pixel pairs (ERT's exponential prior, here on ESR's exhaustive choice): a
  // pair's correlation is weighted by exp(-distance / locality), the distance of its two points in
  // the mean shape (RMS radius 1; the face is ~3 units wide). 0 = no prior (ESR).
  float locality = 0;
  // Each fern's bin outputs are scaled by this (gradient boosting's shrinkage, ERT's nu); 1 = ESR.
  float learning_rate = 1;
  // Thresholds: false = a random quantile in [0.2, 0.8] of the pair's values (ESR); true = the cut
  // that best splits the fern's projection of the residual (least squares), keeping at least
  // split_margin of the samples on each side.
  bool best_threshold = false;
  float split_margin = 0.1f;
  uint64_t seed = 1;
  int threads = 2;
};

struct StageReport {
  double residual_before = 0;  // mean over samples of the RMS scaled residual at stage start
  double residual_after = 0;   // same, after the stage's ferns
};

// Called after every fern (stage, fern); may be empty.
using TrainProgress = std::function<void(int, int)>;

// Trains on `samples` (updated: current moves to the cascade's output). `mean_shape` is the
// normalised mean (2·68), `output_scale` has space.dim() entries.
Result<RegressorModel> train_regressor(std::span<const hal::LumaView> images,
                                       std::vector<TrainSample>& samples, const ShapeSpace& space,
                                       std::span<const float> mean_shape,
                                       std::span<const float> output_scale,
                                       const TrainOptions& options,
                                       std::vector<StageReport>* report = nullptr,
                                       const TrainProgress& progress = {});

// The threshold on integer differences `d` that best splits `target` (one value per sample) into
// two sides by least squares, each side holding at least `margin` of the samples; x > threshold is
// the upper side.
float best_split(std::span<const int> d, const Eigen::Ref<const Eigen::VectorXf>& target, float margin);

// Delaunay triangulation (Bowyer–Watson) of n points, x/y interleaved; counter-clockwise triples.
std::vector<std::array<int, 3>> delaunay(std::span<const float> xy);

// n random points in the padded box of `mean`, each attached to the triangle with nearest centroid.
std::vector<IndexedPoint> random_points(std::span<const float> mean,
                                        const std::vector<std::array<int, 3>>& triangles, int n,
                                        float padding, std::mt19937_64& rng);

// n random points each within `radius` (a fraction of the mean shape's outer-eye-corner distance)
// of a random landmark, uniform in the disc, attached as random_points does.
std::vector<IndexedPoint> landmark_points(std::span<const float> mean,
                                          const std::vector<std::array<int, 3>>& triangles, int n, float radius,
                                          std::mt19937_64& rng);

// Generalised Procrustes mean of 68-point shapes (each 136 floats), normalised: centroid 0, RMS
// radius 1, rotation of the first shape.
std::vector<float> procrustes_mean(const std::vector<std::vector<float>>& shapes);

// Runs `fn(begin, end, block)` over [0, n) in `threads` fixed contiguous blocks.
void parallel_blocks(size_t n, int threads, const std::function<void(size_t, size_t, int)>& fn);

}  // namespace facet::tracker::train
