#include "facet/tracker/shape_space.h"

#include <cmath>

namespace facet::tracker {

Similarity Similarity::inverse() const {
  const float d = a * a + b * b;
  Similarity inv;
  if (d <= 0) return inv;
  inv.a = a / d;
  inv.b = -b / d;
  // x = inv·(x' − t)
  inv.tx = -(inv.a * tx - inv.b * ty);
  inv.ty = -(inv.b * tx + inv.a * ty);
  return inv;
}

float Similarity::scale() const { return std::hypot(a, b); }

Similarity fit_similarity(std::span<const float> from, std::span<const float> to) {
  const size_t n = std::min(from.size(), to.size()) / 2;
  Similarity s;
  if (n == 0) return s;
  double fx = 0, fy = 0, gx = 0, gy = 0;
  for (size_t i = 0; i < n; ++i) {
    fx += from[2 * i];
    fy += from[2 * i + 1];
    gx += to[2 * i];
    gy += to[2 * i + 1];
  }
  fx /= double(n);
  fy /= double(n);
  gx /= double(n);
  gy /= double(n);
  double sxx = 0, num_a = 0, num_b = 0;
  for (size_t i = 0; i < n; ++i) {
    const double x = from[2 * i] - fx, y = from[2 * i + 1] - fy;
    const double u = to[2 * i] - gx, v = to[2 * i + 1] - gy;
    sxx += x * x + y * y;
    num_a += x * u + y * v;
    num_b += x * v - y * u;
  }
  if (sxx <= 0) {
    s.tx = float(gx - fx);
    s.ty = float(gy - fy);
    return s;
  }
  s.a = float(num_a / sxx);
  s.b = float(num_b / sxx);
  s.tx = float(gx - (s.a * fx - s.b * fy));
  s.ty = float(gy - (s.b * fx + s.a * fy));
  return s;
}

const std::array<uint8_t, kNumLandmarks>& mirror_permutation() {
  static const std::array<uint8_t, kNumLandmarks> perm = [] {
    std::array<uint8_t, kNumLandmarks> p{};
    for (int i = 0; i < kNumLandmarks; ++i) p[size_t(i)] = uint8_t(i);
    auto pair = [&](int a, int b) {
      p[size_t(a)] = uint8_t(b);
      p[size_t(b)] = uint8_t(a);
    };
    for (int i = 0; i < 8; ++i) pair(i, 16 - i);      // jaw
    for (int i = 0; i < 5; ++i) pair(17 + i, 26 - i); // brows
    pair(31, 35);                                      // nostrils
    pair(32, 34);
    pair(36, 45);  // eyes: outer, upper lid, inner, lower lid
    pair(37, 44);
    pair(38, 43);
    pair(39, 42);
    pair(40, 47);
    pair(41, 46);
    pair(48, 54);  // outer lip
    pair(49, 53);
    pair(50, 52);
    pair(55, 59);
    pair(56, 58);
    pair(60, 64);  // inner lip
    pair(61, 63);
    pair(65, 67);
    return p;
  }();
  return perm;
}

void mirror_landmarks(std::span<const float> in, int width, std::span<float> out) {
  const auto& perm = mirror_permutation();
  for (int i = 0; i < kNumLandmarks; ++i) {
    const int j = perm[size_t(i)];
    out[2 * size_t(j)] = float(width - 1) - in[2 * size_t(i)];
    out[2 * size_t(j) + 1] = in[2 * size_t(i) + 1];
  }
}

void LandmarkSpace::landmarks(std::span<const float> state, std::span<float> out) const {
  for (size_t i = 0; i < 2 * kNumLandmarks; ++i) out[i] = state[i];
}

void LandmarkSpace::residual(std::span<const float> truth, std::span<const float> current,
                             const Similarity& frame, std::span<float> out) const {
  const Similarity inv = frame.inverse();
  for (size_t i = 0; i < kNumLandmarks; ++i) {
    inv.apply_linear(truth[2 * i] - current[2 * i], truth[2 * i + 1] - current[2 * i + 1],
                     out[2 * i], out[2 * i + 1]);
  }
}

void LandmarkSpace::apply(std::span<float> state, std::span<const float> delta,
                          const Similarity& frame) const {
  for (size_t i = 0; i < kNumLandmarks; ++i) {
    float dx, dy;
    frame.apply_linear(delta[2 * i], delta[2 * i + 1], dx, dy);
    state[2 * i] += dx;
    state[2 * i + 1] += dy;
  }
}

}  // namespace facet::tracker
