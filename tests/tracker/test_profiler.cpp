// Face profiling: synthetic pose-to-pose, round trip, mirror symmetry, bad fits.
#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>

#include "facet/tracker/dde_shape.h"
#include "facet/tracker/fitter.h"
#include "facet/tracker/shape_space.h"
#include "model_fixture.h"
#include "test_data.h"
#include "train/face_set.h"
#include "train/profiler.h"

namespace facet::tracker {
namespace {

using test::committed_model;
using train::FitCheck;
using train::Profiler;
using train::ViewOffset;

const Profiler& profiler() {
  static const Profiler p(committed_model());
  return p;
}

FitRecord fit_points(const std::string& name, const Landmarks2d& pts, const PinholeCamera& cam = {}) {
  auto r = fit_image(committed_model(), FitObservation{pts, cam});
  EXPECT_TRUE(r.has_value());
  return fit_record(name, cam, *r);
}

// A model face at a known pose: identity drawn from the prior (scaled down), a mild smile, D = 0.
FitRecord synthetic_truth(double yaw, double pitch, double roll) {
  const FaceModel& m = committed_model();
  std::mt19937 rng(7);
  std::normal_distribution<double> n01(0, 1);
  FitRecord rec;
  rec.name = "synthetic";
  rec.identity = Eigen::VectorXd(m.num_identity());
  for (int i = 0; i < m.num_identity(); ++i) rec.identity[i] = 0.5 * n01(rng);
  rec.shape.expression[ict_index("mouthSmile_L")] = 0.4;
  rec.shape.expression[ict_index("mouthSmile_R")] = 0.4;
  rec.shape.rotation = rotation_from_euler_deg(yaw, pitch, roll);
  rec.shape.translation_mm = Eigen::Vector3d(0, 10, 1500);
  rec.contour = contour_from_pose(m, rec.identity, rec.camera, rec.shape);
  rec.converged = true;
  return rec;
}

// The same head rotated about the profiler's head centre (the definition of a view).
FitRecord rotated_truth(const FitRecord& a, double yaw, double pitch, double roll) {
  FitRecord b = a;
  const Eigen::Vector3d c = profiler().head_centre();
  b.shape.rotation = rotation_from_euler_deg(yaw, pitch, roll);
  b.shape.translation_mm = a.shape.translation_mm + (a.shape.rotation - b.shape.rotation) * c;
  b.contour = contour_from_pose(committed_model(), b.identity, b.camera, b.shape);
  return b;
}

double mean_point_error_px(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) { return (a - b).colwise().norm().mean(); }

// Mean absolute grey difference over pixels where `valid` is set.
double mean_abs_diff(const cv::Mat& a, const cv::Mat& b, const cv::Mat& valid, int* count = nullptr) {
  cv::Mat ga, gb;
  cv::cvtColor(a, ga, cv::COLOR_BGR2GRAY);
  cv::cvtColor(b, gb, cv::COLOR_BGR2GRAY);
  double s = 0;
  int n = 0;
  for (int y = 0; y < a.rows; ++y)
    for (int x = 0; x < a.cols; ++x)
      if (valid.at<uint8_t>(y, x)) s += std::abs(int(ga.at<uint8_t>(y, x)) - int(gb.at<uint8_t>(y, x))), ++n;
  if (count) *count = n;
  return n ? s / n : 1e9;
}

// Pixels of the face (inside the landmarks' hull, grown a little) away from filled regions.
cv::Mat face_mask(const Landmarks2d& pts, const cv::Mat& filled, int w, int h) {
  std::vector<cv::Point> p, hull;
  for (int k = 0; k < kNumLandmarks; ++k) p.emplace_back(int(std::lround(pts(0, k))), int(std::lround(pts(1, k))));
  cv::convexHull(p, hull);
  cv::Mat m = cv::Mat::zeros(h, w, CV_8U);
  cv::fillConvexPoly(m, hull, cv::Scalar(255));
  cv::Mat grown;
  cv::dilate(filled, grown, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(7, 7)));
  m.setTo(0, grown);
  return m;
}

// Training face i of faces-300w/train: its annotated points into `pts`, its image returned.
cv::Mat load_train_face(const train::FaceSet& set, size_t i, Landmarks2d& pts) {
  for (int k = 0; k < kNumLandmarks; ++k) pts.col(k) = Eigen::Vector2d(set.landmarks[i][2 * k], set.landmarks[i][2 * k + 1]);
  return cv::imread(facet::test::data_dir() + "/faces-300w/train/images/" + set.names[i] + ".jpg");
}

// A model face at yaw 10° profiled to yaw 35°, pitch −8°, roll 6° gives that pose's landmarks
// (NME < 1.5 %, measured 0.94 %: the fit re-estimates u and e from 68 points; exact with the true
// u and e), and its pixels match the model rendered directly at that pose (mean < 3 grey levels,
// measured 0.9).
TEST(Profiler, SyntheticFaceToKnownPose) {
  const FaceModel& m = committed_model();
  const FitRecord a = synthetic_truth(10, 4, 0);
  const cv::Mat img_a = profiler().render_synthetic(a);
  const Landmarks2d pts_a = project_landmarks(m, a.identity, a.camera, a.shape);
  const FitRecord fitted = fit_points("synthetic", pts_a);
  ASSERT_EQ(train::check_fit(fitted), FitCheck::kOk);

  const ViewOffset off{25, -12, 6};
  auto v = profiler().render(img_a, fitted, off);
  ASSERT_TRUE(v.has_value()) << v.error().to_string();
  const FitRecord b = rotated_truth(a, 35, -8, 6);
  const Landmarks2d pts_b = project_landmarks(m, b.identity, b.camera, b.shape);
  const double eye = (pts_b.col(36) - pts_b.col(45)).norm();
  // Tolerance: the fit's own residual (identity and expression are re-estimated from 68 points).
  EXPECT_LT(nme_percent(pts_b, v->landmarks), 1.5) << "eye distance " << eye << " px";
  // With the true (u, e) instead of the fit, the view's landmarks are the pose's to rounding.
  EXPECT_LT(mean_point_error_px(pts_b, profiler().view_landmarks(a, off)), 1e-6);
  // Jaw points re-slid: the turned-away side's contour moves inward with the silhouette.
  EXPECT_LT(mean_point_error_px(pts_b.leftCols<17>(), v->landmarks.leftCols<17>()), 0.02 * eye);
  // And they did move: the view is not the source.
  EXPECT_GT(mean_point_error_px(pts_a, v->landmarks), 0.1 * eye);

  const cv::Mat img_b = profiler().render_synthetic(b);
  int n = 0;
  const double err = mean_abs_diff(v->image, img_b, face_mask(pts_b, v->filled, img_b.cols, img_b.rows), &n);
  EXPECT_GT(n, 2000);
  EXPECT_LT(err, 3.0);  // grey levels of a texture spanning ~120 levels
  std::printf("synthetic: NME %.3f%%, jaw %.3f px, mean abs grey error %.2f over %d px\n", nme_percent(pts_b, v->landmarks),
              mean_point_error_px(pts_b.leftCols<17>(), v->landmarks.leftCols<17>()), err, n);
}

// +θ then −θ: landmarks back within 0.05 px (measured ≤ 0.02), pixels within a mean of 4 grey
// levels (measured 1.6–2.5: two bilinear resamplings) on the face inside the landmark hull, away
// (3 px) from the disoccluded regions of either step.
TEST(Profiler, RoundTripReturnsTheOriginal) {
  FACET_REQUIRE_DATA("faces-300w/train/landmarks.tsv");
  auto set = train::load_face_set(facet::test::data_dir() + "/faces-300w/train", false);
  ASSERT_TRUE(set.has_value());
  for (size_t i : {size_t(0), size_t(101), size_t(555)}) {
    Landmarks2d pts;
    const cv::Mat img = load_train_face(*set, i, pts);
    ASSERT_FALSE(img.empty());
    const FitRecord fit = fit_points(set->names[i], pts);
    if (train::check_fit(fit) != FitCheck::kOk) continue;
    // The fit reproduces the annotation (D stored), so the profiler's landmarks at offset 0 do too.
    EXPECT_LT(mean_point_error_px(pts, profiler().view_landmarks(fit, {})), 0.01);  // first-order lifting of D
    const ViewOffset there{20, 8, -5}, back{-20, -8, 5};
    auto v1 = profiler().render(img, fit, there);
    ASSERT_TRUE(v1.has_value());
    auto v2 = profiler().render(v1->image, v1->fit, back);
    ASSERT_TRUE(v2.has_value());
    EXPECT_LT((v2->landmarks - pts).colwise().norm().maxCoeff(), 0.05) << set->names[i];
    EXPECT_GT(mean_point_error_px(v1->landmarks, pts), 3.0) << "the view must differ from the source";
    // Regions filled in the first view and carried back are filled too: warp the first mask back.
    cv::Mat f1_bgr, f1_back;
    cv::cvtColor(v1->filled, f1_bgr, cv::COLOR_GRAY2BGR);
    auto mb = profiler().render(f1_bgr, v1->fit, back);
    ASSERT_TRUE(mb.has_value());
    cv::cvtColor(mb->image, f1_back, cv::COLOR_BGR2GRAY);
    cv::Mat either = (f1_back > 0) | v2->filled;
    int n = 0;
    const double err = mean_abs_diff(v2->image, img, face_mask(pts, either, img.cols, img.rows), &n);
    EXPECT_GT(n, 3000) << set->names[i];
    EXPECT_LT(err, 4.0) << set->names[i];
    std::printf("round trip %s: max point error %.3f px, mean abs grey error %.2f over %d px\n", set->names[i].c_str(),
                (v2->landmarks - pts).colwise().norm().maxCoeff(), err, n);
  }
}

// Profiling the mirrored face by −θ equals mirroring the face profiled by +θ (each side fitted
// on its own: identity is not mirror-symmetric in the model, so the tolerance is the fit's:
// NME < 0.3 %, measured 0.06 %; mean grey difference < 1.5, measured 0.16).
TEST(Profiler, MirrorSymmetry) {
  FACET_REQUIRE_DATA("faces-300w/train/landmarks.tsv");
  auto set = train::load_face_set(facet::test::data_dir() + "/faces-300w/train", false);
  ASSERT_TRUE(set.has_value());
  const size_t i = 42;
  Landmarks2d pts, mpts;
  const cv::Mat img = load_train_face(*set, i, pts);
  ASSERT_FALSE(img.empty());
  std::vector<float> mp(2 * kNumLandmarks);
  mirror_landmarks(set->landmarks[i], img.cols, mp);
  for (int k = 0; k < kNumLandmarks; ++k) mpts.col(k) = Eigen::Vector2d(mp[2 * k], mp[2 * k + 1]);
  cv::Mat mimg;
  cv::flip(img, mimg, 1);
  const FitRecord fit = fit_points("a", pts), mfit = fit_points("b", mpts);
  ASSERT_EQ(train::check_fit(fit), FitCheck::kOk);
  ASSERT_EQ(train::check_fit(mfit), FitCheck::kOk);
  auto v = profiler().render(img, fit, {25, 5, 4});
  auto mv = profiler().render(mimg, mfit, {-25, 5, -4});
  ASSERT_TRUE(v.has_value() && mv.has_value());
  // Mirror the +θ view back and compare.
  Landmarks2d back;
  std::vector<float> in(v->landmarks.data(), v->landmarks.data() + 2 * kNumLandmarks), out(2 * kNumLandmarks);
  mirror_landmarks(in, img.cols, out);
  for (int k = 0; k < kNumLandmarks; ++k) back.col(k) = Eigen::Vector2d(out[2 * k], out[2 * k + 1]);
  EXPECT_LT(nme_percent(back, mv->landmarks), 0.3);
  cv::Mat vflip, ffl;
  cv::flip(v->image, vflip, 1);
  cv::flip(v->filled, ffl, 1);
  int n = 0;
  const double err = mean_abs_diff(vflip, mv->image, face_mask(back, ffl | mv->filled, img.cols, img.rows), &n);
  EXPECT_GT(n, 3000);
  EXPECT_LT(err, 1.5);
  std::printf("mirror: NME %.3f%%, mean abs grey error %.2f over %d px\n", nme_percent(back, mv->landmarks), err, n);
}

// Another face shape (ViewChange::identity): the jaw moves to the new identity's landmarks, and
// what lies just outside the jaw moves with it instead of the old outline staying behind; a round
// trip back to the own identity returns the landmarks and the face's pixels. The ring 4 and 8 px
// outside the jaw (points 2-14, along their outward normals): the view's grey levels on its new
// ring against the source's on the old one, summed over the faces, < 0.7 x the difference a
// background left in place would show (the source at the new ring); measured 0.58, and 0.90 with
// the sheet left in place. Round trip: landmarks < 0.05 px, face pixels within a mean of 4 grey
// levels away from filled regions.
TEST(Profiler, IdentityViewsMoveTheJawAndItsSurroundings) {
  FACET_REQUIRE_DATA("faces-300w/train/landmarks.tsv");
  auto set = train::load_face_set(facet::test::data_dir() + "/faces-300w/train", false);
  ASSERT_TRUE(set.has_value());
  // The 3×3 mean grey level around a point.
  auto grey_at = [](const cv::Mat& g, const Eigen::Vector2d& p) {
    double s = 0;
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        const int x = std::clamp(int(std::lround(p.x())) + dx, 0, g.cols - 1);
        const int y = std::clamp(int(std::lround(p.y())) + dy, 0, g.rows - 1);
        s += g.at<uint8_t>(y, x);
      }
    return s / 9;
  };
  // Points 4 and 8 px outside the jaw: along the normal of the jaw polyline, away from the nose tip.
  auto ring = [](const Landmarks2d& p) {
    std::vector<Eigen::Vector2d> r;
    for (int k = 2; k <= 14; ++k) {
      const Eigen::Vector2d t = (p.col(k + 1) - p.col(k - 1)).normalized();
      Eigen::Vector2d nrm(-t.y(), t.x());
      if (nrm.dot(p.col(k) - p.col(30)) < 0) nrm = -nrm;
      for (double d : {4.0, 8.0}) r.push_back(p.col(k) + d * nrm);
    }
    return r;
  };
  Landmarks2d donor_pts;
  load_train_face(*set, 300, donor_pts);
  const FitRecord donor = fit_points("donor", donor_pts);
  ASSERT_EQ(train::check_fit(donor), FitCheck::kOk);
  int tested = 0;
  double carried_all = 0, left_behind_all = 0;
  for (size_t i : {size_t(42), size_t(101), size_t(555)}) {  // jaws in view (face 0 eats from a bag)
    Landmarks2d pts;
    const cv::Mat img = load_train_face(*set, i, pts);
    ASSERT_FALSE(img.empty());
    const FitRecord fit = fit_points(set->names[i], pts);
    if (train::check_fit(fit) != FitCheck::kOk) continue;
    train::ViewChange c;
    c.identity = fit.identity + 0.8 * (donor.identity - fit.identity);
    auto v = profiler().render_changes(img, fit, {&c, 1});
    ASSERT_TRUE(v.has_value()) << v.error().to_string();
    const train::ProfiledView& view = v->front();
    EXPECT_LT(mean_point_error_px(view.landmarks, profiler().view_landmarks(view.fit, {})), 0.01);
    const double jaw_move = mean_point_error_px(view.landmarks.leftCols<17>(), pts.leftCols<17>());
    EXPECT_GT(jaw_move, 2.0) << set->names[i] << ": the identity change must move the jaw";
    cv::Mat g_src, g_view;
    cv::cvtColor(img, g_src, cv::COLOR_BGR2GRAY);
    cv::cvtColor(view.image, g_view, cv::COLOR_BGR2GRAY);
    const auto old_ring = ring(pts), new_ring = ring(view.landmarks);
    double carried = 0, left_behind = 0;
    for (size_t k = 0; k < old_ring.size(); ++k) {
      carried += std::fabs(grey_at(g_view, new_ring[k]) - grey_at(g_src, old_ring[k])) / double(old_ring.size());
      left_behind += std::fabs(grey_at(g_src, new_ring[k]) - grey_at(g_src, old_ring[k])) / double(old_ring.size());
    }
    carried_all += carried, left_behind_all += left_behind;
    // And back to the own identity.
    train::ViewChange back;
    back.identity = fit.identity;
    auto b = profiler().render_changes(view.image, view.fit, {&back, 1});
    ASSERT_TRUE(b.has_value());
    EXPECT_LT((b->front().landmarks - pts).colwise().norm().maxCoeff(), 0.05) << set->names[i];
    int n = 0;
    const double err = mean_abs_diff(b->front().image, img, face_mask(pts, view.filled | b->front().filled, img.cols, img.rows), &n);
    EXPECT_GT(n, 3000) << set->names[i];
    EXPECT_LT(err, 4.0) << set->names[i];
    std::printf("identity %s: jaw moved %.2f px; ring grey difference carried %.1f, left behind %.1f; "
                "round trip %.3f px, mean abs grey error %.2f over %d px\n",
                set->names[i].c_str(), jaw_move, carried, left_behind, (b->front().landmarks - pts).colwise().norm().maxCoeff(),
                err, n);
    ++tested;
  }
  EXPECT_GE(tested, 2);
  EXPECT_LT(carried_all, 0.7 * left_behind_all);
}

