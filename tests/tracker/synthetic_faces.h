#pragma once
// Tiny synthetic "faces" for regressor tests: a 68-point template under a random similarity and a
// small random deformation, rendered as bright Gaussian blobs on a dark noisy background, so the
// appearance around each point tells where the points are.

#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "facet/hal/frame.h"
#include "facet/tracker/track_result.h"

namespace facet::test {

struct SyntheticFace {
  int size = 0;
  std::vector<uint8_t> pixels;
  std::vector<float> landmarks;  // 136
  hal::LumaView view() const { return {pixels.data(), size, size, size}; }
};

// A face-like template (jaw arc, brows, nose, eyes, mouth), centred at 0, radius ≈ 1.
inline std::vector<float> template_shape() {
  std::vector<float> s(2 * tracker::kNumLandmarks);
  auto set = [&](int i, float x, float y) { s[2 * size_t(i)] = x, s[2 * size_t(i) + 1] = y; };
  for (int i = 0; i < 17; ++i) {
    const float a = float(M_PI) * (0.05f + 0.9f * float(i) / 16);
    set(i, -std::cos(a), 0.1f + 0.9f * std::sin(a));
  }
  for (int i = 0; i < 10; ++i) set(17 + i, -0.7f + 1.4f * float(i) / 9, -0.55f - 0.1f * std::sin(float(M_PI) * float(i % 5) / 4));
  for (int i = 0; i < 4; ++i) set(27 + i, 0, -0.35f + 0.15f * float(i));
  for (int i = 0; i < 5; ++i) set(31 + i, -0.2f + 0.1f * float(i), 0.15f);
  for (int e = 0; e < 2; ++e) {
    const float cx = e == 0 ? -0.4f : 0.4f;
    for (int i = 0; i < 6; ++i) {
      const float a = float(M_PI) * float(i) / 3;
      set(36 + 6 * e + i, cx - 0.15f * std::cos(a), -0.3f - 0.06f * std::sin(a));
    }
  }
  for (int i = 0; i < 12; ++i) {
    const float a = 2 * float(M_PI) * float(i) / 12;
    set(48 + i, -0.35f * std::cos(a), 0.5f - 0.12f * std::sin(a));
  }
  for (int i = 0; i < 8; ++i) {
    const float a = 2 * float(M_PI) * float(i) / 8;
    set(60 + i, -0.25f * std::cos(a), 0.5f - 0.05f * std::sin(a));
  }
  return s;
}

inline void render_points(SyntheticFace& f, float scale, std::mt19937_64& rng, std::normal_distribution<float>& g);

inline SyntheticFace render_face(std::mt19937_64& rng, int size = 96) {
  std::normal_distribution<float> g(0, 1);
  std::uniform_real_distribution<float> u(-1, 1);
  SyntheticFace f;
  f.size = size;
  const auto tpl = template_shape();
  const float scale = float(size) * (0.3f + 0.04f * u(rng)), rot = 0.15f * u(rng);
  const float cx = float(size) / 2 + 4 * u(rng), cy = float(size) / 2 + 4 * u(rng);
  const float open = 0.08f * (u(rng) + 1);  // mouth opening: a non-rigid mode
  f.landmarks.resize(tpl.size());
  for (size_t i = 0; i < tracker::kNumLandmarks; ++i) {
    float x = tpl[2 * i], y = tpl[2 * i + 1];
    if (i >= 48 && y > 0.5f) y += open;
    if (i >= 5 && i <= 11) y += open;
    x += 0.01f * g(rng), y += 0.01f * g(rng);
    const float c = std::cos(rot), s = std::sin(rot);
    f.landmarks[2 * i] = cx + scale * (c * x - s * y);
    f.landmarks[2 * i + 1] = cy + scale * (s * x + c * y);
  }
  render_points(f, scale, rng, g);
  return f;
}

// Renders f.landmarks as Gaussian blobs (σ = 0.045·scale px) on a dark noisy background into
// f.pixels (f.size² pixels); the noise draws from g on rng.
inline void render_points(SyntheticFace& f, float scale, std::mt19937_64& rng, std::normal_distribution<float>& g) {
  const int size = f.size;
  std::vector<float> img(size_t(size) * size_t(size), 40.f);
  const float sigma = 0.045f * scale;
  for (size_t i = 0; i < tracker::kNumLandmarks; ++i) {
    const float lx = f.landmarks[2 * i], ly = f.landmarks[2 * i + 1];
    const int r = int(3 * sigma) + 1;
    for (int y = std::max(0, int(ly) - r); y <= std::min(size - 1, int(ly) + r); ++y)
      for (int x = std::max(0, int(lx) - r); x <= std::min(size - 1, int(lx) + r); ++x) {
        const float d2 = (float(x) - lx) * (float(x) - lx) + (float(y) - ly) * (float(y) - ly);
        img[size_t(y) * size_t(size) + size_t(x)] += 120.f * std::exp(-d2 / (2 * sigma * sigma));
      }
  }
  f.pixels.resize(img.size());
  for (size_t i = 0; i < img.size(); ++i)
    f.pixels[i] = uint8_t(std::clamp(img[i] + 6 * g(rng), 0.f, 255.f));
}

}  // namespace facet::test
