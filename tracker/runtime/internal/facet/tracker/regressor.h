#pragma once
// The cascaded fern regressor (ESR, Cao et al. 2013/2014; survey §3.4–3.5, §4.3): the model as
// data, its file format, and the float reference runtime.
//
// A model is T stages; each stage has P shape-indexed points and K ferns of depth F. A point is a
// barycentric combination of the three corners of a triangle of the mean 2D shape, evaluated on the
// current landmarks, so it follows the face (each triangle moves affinely with its corners). A fern
// test compares the grey levels of two of the stage's points with a threshold; the F bits select one
// of 2^F bins, each holding a dim-vector. A stage sums its K bin vectors, multiplies by
// output_scale and hands the delta (in the normalised frame of the stage's starting shape) to the
// ShapeSpace, which updates the state.
//
// Layout is chosen for a fixed-point port: every table is a flat array, the 2^F·dim outputs of one
// fern are contiguous (fern-major, then bin, then component), thresholds are in grey levels of
// uint8 pixel differences.
//
// Ownership: RegressorModel is a value type. Regressor owns its model. RegressorWorkspace holds the
// per-call scratch memory; one per thread.
// Thread safety: a const Regressor may be used from several threads, each with its own workspace.
// Real time: run() allocates nothing once the workspace is prepared for the model.

#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "facet/hal/error.h"
#include "facet/hal/frame.h"
#include "facet/tracker/shape_space.h"

namespace facet::tracker {

// A shape-indexed point: sum of weight[j] · landmark[corner[j]] (weights sum to 1; they may be
// negative for points outside their triangle, i.e. extrapolated).
struct IndexedPoint {
  std::array<uint16_t, 3> corner{};
  std::array<float, 3> weight{};
};

// One fern test: bit = (I[a] − I[b] > threshold), I in grey levels 0–255.
struct FernTest {
  uint16_t a = 0, b = 0;  // indices into the stage's points, a != b
  float threshold = 0;    // grey levels
};

enum class ShapeKind : uint32_t { kLandmarks2d = 1, kDde = 2 };

// Initial shape from a face box: the mean shape (normalised frame) placed by the similarity
// scale = box_w·scale, rotation 0, centre = box centre + (dx·box_w, dy·box_h). Measured on the
// training crops for the detector the model was trained with.
struct BoxToShape {
  float scale = 1, dx = 0, dy = 0;
  Similarity place(float box_x, float box_y, float box_w, float box_h) const;
};

struct RegressorModel {
  ShapeKind kind = ShapeKind::kLandmarks2d;
  int stages = 0;  // T
  int ferns = 0;   // K per stage
  int depth = 0;   // F tests per fern (2^F bins), 1..8
  int points = 0;  // P per stage, <= 65535
  int dim = 0;     // components of the regressed vector
  std::vector<float> mean_shape;    // 2·68, normalised frame (centroid 0, RMS radius 1)
  std::vector<float> output_scale;  // dim; delta = bin sum · output_scale
  BoxToShape box_to_shape;          // detector box -> initial placement
  BoxToShape landmark_box_to_box;   // ground-truth landmark box -> a detector-like box (fallback)
  std::vector<IndexedPoint> point;  // stages·points
  std::vector<FernTest> test;       // stages·ferns·depth
  std::vector<float> bins;          // stages·ferns·2^depth·dim

