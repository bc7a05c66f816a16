// DDE projection: analytic Jacobians against finite differences, frames, contour rules.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <random>

#include "facet/tracker/dde_shape.h"
#include "model_fixture.h"

namespace facet::tracker {
namespace {

using test::committed_model;

DdeShape random_shape(std::mt19937& rng) {
  std::uniform_real_distribution<double> U(-1, 1);
  DdeShape p;
  p.rotation = rotation_from_euler_deg(30 * U(rng), 20 * U(rng), 15 * U(rng));
  p.translation_mm = Eigen::Vector3d(20 * U(rng), 20 * U(rng), 600 + 100 * U(rng));
  for (int j = 0; j < kNumIctExpressions; ++j) p.expression[j] = 0.5 + 0.4 * U(rng);
  return p;
}

TEST(DdeShape, JacobianMatchesFiniteDifferences) {
  const FaceModel& m = committed_model();
  std::mt19937 rng(7);
  std::normal_distribution<double> N(0, 1);
  for (int trial = 0; trial < 3; ++trial) {
    const DdeShape p = random_shape(rng);
    Eigen::VectorXd u(m.num_identity());
    for (int i = 0; i < u.size(); ++i) u[i] = N(rng);
    ContourParams c = default_contour();
    for (double& s : c.s) s += 0.37;  // interior of a segment: the interpolation is differentiable there
    const PinholeCamera cam{800, 320, 240};
    ProjectionJacobian J;
    Eigen::MatrixXd Ju;
    project_3d(m, u, cam, p, c, &J, &Ju);
    ASSERT_EQ(Ju.cols(), m.num_identity());
    const double h = 1e-6;
    double worst = 0;
    for (int col = 0; col < kPoseExprParams; ++col) {
      DdeShape a = p, b = p;
      if (col < 3) {
        const Eigen::Vector3d w = Eigen::Vector3d::Unit(col) * h;
        a.rotation = Eigen::AngleAxisd(h, Eigen::Vector3d::Unit(col)).toRotationMatrix() * p.rotation;
        b.rotation = Eigen::AngleAxisd(-h, Eigen::Vector3d::Unit(col)).toRotationMatrix() * p.rotation;
        (void)w;
      } else if (col < 6) {
        a.translation_mm[col - 3] += h;
        b.translation_mm[col - 3] -= h;
      } else {
        a.expression[col - 6] += h;
        b.expression[col - 6] -= h;
      }
      const Landmarks2d d = (project_3d(m, u, cam, a, c) - project_3d(m, u, cam, b, c)) / (2 * h);
      for (int k = 0; k < kNumLandmarks; ++k)
        for (int r = 0; r < 2; ++r) worst = std::max(worst, std::fabs(d(r, k) - J(2 * k + r, col)));
    }
    for (int col = 0; col < m.num_identity(); ++col) {
      Eigen::VectorXd ua = u, ub = u;
      ua[col] += h;
      ub[col] -= h;
      const Landmarks2d d = (project_3d(m, ua, cam, p, c) - project_3d(m, ub, cam, p, c)) / (2 * h);
      for (int k = 0; k < kNumLandmarks; ++k)
        for (int r = 0; r < 2; ++r) worst = std::max(worst, std::fabs(d(r, k) - Ju(2 * k + r, col)));
    }
    // Entries are up to ~1000 px/rad; central differences at h = 1e-6 are good to ~1e-5.
    EXPECT_LT(worst, 1e-4) << "trial " << trial;
    EXPECT_GT(J.cwiseAbs().maxCoeff(), 100);  // the Jacobian is not trivially zero
  }
}

TEST(DdeShape, ProjectorEqualsProjectLandmarks) {
  const FaceModel& m = committed_model();
  std::mt19937 rng(11);
  std::normal_distribution<double> N(0, 1);
  LandmarkProjector proj;
  for (int trial = 0; trial < 4; ++trial) {
    DdeShape p = random_shape(rng);
    for (int k = 0; k < kNumLandmarks; ++k) p.displacement.col(k) = Eigen::Vector2d(N(rng), N(rng));
    Eigen::VectorXd u(m.num_identity());
    for (int i = 0; i < u.size(); ++i) u[i] = trial == 0 ? 0.0 : N(rng);
    proj.set_identity(m, u);
    const PinholeCamera cam{700 + 200.0 * trial, 640, 480};
    ProjectionJacobian ja, jb;
    const Landmarks2d a = project_landmarks(m, u, cam, p, &ja);
    const Landmarks2d b = proj.project(cam, p, &jb);
    EXPECT_LT((a - b).cwiseAbs().maxCoeff(), 1e-9) << "trial " << trial;
    EXPECT_LT((ja - jb).cwiseAbs().maxCoeff(), 1e-8) << "trial " << trial;
    EXPECT_LT((proj.project(cam, p) - a).cwiseAbs().maxCoeff(), 1e-9);
  }
}

TEST(DdeShape, EulerConventions) {
  // Looking into the camera = 180° about x.
  EXPECT_TRUE(rotation_from_euler_deg(0, 0, 0).isApprox(Eigen::Vector3d(1, -1, -1).asDiagonal().toDenseMatrix()));
  const Eigen::Vector3d e = euler_deg_from_rotation(rotation_from_euler_deg(25, -10, 7));
  EXPECT_NEAR(e.x(), 25, 1e-9);
  EXPECT_NEAR(e.y(), -10, 1e-9);
  EXPECT_NEAR(e.z(), 7, 1e-9);
  // Yaw + (subject turns to their left): the nose tip (+z head) moves toward the subject's left (+x head),
  // which a camera facing the subject sees on the image's right (+x camera).
  const Eigen::Vector3d nose = rotation_from_euler_deg(20, 0, 0) * Eigen::Vector3d(0, 0, 1);
  EXPECT_GT(nose.x(), 0.3);
  // Pitch + (chin up): the face normal points up, i.e. −y in the camera.
  EXPECT_LT((rotation_from_euler_deg(0, 20, 0) * Eigen::Vector3d(0, 0, 1)).y(), -0.3);
}

TEST(DdeShape, FrontalProjectionPlacesSubjectsLeftOnImageRight) {
  const FaceModel& m = committed_model();
  DdeShape p;
  p.rotation = rotation_from_euler_deg(0, 0, 0);
  p.translation_mm = Eigen::Vector3d(0, 0, 1200);
  const Landmarks2d s = project_landmarks(m, Eigen::VectorXd(), PinholeCamera{}, p);
  EXPECT_GT(s(0, 45), s(0, 36));  // left outer eye corner on the image's right
  EXPECT_GT(s(1, 8), s(1, 30));   // chin below the nose tip (image y down)
  EXPECT_NEAR((s.col(36) - s.col(45)).norm(), 1000.0 * 89.2 / 1200, 3.0);
  // The pose-rule contour is left/right symmetric on a frontal face.
  const ContourParams c = contour_from_pose(m, Eigen::VectorXd(), PinholeCamera{}, p);
  for (int k = 0; k < 8; ++k) EXPECT_NEAR(s(0, k) - 127.5, 127.5 - s(0, 16 - k), 1.5) << k;
  (void)c;
}

TEST(DdeShape, DisplacementAddsAndYawCrowdsTheFarSide) {
  const FaceModel& m = committed_model();
  DdeShape p;
  p.rotation = rotation_from_euler_deg(30, 0, 0);  // subject turns to their left: left side turns away
  p.translation_mm = Eigen::Vector3d(0, 0, 1200);
  const Landmarks2d s0 = project_landmarks(m, Eigen::VectorXd(), PinholeCamera{}, p);
  p.displacement(0, 5) = 2.5;
  const Landmarks2d s1 = project_landmarks(m, Eigen::VectorXd(), PinholeCamera{}, p);
  EXPECT_NEAR(s1(0, 5) - s0(0, 5), 2.5, 1e-12);
  const double right_span = (s0.col(0) - s0.col(8)).norm(), left_span = (s0.col(16) - s0.col(8)).norm();
  EXPECT_LT(left_span, right_span);
}

TEST(DdeShape, ContourFractionsInvertThePoseRule) {
  const FaceModel& m = committed_model();
  std::mt19937 rng(3);
  const DdeShape p = random_shape(rng);
  const ContourParams c = contour_from_pose(m, Eigen::VectorXd(), PinholeCamera{}, p);
  const auto f = contour_fractions_of(m, Eigen::VectorXd(), PinholeCamera{}, p, c);
  for (int k = 0; k < kNumJawLandmarks; ++k)
    if (k != kChinLandmark) {
      EXPECT_NEAR(f[size_t(k)], m.contour_fractions()[size_t(k)], 1e-9) << k;
    }
}

}  // namespace
}  // namespace facet::tracker