TEST(Profiler, BadFitsAreRefused) {
  FitRecord ok = synthetic_truth(0, 0, 0);
  EXPECT_EQ(train::check_fit(ok), FitCheck::kOk);
  FitRecord nc = ok;
  nc.converged = false;
  EXPECT_EQ(train::check_fit(nc), FitCheck::kNotConverged);
  FitRecord wild = ok;
  wild.identity.setConstant(2.0);  // |u|² = 4K: far outside the prior
  EXPECT_EQ(train::check_fit(wild), FitCheck::kImplausibleIdentity);
  FitRecord poor = ok;
  poor.nme_3d = 12;
  EXPECT_EQ(train::check_fit(poor), FitCheck::kPoorFit);
  const cv::Mat img = profiler().render_synthetic(ok);
  EXPECT_TRUE(profiler().render(img, ok, {15, 0, 0}).has_value());
  EXPECT_FALSE(profiler().render(img, nc, {15, 0, 0}).has_value());
  EXPECT_FALSE(profiler().render(img, wild, {15, 0, 0}).has_value());
  // And a wrong image size is an error, not a crash.
  EXPECT_FALSE(profiler().render(cv::Mat(100, 100, CV_8UC3), ok, {15, 0, 0}).has_value());
}

// Same seed, same views; and every kept view respects the caps.
TEST(Profiler, ViewChoiceIsDeterministicAndCapped) {
  const FitRecord a = synthetic_truth(30, 0, 0);
  std::mt19937_64 r1(5), r2(5);
  const auto v1 = train::choose_views(a, {}, r1), v2 = train::choose_views(a, {}, r2);
  ASSERT_EQ(v1.size(), train::nominal_views().size());
  int kept = 0;
  for (size_t i = 0; i < v1.size(); ++i) {
    ASSERT_EQ(v1[i].has_value(), v2[i].has_value());
    if (!v1[i]) continue;
    ++kept;
    EXPECT_EQ(v1[i]->yaw, v2[i]->yaw);
    EXPECT_EQ(v1[i]->roll, v2[i]->roll);
    EXPECT_LE(std::fabs(30 + v1[i]->yaw), 45.0 + 1e-9);
  }
  EXPECT_EQ(kept, 5);  // +30 from a 30° face would reach 60°: left out
}