  int bins_per_fern() const { return 1 << depth; }
  size_t fern_index(int stage, int fern) const { return size_t(stage) * size_t(ferns) + size_t(fern); }
  const float* fern_bins(int stage, int fern) const {
    return bins.data() + fern_index(stage, fern) * size_t(bins_per_fern()) * size_t(dim);
  }
  const FernTest* fern_tests(int stage, int fern) const {
    return test.data() + fern_index(stage, fern) * size_t(depth);
  }
  const IndexedPoint* stage_points(int stage) const {
    return point.data() + size_t(stage) * size_t(points);
  }
};

// The model's initial landmarks (2·68 floats, image pixels) for a face box: the mean shape placed
// by box_to_shape.
void initial_landmarks(const RegressorModel& model, float box_x, float box_y, float box_w,
                       float box_h, std::span<float> out);
// The same from the placement and the mean shape alone (shared by the fixed-point model).
void initial_landmarks(const BoxToShape& placement, std::span<const float> mean_shape, float box_x,
                       float box_y, float box_w, float box_h, std::span<float> out);

// A detector-like box from the bounding box of ground-truth landmarks, by landmark_box_to_box:
// square of side scale·max(w, h), centre = landmark box centre + (dx·w, dy·h). Used when the
// detector finds nothing on an evaluation image (counted).
void box_from_landmark_box(const RegressorModel& model, float lx, float ly, float lw, float lh,
                           float& bx, float& by, float& bw, float& bh);
void box_from_landmark_box(const BoxToShape& landmark_box_to_box, float lx, float ly, float lw, float lh,
                           float& bx, float& by, float& bw, float& bh);

// Checks every count, size, index and value (finite, in range). Error names the field.
Result<void> validate(const RegressorModel& model);

// File format (little-endian): "FACETREG" magic, u32 version (1), u32 header words, the counts,
// then the tables in the order of RegressorModel, then a CRC-32 (IEEE) of all preceding bytes.
// The size must match the counts exactly.
std::vector<uint8_t> serialize(const RegressorModel& model);
Result<RegressorModel> parse_regressor(std::span<const uint8_t> bytes, const std::string& what);
Result<RegressorModel> load_regressor(const std::string& path);
Result<void> save_regressor(const RegressorModel& model, const std::string& path);
// The shipped float reference cascade: landmarks_reference.model in shipped_models_dir()
// (tracker.h; rebuilt by the command in tracker/models/README.md).
std::string default_regressor_path();

// Bin of a fern for the stage's sampled grey levels `values` (P of them).
inline int fern_bin(const FernTest* tests, int depth, const uint8_t* values) {
  int bin = 0;
  for (int f = 0; f < depth; ++f) {
    const float d = float(int(values[tests[f].a]) - int(values[tests[f].b]));
    bin |= int(d > tests[f].threshold) << f;
  }
  return bin;
}

// Image positions of `n` shape-indexed points on `landmarks` (2·68 floats), x/y interleaved.
void place_points(const IndexedPoint* pts, int n, std::span<const float> landmarks, float* xy);
// Grey levels at the positions (nearest pixel, clamped to the image); `mirrored`: of the image
// flipped left-right (read at x → width − 1 − x).
void sample_points(const hal::LumaView& image, const float* xy, int n, uint8_t* out, bool mirrored = false);

struct FixedModel;  // fixed_regressor.h

struct RegressorWorkspace {
  std::vector<float> landmarks, xy, delta;
  std::vector<uint8_t> values;   // the last stage's sampled grey levels
  std::vector<float> runs;       // run_median scratch
  // Fixed-point runtime scratch (fixed_regressor.h): run_median states (Q16.16), coefficient sums
  // (int32), stage delta (Q16.16).
  std::vector<int32_t> fixed_runs, fixed_sums, fixed_delta;
  // Sample the image mirrored left-right (x → width − 1 − x), i.e. run on the mirror image
  // without building it; set by run_mirror_averaged around its second run.
  bool mirrored = false;
  std::vector<float> mirror_start, mirror_out;  // run_mirror_averaged: mirrored start / result
  int64_t sample_ns = 0, regress_ns = 0;  // accumulated by run(): placing+sampling, fern sums
  void prepare(const RegressorModel& model, int max_inits = 9);
  void prepare(const FixedModel& model, int max_inits = 9);
};

// The i-th of run_median's deterministic starts from `start` (2·68 floats) into `out`: i = 0 is
// `start` itself, the others are scaled by 1 ± 4 % and shifted by ± 4 % of the shape's size.
void median_start(std::span<const float> start, int i, std::span<float> out);

// Test-time mirroring: the cascade once on `image` from `start` and once on the mirror image from
// the mirrored start; the second result, mirrored back, is averaged with the first into `out`. The
// two runs see different pixel pairs and err partly independently, so the mean is closer (dev
// faces and the franck clip: docs/experiments/2026-12-13-fixed_point.md). The mirror image is never built: the second run
// samples `image` at x → width − 1 − x (ws.mirrored), which is exactly the flipped image's pixel.
// `run(start, out)` is the cascade call on `image` (Regressor::run_median or
// FixedRegressor::run_median bound to its image, model and inits). Requires a prepared workspace;
// allocates nothing.
template <class Run>
void run_mirror_averaged(const hal::LumaView& image, std::span<const float> start, std::span<float> out,
                         RegressorWorkspace& ws, Run&& run) {
  run(start, out);
  mirror_landmarks(start, image.width, ws.mirror_start);
  ws.mirrored = true;
  run(std::span<const float>(ws.mirror_start), std::span<float>(ws.mirror_out));
  ws.mirrored = false;
  mirror_landmarks(ws.mirror_out, image.width, ws.mirror_start);
  for (size_t k = 0; k < 2 * kNumLandmarks; ++k) out[k] = 0.5f * (out[k] + ws.mirror_start[k]);
}

class Regressor {
 public:
  Regressor() = default;
  explicit Regressor(RegressorModel model) : model_(std::move(model)) {}
  const RegressorModel& model() const { return model_; }

  // Runs stages [first, last) on `image` from `state` (space.state_size() floats, updated in
  // place). Requires space.dim() == model().dim and a workspace prepared for this model.
  void run(const hal::LumaView& image, const ShapeSpace& space, std::span<float> state,
           RegressorWorkspace& ws, int first = 0, int last = -1) const;

  // For the landmark space (state = 136 image coordinates): runs the cascade from `inits`
  // deterministic placements of `start` (itself, then scaled by 1 ± 4 % and shifted by ± 4 % of
  // the shape's size about its centroid) and writes the per-coordinate median to `out`. The
  // median over several starts is the 2013 runtime's device against error accumulation.
  // Requires inits <= the max_inits the workspace was prepared with. `first` > 0 skips the first
  // stages: a start that is already nearly right (the previous frame's face) needs only the later,
  // finer stages, and the coarse early ones, trained on detector-box errors, move it off (dev
  // faces re-run from their own result: docs/experiments/2026-12-13-fixed_point.md).
  void run_median(const hal::LumaView& image, const LandmarkSpace& space, std::span<const float> start,
                  int inits, std::span<float> out, RegressorWorkspace& ws, int first = 0) const;

 private:
  RegressorModel model_;
};

}  // namespace facet::tracker
