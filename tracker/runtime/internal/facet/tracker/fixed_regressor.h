#pragma once
// The fixed-point firmware runtime of the cascaded fern regressor (regressor.h): the quantised model,
// its file format, and the integer cascade.
//
// Everything from the start state to the state after the last stage is integer arithmetic, so the
// state after every stage is the same bytes on every compiler, build type and architecture (pinned
// by golden vectors in tests/tracker/test_fixed_golden.cpp). Per stage:
//   1. frame: the least-squares similarity mean shape -> current landmarks, linear part (a, b) only
//      (int64 sums, rounded division);
//   2. placing + sampling: each point = Σ w_j·landmark[c_j] (Q4.12 × Q16.16 in int64), nearest
//      pixel floor(x + 0.5) clamped to the image (as the float runtime, which the model was
//      trained with);
//   3. fern compares on uint8 differences against int16 thresholds (exactly the float compares:
//      for an integer d, d > t ⇔ d > floor(t));
//   4. bin lookups: each bin holds R int16 coefficients of a per-stage low-rank basis; their sum
//      over the K ferns is accumulated in int32 (cannot overflow: K ≤ 20000, |c| ≤ 32768);
//   5. stage end: delta = basis · sums (int64, rounding shift) in Q16.16 mean-shape units, rotated
//      and scaled by (a, b) into the image, added to the state with saturation.
// The float boundary is outside run(): the start landmarks (float detector box placement) are
// rounded to Q16.16 on entry, the result is converted back to float on exit, and post-processing
// (DDE refit, DEM) stays float (it is Eigen least squares, cheaper and clearer in float).
//
// Ownership: FixedModel is a value type; FixedRegressor owns its model and the constants derived
// from it. Thread safety: a const FixedRegressor may be used from several threads, each with its own
// RegressorWorkspace. Real time: run()/run_median() allocate nothing once the workspace is prepared.

#include <array>
#include <cstdint>
#include <new>
#include <span>
#include <string>
#include <vector>

#include "facet/hal/error.h"
#include "facet/hal/frame.h"
#include "facet/tracker/regressor.h"

namespace facet::tracker {

constexpr int kStateFrac = 16;   // landmark state: int32 Q16.16 image pixels (±32768 px)
constexpr int kWeightFrac = 12;  // barycentric weights: int16 Q4.12 (|w| < 8), exact sum 1 << 12
constexpr int kMeanFrac = 14;    // mean shape (derived at load): int32 Q.14 mean-shape units
constexpr int kDeltaFrac = 16;   // stage delta: int32 Q16.16 mean-shape units, |δ| ≤ 2^8 (clamped)

struct FixedPoint {
  std::array<uint16_t, 3> corner{};  // landmark indices < 68
  std::array<int16_t, 3> weight{};   // Q4.12, sum exactly 4096
};

// bit = (I[a] − I[b] > threshold), I uint8 grey levels.
struct FixedTest {
  uint16_t a = 0, b = 0;  // indices into the stage's points, a != b
  int16_t threshold = 0;  // grey levels, −256..255
};

// Storage starting on a cache line (64 bytes). malloc returns 16-byte aligned blocks, so the
// coefficient table started 16 bytes into a line and every 64-byte bin (R = 32 int16) straddled
// two lines: twice the lines, and on the board twice the DRAM reads, per lookup.
template <class T>
struct CacheLineAllocator {
  using value_type = T;
  static constexpr std::align_val_t kAlign{64};
  CacheLineAllocator() = default;
  template <class U>
  CacheLineAllocator(const CacheLineAllocator<U>&) {}
  T* allocate(size_t n) { return static_cast<T*>(::operator new(n * sizeof(T), kAlign)); }
  void deallocate(T* p, size_t) { ::operator delete(p, kAlign); }
  template <class U>
  bool operator==(const CacheLineAllocator<U>&) const { return true; }
};

struct FixedModel {
  ShapeKind kind = ShapeKind::kLandmarks2d;  // only the landmark space runs fixed-point
  int stages = 0, ferns = 0, depth = 0, points = 0, dim = 0;  // as RegressorModel
  int rank = 0;                                // R basis vectors per stage, 1..dim
  std::vector<float> mean_shape;               // 2·68 normalised frame (float: initial placement)
  BoxToShape box_to_shape, landmark_box_to_box;
  std::vector<FixedPoint> point;               // stages·points
  std::vector<FixedTest> test;                 // stages·ferns·depth
  // stages·ferns·2^depth·rank: the R coefficients of one bin contiguous, the bins of one fern
  // contiguous (one fern = 2^F·R·2 bytes, 2 KB at F = 5, R = 32). Unit: the stage's basis column.
  // Cache-line aligned: at R = 32 each bin is exactly one line.
  std::vector<int16_t, CacheLineAllocator<int16_t>> coef;
  // stages·dim·rank, row-major per stage (the R weights of one output component contiguous).
  // delta[d] (Q16.16) = (Σ_r basis[d][r]·Σ_k coef[k][bin_k][r]) >> (basis_shift[t] − 16), rounded.
  std::vector<int16_t> basis;
  std::vector<int32_t> basis_shift;  // stages; 16..62

