// Fitter: synthetic round trips (with and without noise), D, determinism, DEM, .fits files.
#include <atomic>
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <random>

#include "model/fits_file.h"
#include "facet/tracker/fitter.h"
#include "model_fixture.h"
#include "test_data.h"

namespace facet::tracker {
namespace {

using test::committed_model;

struct Synthetic {
  Eigen::VectorXd u;
  DdeShape shape;
  Landmarks2d points;
};

// Distance between two landmark sets after the best uniform scale of `fit` (size is ambiguous with depth).
double shape_error(const Eigen::VectorXd& fit, const Eigen::VectorXd& truth) {
  const double s = fit.dot(truth) / fit.squaredNorm();
  return (s * fit - truth).norm();
}

double rotation_error_deg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a.transpose() * b).angle() * 180 / M_PI;
}

Synthetic make_face(std::mt19937& rng, double noise_px) {
  const FaceModel& m = committed_model();
  std::uniform_real_distribution<double> U(-1, 1);
  std::normal_distribution<double> N(0, 1);
  Synthetic s;
  s.u.resize(m.num_identity());
  for (int i = 0; i < s.u.size(); ++i) s.u[i] = 0.7 * N(rng);
  s.shape.rotation = rotation_from_euler_deg(25 * U(rng), 15 * U(rng), 10 * U(rng));
  s.shape.translation_mm = Eigen::Vector3d(15 * U(rng), 15 * U(rng), 1200 + 100 * U(rng));
  // A few clearly visible expressions.
  for (const char* n : {"jawOpen", "mouthSmile_L", "mouthSmile_R", "browDown_L", "browDown_R", "eyeBlink_L"})
    if (U(rng) > 0.2) s.shape.expression[ict_index(n)] = 0.5 + 0.4 * U(rng);
  s.points = project_landmarks(m, s.u, PinholeCamera{}, s.shape);
  for (int k = 0; k < kNumLandmarks; ++k)
    for (int c = 0; c < 2; ++c) s.points(c, k) += noise_px * N(rng);
  return s;
}

TEST(Fitter, SyntheticRoundTripWithoutNoise) {
  const FaceModel& m = committed_model();
  std::mt19937 rng(11);
  FitOptions opt;
  opt.lambda_identity = 0.05;  // exact data: weak priors
  opt.lambda_expression = 0.5;
  for (int t = 0; t < 4; ++t) {
    const Synthetic s = make_face(rng, 0.0);
    auto r = fit_image(m, FitObservation{s.points, PinholeCamera{}}, opt);
    ASSERT_TRUE(r) << r.error().to_string();
    EXPECT_TRUE(r->converged);
    const ImageFit& f = r->images[0];
    EXPECT_LT(f.nme_sliding, 0.6) << t;
    EXPECT_LT(f.nme_3d, 1.2) << t;
    EXPECT_LT(rotation_error_deg(f.shape.rotation, s.shape.rotation), 3.5) << t;
    EXPECT_NEAR(f.shape.translation_mm.z(), s.shape.translation_mm.z(), 0.06 * s.shape.translation_mm.z()) << t;
    const int jo = ict_index("jawOpen");
    EXPECT_NEAR(f.shape.expression[jo], s.shape.expression[jo], 0.15) << t;
  }
}

TEST(Fitter, SyntheticRoundTripWithNoise) {
  const FaceModel& m = committed_model();
  std::mt19937 rng(12);
  for (int t = 0; t < 4; ++t) {
    const Synthetic s = make_face(rng, 1.0);  // 1 px ≈ 1.3 % of a 75 px eye distance
    auto r = fit_image(m, FitObservation{s.points, PinholeCamera{}}, FitOptions{});
    ASSERT_TRUE(r);
    EXPECT_TRUE(r->converged);
    const ImageFit& f = r->images[0];
    EXPECT_LT(f.nme_sliding, 2.0) << t;
    EXPECT_LT(rotation_error_deg(f.shape.rotation, s.shape.rotation), 5.0) << t;
    const int jo = ict_index("jawOpen");
    EXPECT_NEAR(f.shape.expression[jo], s.shape.expression[jo], 0.3) << t;
    EXPECT_LT(r->identity.squaredNorm(), 3.0 * m.num_identity());  // the prior keeps u plausible
  }
}

