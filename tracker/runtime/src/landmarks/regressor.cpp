#include "facet/tracker/regressor.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "median.h"

namespace facet::tracker {

Similarity BoxToShape::place(float box_x, float box_y, float box_w, float box_h) const {
  Similarity s;
  s.a = box_w * scale;
  s.b = 0;
  s.tx = box_x + 0.5f * box_w + dx * box_w;
  s.ty = box_y + 0.5f * box_h + dy * box_h;
  return s;
}

void initial_landmarks(const BoxToShape& placement, std::span<const float> mean_shape, float box_x,
                       float box_y, float box_w, float box_h, std::span<float> out) {
  const Similarity s = placement.place(box_x, box_y, box_w, box_h);
  for (size_t i = 0; i < kNumLandmarks; ++i)
    s.apply(mean_shape[2 * i], mean_shape[2 * i + 1], out[2 * i], out[2 * i + 1]);
}

void initial_landmarks(const RegressorModel& model, float box_x, float box_y, float box_w,
                       float box_h, std::span<float> out) {
  initial_landmarks(model.box_to_shape, model.mean_shape, box_x, box_y, box_w, box_h, out);
}

void box_from_landmark_box(const BoxToShape& r, float lx, float ly, float lw, float lh, float& bx,
                           float& by, float& bw, float& bh) {
  bw = bh = r.scale * std::max(lw, lh);
  const float cx = lx + 0.5f * lw + r.dx * lw, cy = ly + 0.5f * lh + r.dy * lh;
  bx = cx - 0.5f * bw;
  by = cy - 0.5f * bh;
}

void box_from_landmark_box(const RegressorModel& model, float lx, float ly, float lw, float lh,
                           float& bx, float& by, float& bw, float& bh) {
  box_from_landmark_box(model.landmark_box_to_box, lx, ly, lw, lh, bx, by, bw, bh);
}

void place_points(const IndexedPoint* pts, int n, std::span<const float> landmarks, float* xy) {
  for (int i = 0; i < n; ++i) {
    const IndexedPoint& p = pts[i];
    float x = 0, y = 0;
    for (int j = 0; j < 3; ++j) {
      x += p.weight[size_t(j)] * landmarks[2 * size_t(p.corner[size_t(j)])];
      y += p.weight[size_t(j)] * landmarks[2 * size_t(p.corner[size_t(j)]) + 1];
    }
    xy[2 * i] = x;
    xy[2 * i + 1] = y;
  }
}

void sample_points(const hal::LumaView& image, const float* xy, int n, uint8_t* out, bool mirrored) {
  const float max_x = float(image.width - 1), max_y = float(image.height - 1);
  for (int i = 0; i < n; ++i) {
    // Nearest pixel; NaN or far-off positions clamp to the border.
    const float fx = std::clamp(xy[2 * i] + 0.5f, 0.f, max_x);
    const float fy = std::clamp(xy[2 * i + 1] + 0.5f, 0.f, max_y);
    const int x = int(fx);
    out[i] = image.at(mirrored ? image.width - 1 - x : x, int(fy));
  }
}

void RegressorWorkspace::prepare(const RegressorModel& model, int max_inits) {
  runs.assign(size_t(std::max(max_inits, 1)) * 2 * kNumLandmarks, 0.f);
  landmarks.assign(2 * kNumLandmarks, 0.f);
  xy.assign(2 * size_t(model.points), 0.f);
  values.assign(size_t(model.points), 0);
  delta.assign(size_t(model.dim), 0.f);
  mirror_start.assign(2 * kNumLandmarks, 0.f);
  mirror_out.assign(2 * kNumLandmarks, 0.f);
}

void Regressor::run(const hal::LumaView& image, const ShapeSpace& space, std::span<float> state,
                    RegressorWorkspace& ws, int first, int last) const {
  const RegressorModel& m = model_;
  if (last < 0 || last > m.stages) last = m.stages;
  const int bins = m.bins_per_fern();
  const size_t dim = size_t(m.dim);
  for (int t = std::max(first, 0); t < last; ++t) {
    const auto t0 = std::chrono::steady_clock::now();
    space.landmarks(state, ws.landmarks);
    const Similarity frame = fit_similarity(m.mean_shape, ws.landmarks);
    place_points(m.stage_points(t), m.points, ws.landmarks, ws.xy.data());
    sample_points(image, ws.xy.data(), m.points, ws.values.data(), ws.mirrored);
    const auto t1 = std::chrono::steady_clock::now();
    std::fill(ws.delta.begin(), ws.delta.end(), 0.f);
    for (int k = 0; k < m.ferns; ++k) {
      const int b = fern_bin(m.fern_tests(t, k), m.depth, ws.values.data());
      const float* out = m.fern_bins(t, k) + size_t(b) * dim;
      (void)bins;
      for (size_t d = 0; d < dim; ++d) ws.delta[d] += out[d];
    }
    for (size_t d = 0; d < dim; ++d) ws.delta[d] *= m.output_scale[d];
    space.apply(state, ws.delta, frame);
    const auto t2 = std::chrono::steady_clock::now();
    ws.sample_ns += std::chrono::duration_cast<std::chrono::nanoseconds>(t1 - t0).count();
    ws.regress_ns += std::chrono::duration_cast<std::chrono::nanoseconds>(t2 - t1).count();
  }
}

void median_start(std::span<const float> start, int r, std::span<float> out) {
  float cx = 0, cy = 0;
  for (size_t i = 0; i < kNumLandmarks; ++i) cx += start[2 * i] / kNumLandmarks, cy += start[2 * i + 1] / kNumLandmarks;
  float size = 0;
  for (size_t i = 0; i < kNumLandmarks; ++i) size = std::max(size, std::fabs(start[2 * i] - cx));
  size *= 2;
  const float k = r == 0 ? 1.f : 1.f + 0.04f * float((r % 3) - 1);
  const float sx = r == 0 ? 0.f : 0.04f * float(((r / 3) % 3) - 1) * size;
  const float sy = r == 0 ? 0.f : 0.04f * float(((r + 1) % 3) - 1) * size;
  for (size_t i = 0; i < kNumLandmarks; ++i) {
    out[2 * i] = cx + k * (start[2 * i] - cx) + sx;
    out[2 * i + 1] = cy + k * (start[2 * i + 1] - cy) + sy;
  }
}

void Regressor::run_median(const hal::LumaView& image, const LandmarkSpace& space,
                           std::span<const float> start, int inits, std::span<float> out,
                           RegressorWorkspace& ws, int first) const {
  constexpr size_t kS = 2 * kNumLandmarks;
  inits = std::clamp(inits, 1, int(ws.runs.size() / kS));
  for (int r = 0; r < inits; ++r) {
    std::span<float> st(ws.runs.data() + size_t(r) * kS, kS);
    median_start(start, r, st);
    run(image, space, st, ws, first);
  }
  column_medians(ws.runs.data(), inits, kS, [&](size_t c, float lo, float hi) {
    out[c] = lo == hi ? lo : 0.5f * (lo + hi);
  });
}

}  // namespace facet::tracker