// Expression views: deterministic for a seed; the donor's expression in about half the draws, the
// eyes closed (to 0.4–1) in about 60 %, both eyes in 60 % of those and each side alone in 20 %.
TEST(Profiler, ExpressionViewsCloseTheEyesAsStated) {
  ExpressionVector own = ExpressionVector::Zero(), donor = ExpressionVector::Zero();
  own(ict_index("mouthSmile_L")) = 0.3;
  donor(ict_index("jawOpen")) = 0.7;
  const int l = ict_index("eyeBlink_L"), r = ict_index("eyeBlink_R");
  std::mt19937_64 g1(9), g2(9);
  const int n = 4000;
  int donors = 0, closed = 0, both = 0, left_only = 0, right_only = 0;
  for (int i = 0; i < n; ++i) {
    const ExpressionVector e = train::expression_view(own, donor, g1);
    ASSERT_EQ(e, train::expression_view(own, donor, g2)) << "draw " << i;
    ASSERT_GE(e.minCoeff(), 0.0);
    ASSERT_LE(e.maxCoeff(), 1.0);
    const bool from_donor = e(ict_index("jawOpen")) == 0.7;
    EXPECT_NE(from_donor, e(ict_index("mouthSmile_L")) == 0.3) << "one source, not both";
    donors += from_donor;
    for (int k : {l, r}) {
      if (e(k) > 0) {
        EXPECT_GE(e(k), 0.4);
      }
    }
    closed += e(l) > 0 || e(r) > 0;
    both += e(l) > 0 && e(r) > 0;
    left_only += e(l) > 0 && e(r) == 0;
    right_only += e(r) > 0 && e(l) == 0;
  }
  EXPECT_NEAR(double(donors) / n, 0.5, 0.03);
  EXPECT_NEAR(double(closed) / n, 0.6, 0.03);
  EXPECT_NEAR(double(both) / closed, 0.6, 0.03);
  EXPECT_NEAR(double(left_only) / closed, 0.2, 0.03);
  EXPECT_NEAR(double(right_only) / closed, 0.2, 0.03);
}

}  // namespace
}  // namespace facet::tracker