  int bins_per_fern() const { return 1 << depth; }
  const int16_t* fern_coef(int stage, int fern) const {
    return coef.data() + (size_t(stage) * size_t(ferns) + size_t(fern)) * size_t(bins_per_fern()) * size_t(rank);
  }
  const FixedTest* fern_tests(int stage, int fern) const {
    return test.data() + (size_t(stage) * size_t(ferns) + size_t(fern)) * size_t(depth);
  }
  const FixedPoint* stage_points(int stage) const { return point.data() + size_t(stage) * size_t(points); }
  const int16_t* stage_basis(int stage) const { return basis.data() + size_t(stage) * size_t(dim) * size_t(rank); }
};

void initial_landmarks(const FixedModel& model, float box_x, float box_y, float box_w, float box_h,
                       std::span<float> out);

// Checks every count, size, index and value. Error names the field.
Result<void> validate(const FixedModel& model);

// File format (little-endian): "FACETRQ1" magic, u32 version (1), u32 header words (8: kind, T, K,
// F, P, dim, R, landmarks), mean shape (f32), box mappings (6 f32), points (3 u16 + 3 i16), tests
// (2 u16 + i16), coef (i16), basis (i16), basis_shift (i32), CRC-32 (IEEE) of all preceding bytes.
// The size must match the counts exactly.
std::vector<uint8_t> serialize(const FixedModel& model);
Result<FixedModel> parse_fixed_regressor(std::span<const uint8_t> bytes, const std::string& what);
Result<FixedModel> load_fixed_regressor(const std::string& path);
Result<void> save_fixed_regressor(const FixedModel& model, const std::string& path);
// True when the bytes start with the fixed-point model's magic.
bool is_fixed_regressor(std::span<const uint8_t> bytes);
// The shipped detection cascade: landmarks_detect.qmodel in shipped_models_dir() (tracker.h; how
// it is rebuilt: tracker/models/README.md).
std::string default_fixed_regressor_path();
// The shipped tracking cascade (landmarks_track.qmodel): trained on starts near the truth, run
// from the previous frame's face (TrackerOptions::tracking_regressor_path).
std::string default_fixed_tracking_regressor_path();

inline int fixed_fern_bin(const FixedTest* tests, int depth, const uint8_t* values) {
  int bin = 0;
  for (int f = 0; f < depth; ++f)
    bin |= int(int(values[tests[f].a]) - int(values[tests[f].b]) > tests[f].threshold) << f;
  return bin;
}

// Q16.16 from float pixels, rounded to nearest and saturated (NaN -> 0).
int32_t to_q16(float v);
inline float from_q16(int32_t v) { return float(double(v) / 65536.0); }

class FixedRegressor {
 public:
  FixedRegressor() = default;
  // Requires a validated model (load_fixed_regressor validates).
  explicit FixedRegressor(FixedModel model);
  const FixedModel& model() const { return model_; }

  // Runs stages [first, last) on `image` from `state` (136 int32, Q16.16 image landmarks, updated
  // in place). Requires a workspace prepared for this model. The last stage's samples are left in
  // ws.values.
  void run(const hal::LumaView& image, std::span<int32_t> state, RegressorWorkspace& ws, int first = 0,
           int last = -1) const;

  // As Regressor::run_median (same starts, stages [first, end)), with the integer cascade; float
  // in and out.
  void run_median(const hal::LumaView& image, std::span<const float> start, int inits, std::span<float> out,
                  RegressorWorkspace& ws, int first = 0) const;

 private:
  FixedModel model_;
  std::vector<int32_t> mean_q_;  // 2·68, Q.14, centred (integer centroid subtracted)
  int64_t mean_sxx_ = 1;         // Σ(x² + y²) of mean_q_, Q.14 (Q28 >> 14)
};

}  // namespace facet::tracker