TEST(Fitter, DisplacementReproducesObservationAndIsDeterministic) {
  const FaceModel& m = committed_model();
  std::mt19937 rng(13);
  const Synthetic s = make_face(rng, 1.5);
  auto a = fit_image(m, FitObservation{s.points, PinholeCamera{}});
  auto b = fit_image(m, FitObservation{s.points, PinholeCamera{}});
  ASSERT_TRUE(a && b);
  const Landmarks2d back = project_landmarks(m, a->identity, PinholeCamera{}, a->images[0].shape);
  EXPECT_LT((back - s.points).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_EQ(a->identity, b->identity);
  EXPECT_EQ(a->images[0].shape.expression, b->images[0].shape.expression);
  EXPECT_EQ(a->iterations, b->iterations);
}

TEST(Fitter, RobustToBadStartAndRejectsDegenerateInput) {
  const FaceModel& m = committed_model();
  std::mt19937 rng(14);
  Synthetic s = make_face(rng, 0.5);
  // Big in-plane rotation: the closed-form init must still find it.
  DdeShape p = s.shape;
  p.rotation = Eigen::AngleAxisd(1.2, Eigen::Vector3d::UnitZ()).toRotationMatrix() * p.rotation;
  p.translation_mm = Eigen::Vector3d(0, 0, 1200);
  const Landmarks2d pts = project_landmarks(m, s.u, PinholeCamera{}, p);
  auto r = fit_image(m, FitObservation{pts, PinholeCamera{}});
  ASSERT_TRUE(r);
  EXPECT_LT(rotation_error_deg(r->images[0].shape.rotation, p.rotation), 5.0);
  EXPECT_LT(r->images[0].nme_sliding, 2.0);
  Landmarks2d bad = Landmarks2d::Zero();
  EXPECT_FALSE(fit_image(m, FitObservation{bad, PinholeCamera{}}));
  bad = pts;
  bad(0, 3) = std::nan("");
  EXPECT_FALSE(fit_image(m, FitObservation{bad, PinholeCamera{}}));
}

TEST(Fitter, SubjectFitSharesIdentity) {
  const FaceModel& m = committed_model();
  std::mt19937 rng(15);
  const Synthetic s0 = make_face(rng, 0.3);
  std::vector<FitObservation> obs;
  for (int i = 0; i < 3; ++i) {
    DdeShape p = s0.shape;
    p.rotation = rotation_from_euler_deg(-20 + 20 * i, 5 * i, 0);
    p.expression.setZero();
    p.expression[ict_index("jawOpen")] = 0.3 * i;
    obs.push_back({project_landmarks(m, s0.u, PinholeCamera{}, p), PinholeCamera{}});
  }
  FitOptions opt;
  opt.lambda_identity = 0.5;
  auto r = fit_subject(m, obs, opt);
  ASSERT_TRUE(r);
  ASSERT_EQ(r->images.size(), 3u);
  for (const ImageFit& f : r->images) EXPECT_LT(f.nme_sliding, 0.8);
  // The shared identity explains the shape better than the mean face.
  const Eigen::VectorXd x_true = landmarks_3d(m, s0.u, ExpressionVector::Zero(), default_contour());
  const Eigen::VectorXd x_fit = landmarks_3d(m, r->identity, ExpressionVector::Zero(), default_contour());
  const Eigen::VectorXd x_mean = landmarks_3d(m, Eigen::VectorXd(), ExpressionVector::Zero(), default_contour());
  EXPECT_LT(shape_error(x_fit, x_true), 0.6 * shape_error(x_mean, x_true));
}

// FitOptions::expression_priors on fit_subject itself (the per-user fit's use: test_user_model.cpp):
// all-zero weights leave the fit as without priors; a strong prior pulls a weight the landmarks do
// not show to its target and one they show back toward 0, at the landmarks' expense.
TEST(Fitter, ExpressionPriorPullsTowardItsTarget) {
  const FaceModel& m = committed_model();
  std::mt19937 rng(21);
  const Synthetic s0 = make_face(rng, 0.0);
  const int jaw = ict_index("jawOpen"), smile = ict_index("mouthSmile_L");
  std::vector<FitObservation> obs;
  for (double open : {0.0, 0.7}) {
    DdeShape p = s0.shape;
    p.expression.setZero();
    p.expression[jaw] = open;
    obs.push_back({project_landmarks(m, s0.u, PinholeCamera{}, p), PinholeCamera{}});
  }
  FitOptions opt;
  auto plain = fit_subject(m, obs, opt);
  ASSERT_TRUE(plain) << plain.error().to_string();
  EXPECT_LT(plain->images[0].shape.expression[smile], 0.1);
  EXPECT_GT(plain->images[1].shape.expression[jaw], 0.5);

  std::vector<ExpressionPrior> priors(2);
  opt.expression_priors = priors;
  auto zero = fit_subject(m, obs, opt);
  ASSERT_TRUE(zero) << zero.error().to_string();
  for (size_t i = 0; i < 2; ++i)
    EXPECT_LT((zero->images[i].shape.expression - plain->images[i].shape.expression).cwiseAbs().maxCoeff(), 1e-9) << i;

  priors[0].target[smile] = 0.8, priors[0].weight[smile] = 1e6;  // asked, not shown
  priors[1].weight[jaw] = 1e6;                                  // shown, toward the neutral face
  opt.expression_priors = priors;
  auto pulled = fit_subject(m, obs, opt);
  ASSERT_TRUE(pulled) << pulled.error().to_string();
  EXPECT_NEAR(pulled->images[0].shape.expression[smile], 0.8, 0.05);
  EXPECT_LT(pulled->images[1].shape.expression[jaw], 0.05);
  EXPECT_GT(pulled->images[1].nme_sliding, plain->images[1].nme_sliding);  // the landmarks disagree
}

TEST(Dem, FramesJoinOnExpressionChangeAndUpdateAdapts) {
  const FaceModel& m = committed_model();
  std::mt19937 rng(16);
  const Synthetic s0 = make_face(rng, 0.0);
  DemOptions opt;
  opt.adapt_focal = false;
  DemAdapter dem(m, opt, PinholeCamera{});
  DdeShape p = s0.shape;
  p.expression.setZero();
  auto frame = [&](double jaw, double yaw) {
    p.expression[ict_index("jawOpen")] = jaw;
    p.rotation = rotation_from_euler_deg(yaw, 0, 0);
    return project_landmarks(m, s0.u, PinholeCamera{}, p);
  };
  EXPECT_TRUE(dem.offer(frame(0.0, -15), p));
  EXPECT_FALSE(dem.offer(frame(0.1, 0), p));  // too similar an expression
  EXPECT_TRUE(dem.offer(frame(0.6, 15), p));
  EXPECT_EQ(dem.num_frames(), 2);
  auto e = dem.update();
  ASSERT_TRUE(e);
  const Eigen::VectorXd x_true = landmarks_3d(m, s0.u, ExpressionVector::Zero(), default_contour());
  const Eigen::VectorXd x_fit = landmarks_3d(m, dem.identity(), ExpressionVector::Zero(), default_contour());
  const Eigen::VectorXd x_mean = landmarks_3d(m, Eigen::VectorXd(), ExpressionVector::Zero(), default_contour());
  EXPECT_LT(shape_error(x_fit, x_true), shape_error(x_mean, x_true));
  DemAdapter empty(m, opt, PinholeCamera{});
  EXPECT_FALSE(empty.update());
}

// Offers three views of s0 at 600 mm (yaw −25/0/25°, jaw 0/0.4/0.8) seen by a 500 px camera.
void offer_three_views(const FaceModel& m, const Synthetic& s0, DemAdapter& dem) {
  DdeShape p = s0.shape;
  p.translation_mm.z() = 600;
  for (int i = 0; i < 3; ++i) {
    p.rotation = rotation_from_euler_deg(-25 + 25 * i, 0, 0);
    p.expression.setZero();
    p.expression[ict_index("jawOpen")] = 0.4 * i;
    ASSERT_TRUE(dem.offer(project_landmarks(m, s0.u, PinholeCamera{500, 256, 256}, p), p));
  }
}

// Also: a cancelled solve (the tracker destroyed while its worker solves) fails with ECANCELED
// and leaves u and f as they were.
TEST(Dem, FocalSearchStaysInBoundsAndLowersEnergy) {
  const FaceModel& m = committed_model();
  std::mt19937 rng(17);
  const Synthetic s0 = make_face(rng, 0.0);
  DemOptions opt;
  DemAdapter dem(m, opt, PinholeCamera{3000, 256, 256});
  offer_three_views(m, s0, dem);
  ASSERT_EQ(dem.num_frames(), 3);
  const std::atomic<bool> cancelled{true};
  const auto c = dem.update(&cancelled);
  ASSERT_FALSE(c);
  EXPECT_EQ(c.error().code, ECANCELED);
  EXPECT_EQ(dem.focal_px(), 3000);
  EXPECT_EQ(dem.identity().squaredNorm(), 0);
  const std::atomic<bool> running{false};
  auto e = dem.update(&running);
  ASSERT_TRUE(e);
  EXPECT_GE(dem.focal_px(), opt.min_focal_px);
  EXPECT_LE(dem.focal_px(), opt.max_focal_px);
  EXPECT_LT(dem.focal_px(), 3000);  // moved toward the true, shorter focal length
}

TEST(FitsFile, RoundTripAndCorruption) {
  const FaceModel& m = committed_model();
  std::mt19937 rng(18);
  const Synthetic s = make_face(rng, 1.0);
  auto r = fit_image(m, FitObservation{s.points, PinholeCamera{}});
  ASSERT_TRUE(r);
  FitRecord rec;
  rec.name = "synthetic_1";
  rec.camera = PinholeCamera{};
  rec.shape = r->images[0].shape;
  rec.identity = r->identity;
  rec.contour = r->images[0].contour;
  rec.nme_3d = float(r->images[0].nme_3d);
  rec.converged = true;
  rec.iterations = 42;
  const std::string path = facet::test::scratch_dir("fits") + "/a.fits";
  ASSERT_TRUE(write_fits(path, {rec, rec}));
  auto back = read_fits(path);
  ASSERT_TRUE(back) << back.error().to_string();
  ASSERT_EQ(back->size(), 2u);
  const FitRecord& b = (*back)[1];
  EXPECT_EQ(b.name, "synthetic_1");
  EXPECT_EQ(b.iterations, 42u);
  EXPECT_TRUE(b.converged);
  EXPECT_LT((b.shape.expression - rec.shape.expression).cwiseAbs().maxCoeff(), 1e-6);
  // P + D from the file reproduces the observation to float rounding.
  const Landmarks2d pts = project_landmarks(m, b.identity, b.camera, b.shape);
  EXPECT_LT((pts - s.points).cwiseAbs().maxCoeff(), 0.05);

  std::ifstream f(path, std::ios::binary);
  std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  for (size_t n : {size_t(0), size_t(10), bytes.size() - 1})
    EXPECT_FALSE(parse_fits(std::span<const uint8_t>(bytes.data(), n)));
  bytes[40] ^= 1;
  auto bad = parse_fits(bytes, "x.fits");
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("x.fits"), std::string::npos);
}

TEST(Crc32, KnownValue) {
  const std::string s = "123456789";
  EXPECT_EQ(crc32(std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(s.data()), s.size())), 0xCBF43926u);
}

}  // namespace
}  // namespace facet::tracker
