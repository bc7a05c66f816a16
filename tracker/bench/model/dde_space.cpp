#include "model/dde_space.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <string>

#include "facet/tracker/fitter.h"
#include "facet/tracker/regressor.h"

namespace facet::tracker {
namespace {

// Landmarks of a state, as an Eigen matrix (column k = landmark k, px).
Landmarks2d project_state(const DdeSpace& s, std::span<const float> state) {
  DdeShape p;
  PinholeCamera cam;
  Eigen::VectorXd u;
  s.unpack(state, p, cam, u);
  return project_landmarks(s.face_model(), u, cam, p);
}

}  // namespace

std::vector<float> DdeSpace::pack(const DdeShape& p, const PinholeCamera& cam, const Eigen::VectorXd& u) const {
  std::vector<float> s(size_t(state_size()), 0.f);
  const Eigen::Vector3d w = log_so3(p.rotation);
  for (int i = 0; i < 3; ++i) s[size_t(kRotation + i)] = float(w[i]);
  for (int i = 0; i < 3; ++i) s[size_t(kTranslation + i)] = float(p.translation_mm[i]);
  for (int j = 0; j < kNumIctExpressions; ++j) s[size_t(kExpression + j)] = float(p.expression[j]);
  for (int k = 0; k < kNumLandmarks; ++k) {
    s[size_t(kDisplacement + 2 * k)] = float(p.displacement(0, k));
    s[size_t(kDisplacement + 2 * k + 1)] = float(p.displacement(1, k));
  }
  s[kFocal] = float(cam.focal_px);
  s[kWidth] = float(cam.width);
  s[kHeight] = float(cam.height);
  for (int i = 0; i < std::min<int>(identity_modes_, int(u.size())); ++i) s[size_t(kIdentity + i)] = float(u[i]);
  return s;
}

void DdeSpace::unpack(std::span<const float> s, DdeShape& p, PinholeCamera& cam, Eigen::VectorXd& u) const {
  p.rotation = exp_so3(Eigen::Vector3d(s[kRotation], s[kRotation + 1], s[kRotation + 2]));
  p.translation_mm = Eigen::Vector3d(s[kTranslation], s[kTranslation + 1], s[kTranslation + 2]);
  for (int j = 0; j < kNumIctExpressions; ++j) p.expression[j] = s[size_t(kExpression + j)];
  for (int k = 0; k < kNumLandmarks; ++k) {
    p.displacement(0, k) = s[size_t(kDisplacement + 2 * k)];
    p.displacement(1, k) = s[size_t(kDisplacement + 2 * k + 1)];
  }
  cam.focal_px = s[kFocal];
  cam.width = int(std::lround(s[kWidth]));
  cam.height = int(std::lround(s[kHeight]));
  u.resize(identity_modes_);
  for (int i = 0; i < identity_modes_; ++i) u[i] = s[size_t(kIdentity + i)];
}

void DdeSpace::landmarks(std::span<const float> state, std::span<float> out) const {
  const Landmarks2d l = project_state(*this, state);
  for (int k = 0; k < kNumLandmarks; ++k) {
    out[2 * size_t(k)] = float(l(0, k));
    out[2 * size_t(k) + 1] = float(l(1, k));
  }
}

void DdeSpace::residual(std::span<const float> truth, std::span<const float> cur, const Similarity& frame,
                        std::span<float> out) const {
  const Similarity inv = frame.inverse();
  const Eigen::Matrix3d rt = exp_so3(Eigen::Vector3d(truth[0], truth[1], truth[2]));
  const Eigen::Matrix3d rc = exp_so3(Eigen::Vector3d(cur[0], cur[1], cur[2]));
  const Eigen::Vector3d w = log_so3(rc.transpose() * rt);
  for (int i = 0; i < 3; ++i) out[size_t(kRotation + i)] = float(w[i]);
  const double f = cur[kFocal], z = cur[kTranslation + 2];
  const float dx = float(f * (double(truth[kTranslation]) - cur[kTranslation]) / z);
  const float dy = float(f * (double(truth[kTranslation + 1]) - cur[kTranslation + 1]) / z);
  inv.apply_linear(dx, dy, out[kTranslation], out[kTranslation + 1]);
  out[kTranslation + 2] = float(std::log(double(truth[kTranslation + 2]) / z));
  for (int j = kExpression; j < kDisplacement; ++j) out[size_t(j)] = truth[size_t(j)] - cur[size_t(j)];
  for (int k = 0; k < kNumLandmarks; ++k) {
    const size_t i = size_t(kDisplacement + 2 * k);
    inv.apply_linear(truth[i] - cur[i], truth[i + 1] - cur[i + 1], out[i], out[i + 1]);
  }
}

void DdeSpace::apply(std::span<float> s, std::span<const float> d, const Similarity& frame) const {
  const Eigen::Matrix3d r = exp_so3(Eigen::Vector3d(s[0], s[1], s[2])) *
                            exp_so3(Eigen::Vector3d(d[kRotation], d[kRotation + 1], d[kRotation + 2]));
  const Eigen::Vector3d w = log_so3(r);
  for (int i = 0; i < 3; ++i) s[size_t(kRotation + i)] = float(w[i]);
  const double f = s[kFocal], z = s[kTranslation + 2];
  float dx, dy;
  frame.apply_linear(d[kTranslation], d[kTranslation + 1], dx, dy);
  s[kTranslation] = float(s[kTranslation] + dx * z / f);
  s[kTranslation + 1] = float(s[kTranslation + 1] + dy * z / f);
  s[kTranslation + 2] = float(z * std::exp(double(d[kTranslation + 2])));
  for (int j = kExpression; j < kDisplacement; ++j) s[size_t(j)] = std::clamp(s[size_t(j)] + d[size_t(j)], 0.f, 1.f);
  for (int k = 0; k < kNumLandmarks; ++k) {
    const size_t i = size_t(kDisplacement + 2 * k);
    frame.apply_linear(d[i], d[i + 1], dx, dy);
    s[i] += dx;
    s[i + 1] += dy;
  }
}

void DdeSpace::fit_displacement(std::span<float> state, std::span<const float> target) const {
  for (int i = kDisplacement; i < kDim; ++i) state[size_t(i)] = 0.f;
  const Landmarks2d l = project_state(*this, state);
  for (int k = 0; k < kNumLandmarks; ++k) {
    state[size_t(kDisplacement + 2 * k)] = float(target[2 * size_t(k)] - l(0, k));
    state[size_t(kDisplacement + 2 * k + 1)] = float(target[2 * size_t(k) + 1] - l(1, k));
  }
}

std::vector<float> DdeSpace::initial_state(std::span<const float> placed, const PinholeCamera& cam,
                                           const Eigen::VectorXd& u) const {
  FitObservation obs;
  obs.camera = cam;
  for (int k = 0; k < kNumLandmarks; ++k) obs.points.col(k) = Eigen::Vector2d(placed[2 * size_t(k)], placed[2 * size_t(k) + 1]);
  DdeShape p = initial_pose(*model_, obs);
  p.expression.setZero();
  p.displacement.setZero();
  return pack(p, cam, u);
}

std::vector<float> dde_output_scale(const DdeSpace& space, const std::vector<std::vector<float>>& states,
                                    std::span<const float> mean_shape) {
  const int D = space.dim();
  std::vector<double> acc(size_t(D), 0.0);
  std::vector<float> base(2 * kNumLandmarks), moved(2 * kNumLandmarks), delta(static_cast<size_t>(D));
  for (const auto& st : states) {
    space.landmarks(st, base);
    const Similarity frame = fit_similarity(mean_shape, base);
    const double s = frame.scale();
    for (int j = 0; j < D; ++j) {
      // Steps small against each component's range; e steps away from its nearer bound.
      double h = j < DdeSpace::kExpression ? 1e-3 : 1e-2;
      if (j >= DdeSpace::kExpression && j < DdeSpace::kDisplacement && st[size_t(j)] > 0.5f) h = -h;
      std::fill(delta.begin(), delta.end(), 0.f);
      delta[size_t(j)] = float(h);
      std::vector<float> x = st;
      space.apply(x, delta, frame);
      space.landmarks(x, moved);
      double e2 = 0;
      for (size_t i = 0; i < moved.size(); ++i) e2 += double(moved[i] - base[i]) * double(moved[i] - base[i]);
      acc[size_t(j)] += e2 / (h * h * s * s);
    }
  }
  std::vector<float> scale(size_t(D), 1.f);
  for (int j = 0; j < D; ++j) {
    const double effect = std::sqrt(acc[size_t(j)] / double(std::max<size_t>(states.size(), 1)));
    // A component without visible effect (e.g. an eye-look shape that moves no landmark) keeps a
    // bounded scale instead of an infinite one.
    scale[size_t(j)] = float(1.0 / std::max(effect, 0.05));
  }
  return scale;
}

const std::array<int, kNumIctExpressions>& ict_mirror_index() {
  static const std::array<int, kNumIctExpressions> idx = [] {
    std::array<int, kNumIctExpressions> m{};
    for (int j = 0; j < kNumIctExpressions; ++j) {
      std::string n(kIctExpressionNames[size_t(j)]);
      auto swap_suffix = [&](const std::string& a, const std::string& b) {
        if (n.size() > a.size() && n.compare(n.size() - a.size(), a.size(), a) == 0) {
          n = n.substr(0, n.size() - a.size()) + b;
          return true;
        }
        return false;
      };
      if (!swap_suffix("_L", "_R") && !swap_suffix("_R", "_L") && !swap_suffix("Left", "Right")) swap_suffix("Right", "Left");
      const int k = ict_index(n);
      m[size_t(j)] = k < 0 ? j : k;
    }
    return m;
  }();
  return idx;
}

std::vector<float> mirror_state(const DdeSpace& space, std::span<const float> state,
                                std::span<const float> mirrored_landmarks) {
  DdeShape p;
  PinholeCamera cam;
  Eigen::VectorXd u;
  space.unpack(state, p, cam, u);
  const Eigen::Matrix3d m = Eigen::Vector3d(-1, 1, 1).asDiagonal();
  DdeShape q = p;
  q.rotation = m * p.rotation * m;
  q.translation_mm.x() = -p.translation_mm.x();
  for (int j = 0; j < kNumIctExpressions; ++j) q.expression[ict_mirror_index()[size_t(j)]] = p.expression[j];
  std::vector<float> out = space.pack(q, cam, u);
  space.fit_displacement(out, mirrored_landmarks);
  return out;
}

}  // namespace facet::tracker
