// The integer cascade (fixed_regressor.h). Every operation on the state is integer; the comments
// give the Q format of each quantity.
#include "facet/tracker/fixed_regressor.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include "median.h"

namespace facet::tracker {
namespace {

constexpr int64_t kI32Min = std::numeric_limits<int32_t>::min(), kI32Max = std::numeric_limits<int32_t>::max();
constexpr int32_t kMaxDelta = int32_t(1) << (kDeltaFrac + 8);  // |δ| ≤ 256 mean-shape units

int32_t sat32(int64_t v) { return int32_t(std::clamp(v, kI32Min, kI32Max)); }

// Rounded (half away from zero) integer division, d > 0.
int64_t div_round(int64_t n, int64_t d) { return n >= 0 ? (n + d / 2) / d : -((-n + d / 2) / d); }

// Rounded arithmetic right shift by s >= 0 (half up, as floor(x / 2^s + 1/2)).
int64_t shift_round(int64_t v, int s) { return s == 0 ? v : (v + (int64_t(1) << (s - 1))) >> s; }

// Coefficient sums of one stage: for each fern its bin, then the bin's R coefficients added to
// the int32 sums. kR > 0 fixes the rank at compile time (the shipped rank), so the inner loop has a
// constant trip count and is vectorised (int16 -> int32 widening adds; see facet-bench notes).
template <int kR>
void sum_coefficients(const FixedModel& m, int t, const uint8_t* values, int32_t* sums) {
  const size_t R = kR > 0 ? size_t(kR) : size_t(m.rank);
  std::fill(sums, sums + R, 0);
  for (int k = 0; k < m.ferns; ++k) {
    const int bin = fixed_fern_bin(m.fern_tests(t, k), m.depth, values);
    const int16_t* c = m.fern_coef(t, k) + size_t(bin) * R;
    for (size_t r = 0; r < R; ++r) sums[r] += c[r];
  }
}

}  // namespace

int32_t to_q16(float v) {
  if (!(v == v)) return 0;
  const double q = std::nearbyint(double(v) * 65536.0);
  return int32_t(std::clamp(q, double(kI32Min), double(kI32Max)));
}

void initial_landmarks(const FixedModel& model, float box_x, float box_y, float box_w, float box_h,
                       std::span<float> out) {
  initial_landmarks(model.box_to_shape, model.mean_shape, box_x, box_y, box_w, box_h, out);
}

FixedRegressor::FixedRegressor(FixedModel model) : model_(std::move(model)) {
  // Mean shape in Q.14 (exact scaling by a power of 2, then round: the same integers everywhere),
  // centred on its integer centroid.
  mean_q_.resize(2 * kNumLandmarks);
  int64_t cx = 0, cy = 0;
  for (size_t i = 0; i < 2 * kNumLandmarks; ++i)
    mean_q_[i] = int32_t(std::lround(double(model_.mean_shape[i]) * (1 << kMeanFrac)));
  for (size_t i = 0; i < kNumLandmarks; ++i) cx += mean_q_[2 * i], cy += mean_q_[2 * i + 1];
  cx = div_round(cx, kNumLandmarks);
  cy = div_round(cy, kNumLandmarks);
  int64_t sxx = 0;  // Q28
  for (size_t i = 0; i < kNumLandmarks; ++i) {
    mean_q_[2 * i] -= int32_t(cx);
    mean_q_[2 * i + 1] -= int32_t(cy);
    sxx += int64_t(mean_q_[2 * i]) * mean_q_[2 * i] + int64_t(mean_q_[2 * i + 1]) * mean_q_[2 * i + 1];
  }
  mean_sxx_ = std::max<int64_t>(sxx >> kMeanFrac, 1);
}

void RegressorWorkspace::prepare(const FixedModel& model, int max_inits) {
  fixed_runs.assign(size_t(std::max(max_inits, 1)) * 2 * kNumLandmarks, 0);
  fixed_sums.assign(size_t(model.rank), 0);
  fixed_delta.assign(size_t(model.dim), 0);
  values.assign(size_t(model.points), 0);
  landmarks.assign(2 * kNumLandmarks, 0.f);
  runs.assign(2 * kNumLandmarks, 0.f);
  mirror_start.assign(2 * kNumLandmarks, 0.f);
  mirror_out.assign(2 * kNumLandmarks, 0.f);
}

void FixedRegressor::run(const hal::LumaView& image, std::span<int32_t> state, RegressorWorkspace& ws, int first,
                         int last) const {
  const FixedModel& m = model_;
  if (last < 0 || last > m.stages) last = m.stages;
  const size_t R = size_t(m.rank), D = size_t(m.dim);
  const int64_t max_x = image.width - 1, max_y = image.height - 1;
  int32_t* sums = ws.fixed_sums.data();
  int32_t* delta = ws.fixed_delta.data();
  uint8_t* values = ws.values.data();
  const bool mirrored = ws.mirrored;  // sample the mirror image: x -> width - 1 - x
  for (int t = std::max(first, 0); t < last; ++t) {
    const auto t0 = std::chrono::steady_clock::now();
    // 1. Frame: linear part of the least-squares similarity mean shape -> state.
    int64_t gx = 0, gy = 0;
    for (size_t i = 0; i < kNumLandmarks; ++i) gx += state[2 * i], gy += state[2 * i + 1];
    gx = div_round(gx, kNumLandmarks);  // Q16.16
    gy = div_round(gy, kNumLandmarks);
    int64_t num_a = 0, num_b = 0;  // Q.30 (Q.14 × Q16.16); |·| < 68·2^15·2^33 = 2^54.1
    for (size_t i = 0; i < kNumLandmarks; ++i) {
      const int64_t x = mean_q_[2 * i], y = mean_q_[2 * i + 1];
      const int64_t u = state[2 * i] - gx, v = state[2 * i + 1] - gy;
      num_a += x * u + y * v;
      num_b += x * v - y * u;
    }
    const int64_t a = sat32(div_round(num_a, mean_sxx_));  // Q16.16 pixels per mean-shape unit
    const int64_t b = sat32(div_round(num_b, mean_sxx_));

    // 2. Placing (Q4.12 × Q16.16 = Q.28 in int64) and nearest-pixel sampling.
    const FixedPoint* pts = m.stage_points(t);
    for (int i = 0; i < m.points; ++i) {
      const FixedPoint& p = pts[i];
      int64_t x = 0, y = 0;
      for (size_t j = 0; j < 3; ++j) {
        x += int64_t(p.weight[j]) * state[2 * size_t(p.corner[j])];
        y += int64_t(p.weight[j]) * state[2 * size_t(p.corner[j]) + 1];
      }
      constexpr int kS = kWeightFrac + kStateFrac;
      const int64_t px = std::clamp<int64_t>(shift_round(x, kS), 0, max_x);
      const int64_t py = std::clamp<int64_t>(shift_round(y, kS), 0, max_y);
      values[i] = image.at(int(mirrored ? max_x - px : px), int(py));
    }
    const auto t1 = std::chrono::steady_clock::now();

    // 3.-4. Fern compares and coefficient sums (int32; |sum| ≤ K·2^15 < 2^30).
    // The shipped ranks (tracking 32, detection 40) and those measured (48, 64) have their own loop.
    if (R == 32) sum_coefficients<32>(m, t, values, sums);
    else if (R == 40) sum_coefficients<40>(m, t, values, sums);
    else if (R == 48) sum_coefficients<48>(m, t, values, sums);
    else if (R == 64) sum_coefficients<64>(m, t, values, sums);
    else sum_coefficients<0>(m, t, values, sums);
    // 5. Stage end: δ = basis·sums (Q(shift) in int64, |·| < 136·2^15·2^30 = 2^52.1) -> Q16.16.
    const int16_t* basis = m.stage_basis(t);
    const int shift = m.basis_shift[size_t(t)] - kDeltaFrac;
    for (size_t d = 0; d < D; ++d) {
      const int16_t* row = basis + d * R;
      int64_t s = 0;
      for (size_t r = 0; r < R; ++r) s += int64_t(row[r]) * sums[r];
      delta[d] = int32_t(std::clamp<int64_t>(shift_round(s, shift), -kMaxDelta, kMaxDelta));
    }
    // Into the image: (dx, dy) = [a −b; b a]·δ (Q16.16 × Q16.16 = Q.32, |·| < 2·2^31·2^24 = 2^56).
    for (size_t i = 0; i < kNumLandmarks; ++i) {
      const int64_t dx = a * delta[2 * i] - b * delta[2 * i + 1];
      const int64_t dy = b * delta[2 * i] + a * delta[2 * i + 1];
      state[2 * i] = sat32(int64_t(state[2 * i]) + shift_round(dx, kDeltaFrac));
      state[2 * i + 1] = sat32(int64_t(state[2 * i + 1]) + shift_round(dy, kDeltaFrac));
    }
    const auto t2 = std::chrono::steady_clock::now();
    ws.sample_ns += std::chrono::duration_cast<std::chrono::nanoseconds>(t1 - t0).count();
    ws.regress_ns += std::chrono::duration_cast<std::chrono::nanoseconds>(t2 - t1).count();
  }
}

void FixedRegressor::run_median(const hal::LumaView& image, std::span<const float> start, int inits,
                                std::span<float> out, RegressorWorkspace& ws, int first) const {
  constexpr size_t kS = 2 * kNumLandmarks;
  inits = std::clamp(inits, 1, int(ws.fixed_runs.size() / kS));
  for (int r = 0; r < inits; ++r) {
    median_start(start, r, ws.landmarks);
    std::span<int32_t> st(ws.fixed_runs.data() + size_t(r) * kS, kS);
    for (size_t c = 0; c < kS; ++c) st[c] = to_q16(ws.landmarks[c]);
    run(image, st, ws, first);
  }
  column_medians(ws.fixed_runs.data(), inits, kS, [&](size_t c, int32_t lo, int32_t hi) {
    out[c] = from_q16(int32_t((int64_t(lo) + hi) >> 1));
  });
}

}  // namespace facet::tracker
