#include "refit.h"

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>

#include "facet/tracker/fitter.h"

namespace facet::tracker {
namespace {

using State = Refitter::State;
constexpr int kP = kPoseExprParams;
using Vec = Eigen::Matrix<double, kP, 1>;
using Residual = Eigen::Matrix<double, 2 * kNumLandmarks, 1>;

Eigen::Matrix3d exp_so3(const Eigen::Vector3d& w) {
  const double a = w.norm();
  if (a < 1e-12) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(a, w / a).toRotationMatrix();
}

Eigen::Vector3d log_so3(const Eigen::Matrix3d& r) {
  const Eigen::AngleAxisd aa(r);
  return aa.angle() * aa.axis();
}

DdeShape to_shape(const State& x, double f) {
  DdeShape p;
  p.rotation = x.rotation;
  const double s = std::exp(x.image_pose.z());
  p.translation_mm = Eigen::Vector3d(x.image_pose.x() / s, x.image_pose.y() / s, f / s);
  p.expression = x.expression;
  return p;
}

State to_state(const DdeShape& p, double f) {
  State x;
  x.rotation = p.rotation;
  const double s = f / p.translation_mm.z();
  x.image_pose = Eigen::Vector3d(p.translation_mm.x() * s, p.translation_mm.y() * s, std::log(s));
  x.expression = p.expression;
  return x;
}

// Re-orthonormalised: the prediction 2·x₋₁ − x₋₂ multiplies three rotations per frame, which
// triples any rounding drift each frame (measured: |q|² = 1.46 after 40 frames without this).
Eigen::Matrix3d orthonormal(const Eigen::Matrix3d& r) {
  return Eigen::Quaterniond(r).normalized().toRotationMatrix();
}

State step_state(const State& x, const Vec& d) {
  State y;
  y.rotation = orthonormal(exp_so3(d.segment<3>(0)) * x.rotation);
  y.image_pose = x.image_pose + d.segment<3>(3);
  y.image_pose.z() = x.image_pose.z() + std::clamp(d(5), -1.0, 1.0);
  y.expression = (x.expression + d.segment<kNumIctExpressions>(6)).cwiseMax(0.0).cwiseMin(1.0);
  return y;
}

// x − x̂ in the solver's variables.
Vec difference(const State& x, const State& pred) {
  Vec d;
  d.segment<3>(0) = log_so3(x.rotation * pred.rotation.transpose());
  d.segment<3>(3) = x.image_pose - pred.image_pose;
  d.segment<kNumIctExpressions>(6) = x.expression - pred.expression;
  return d;
}

}  // namespace

std::array<bool, kNumIctExpressions> default_held_expressions() {
  std::array<bool, kNumIctExpressions> held{};
  for (const char* n : {"eyeLookDown_L", "eyeLookDown_R", "eyeLookIn_L", "eyeLookIn_R", "eyeLookOut_L",
                        "eyeLookOut_R", "eyeLookUp_L", "eyeLookUp_R", "jawForward"})
    held[size_t(ict_index(n))] = true;
  return held;
}

DdeShape Refitter::fit(const Landmarks2d& s, const Eigen::VectorXd& u, const Camera& cam, double* nme_3d) {
  const double k = 100.0 / std::max(1e-6, (s.col(36) - s.col(45)).norm());
  const double f = cam.focal_px;
  State x, pred;
  int iters = opt_.iterations;
  const bool temporal = frames_ >= 2 && opt_.lambda_temporal > 0;
  if (frames_ == 0) {
    DdeShape p0 = initial_pose(*model_, FitObservation{s, cam});
    p0.expression.setZero();
    x = to_state(p0, f);
    iters = opt_.initial_iterations;
  } else {
    x = prev_;
    if (frames_ >= 2) {
      // Constant-velocity prediction x̂ = 2·x₋₁ − x₋₂ (rotation on SO(3)).
      pred.rotation = orthonormal((prev_.rotation * prev2_.rotation.transpose()) * prev_.rotation);
      pred.image_pose = 2 * prev_.image_pose - prev2_.image_pose;
      pred.expression = (2 * prev_.expression - prev2_.expression).cwiseMax(0.0).cwiseMin(1.0);
      x = pred;
    }
  }

  ProjectionJacobian jac;
  // Residual and Jacobian of the data term in the solver's variables.
  auto linearise = [&](const State& at, Residual& r, Eigen::Matrix<double, 2 * kNumLandmarks, kP>* J) {
    const DdeShape p = to_shape(at, f);
    const Landmarks2d proj = project_landmarks(*model_, u, cam, p, J ? &jac : nullptr);
    for (int i = 0; i < kNumLandmarks; ++i) {
      r(2 * i) = k * (proj(0, i) - s(0, i));
      r(2 * i + 1) = k * (proj(1, i) - s(1, i));
    }
    if (J) {
      const double scale = f / p.translation_mm.z();
      *J = k * jac;
      const Eigen::Matrix<double, 2 * kNumLandmarks, 3> jt = J->middleCols<3>(3);
      J->col(3) = jt.col(0) / scale;
      J->col(4) = jt.col(1) / scale;
      J->col(5) = -(jt * p.translation_mm);
    }
  };
  Eigen::Matrix<double, 2 * kNumLandmarks, kP> J, J0;
  Residual r;
  auto energy = [&](const State& at, const Residual& res) {
    double e = res.squaredNorm() + opt_.lambda_expression * at.expression.sum();
    if (temporal) e += opt_.lambda_temporal * (J0 * difference(at, pred)).squaredNorm();
    return e;
  };
  linearise(x, r, &J);
  J0 = J;
  double E = energy(x, r);
  double mu = 1e-3;
  for (int it = 0; it < iters; ++it) {
    Eigen::Matrix<double, kP, kP> H = J.transpose() * J;
    Vec g = J.transpose() * r;
    g.segment<kNumIctExpressions>(6).array() += 0.5 * opt_.lambda_expression;
    if (temporal) {
      H += opt_.lambda_temporal * (J0.transpose() * J0);
      g += opt_.lambda_temporal * (J0.transpose() * (J0 * difference(x, pred)));
    }
    // Active set: expression at a bound with the gradient pushing outward stays there.
    std::array<bool, kNumIctExpressions> frozen{};
    for (int j = 0; j < kNumIctExpressions; ++j) {
      const double e = x.expression(j);
      frozen[size_t(j)] = opt_.held[size_t(j)] || (e <= 0 && g(6 + j) > 0) || (e >= 1 && g(6 + j) < 0);
    }
    for (int j = 0; j < kNumIctExpressions; ++j) {
      if (!frozen[size_t(j)]) continue;
      H.row(6 + j).setZero();
      H.col(6 + j).setZero();
      H(6 + j, 6 + j) = 1;
      g(6 + j) = 0;
    }
    bool accepted = false;
    for (int tries = 0; tries < 6 && !accepted; ++tries) {
      Eigen::Matrix<double, kP, kP> A = H;
      A.diagonal().array() += mu * (H.diagonal().array() + 1e-6);
      const Vec d = -A.ldlt().solve(g);
      if (!d.allFinite()) break;
      const State c = step_state(x, d);
      Residual rc;
      linearise(c, rc, nullptr);
      const double Ec = energy(c, rc);
      if (std::isfinite(Ec) && Ec < E) {
        accepted = true;
        const bool small = (E - Ec) < 1e-6 * E;
        x = c;
        E = Ec;
        mu = std::max(mu / 3, 1e-7);
        if (small) it = iters;
      } else {
        mu *= 4;
      }
    }
    if (!accepted) break;
    if (it + 1 < iters) linearise(x, r, &J);
  }
  DdeShape out = to_shape(x, f);
  const Landmarks2d proj = project_landmarks(*model_, u, cam, out);
  out.displacement = s - proj;
  if (nme_3d) *nme_3d = nme_percent(s, proj);
  prev2_ = frames_ >= 1 ? prev_ : x;
  prev_ = x;
  ++frames_;
  return out;
}

}  // namespace facet::tracker
