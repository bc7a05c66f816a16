#include "refit.h"

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <algorithm>

#include "facet/tracker/fitter.h"

namespace facet::tracker {
namespace {

Eigen::Matrix3d exp_so3(const Eigen::Vector3d& w) {
  const double a = w.norm();
  if (a < 1e-12) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(a, w / a).toRotationMatrix();
}

Eigen::Vector3d log_so3(const Eigen::Matrix3d& r) {
  const Eigen::AngleAxisd aa(r);
  return aa.angle() * aa.axis();
}

}  // namespace

DdeShape Refitter::fit(const Landmarks2d& s, const Eigen::VectorXd& u, const Camera& cam, double* nme_3d) {
  const double d = std::max(1e-6, (s.col(36) - s.col(45)).norm());
  const double k = 100.0 / d;
  DdeShape x, pred;
  int iters = opt_.iterations;
  const bool temporal = frames_ >= 2 && opt_.lambda_temporal > 0;
  if (frames_ == 0) {
    FitObservation obs{s, cam};
    x = initial_pose(*model_, obs);
    x.expression.setZero();
    iters = opt_.initial_iterations;
  } else {
    x = prev_;
    if (frames_ >= 2) {
      // Constant-velocity prediction x̂ = 2·x₋₁ − x₋₂ (rotation on SO(3)).
      pred.rotation = (prev_.rotation * prev2_.rotation.transpose()) * prev_.rotation;
      pred.translation_mm = 2 * prev_.translation_mm - prev2_.translation_mm;
      pred.expression = (2 * prev_.expression - prev2_.expression).cwiseMax(0.0).cwiseMin(1.0);
      x = pred;
    }
  }
  x.displacement.setZero();
  constexpr int kP = kPoseExprParams;
  ProjectionJacobian jac;
  for (int it = 0; it < iters; ++it) {
    const Landmarks2d proj = project_landmarks(*model_, u, cam, x, &jac);
    Eigen::Matrix<double, 2 * kNumLandmarks, 1> r;
    for (int i = 0; i < kNumLandmarks; ++i) {
      r(2 * i) = k * (proj(0, i) - s(0, i));
      r(2 * i + 1) = k * (proj(1, i) - s(1, i));
    }
    const Eigen::Matrix<double, 2 * kNumLandmarks, kP> J = k * jac;
    Eigen::Matrix<double, kP, kP> H = J.transpose() * J;
    Eigen::Matrix<double, kP, 1> g = J.transpose() * r;
    for (int j = 0; j < kNumIctExpressions; ++j) g(6 + j) += 0.5 * opt_.lambda_expression;
    if (temporal) {
      Eigen::Matrix<double, kP, 1> dx;
      dx.segment<3>(0) = log_so3(x.rotation * pred.rotation.transpose());
      dx.segment<3>(3) = x.translation_mm - pred.translation_mm;
      dx.segment<kNumIctExpressions>(6) = x.expression - pred.expression;
      H += opt_.lambda_temporal * H;  // λt·JᵀJ (J at x): the temporal term's Gauss–Newton part
      g += opt_.lambda_temporal * (J.transpose() * (J * dx));
    }
    // Active set: expression at a bound with the gradient pushing outward stays there.
    std::array<bool, kNumIctExpressions> frozen{};
    for (int j = 0; j < kNumIctExpressions; ++j) {
      const double e = x.expression(j);
      frozen[size_t(j)] = (e <= 0 && g(6 + j) > 0) || (e >= 1 && g(6 + j) < 0);
    }
    H.diagonal().array() += 1e-3 * (H.diagonal().array().abs() + 1e-6);
    for (int j = 0; j < kNumIctExpressions; ++j) {
      if (!frozen[size_t(j)]) continue;
      H.row(6 + j).setZero();
      H.col(6 + j).setZero();
      H(6 + j, 6 + j) = 1;
      g(6 + j) = 0;
    }
    const Eigen::Matrix<double, kP, 1> step = -H.ldlt().solve(g);
    if (!step.allFinite()) break;
    x.rotation = exp_so3(step.segment<3>(0)) * x.rotation;
    x.translation_mm += step.segment<3>(3);
    x.expression = (x.expression + step.segment<kNumIctExpressions>(6)).cwiseMax(0.0).cwiseMin(1.0);
    if (step.norm() < 1e-5) break;
  }
  const Landmarks2d proj = project_landmarks(*model_, u, cam, x);
  x.displacement = s - proj;
  if (nme_3d) *nme_3d = nme_percent(s, proj);
  prev2_ = frames_ >= 1 ? prev_ : x;
  prev_ = x;
  ++frames_;
  return x;
}

}  // namespace facet::tracker
