// Gaze (tracker/runtime/internal/facet/tracker/gaze.h): the pupil locator on a drawn eye, the eye
// rotation's geometry, the eyeLook* signs and the blink hold; the per-eye blinks from the image.
#include "facet/tracker/gaze.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace facet::tracker {
namespace {

// A 200 × 120 grey image: skin 120, the eye opening (an ellipse through the six landmarks) sclera
// 210, an iris disc of radius `iris_r` at (ix, iy) grey 50 clipped to the opening.
struct DrawnEye {
  std::vector<uint8_t> px;
  Landmarks2d s = Landmarks2d::Zero();
  hal::LumaView view() const { return {px.data(), 200, 120, 200}; }
};

DrawnEye draw_eye(double ix, double iy, double half_height, double iris_r = 7) {
  DrawnEye d;
  d.px.assign(200 * 120, 120);
  const double cx = 100, cy = 60, a = 20;  // corners at cx ± a
  auto in_opening = [&](double x, double y) {
    const double u = (x - cx) / a, v = (y - cy) / half_height;
    return u * u + v * v <= 1;
  };
  for (int y = 0; y < 120; ++y)
    for (int x = 0; x < 200; ++x) {
      if (!in_opening(x, y)) continue;
      const bool iris = std::hypot(x - ix, y - iy) <= iris_r;
      d.px[size_t(y * 200 + x)] = iris ? 50 : 210;
    }
  // Right eye, iBUG 36–41: outer corner, upper lid ×2, inner corner, lower lid ×2 (image order).
  const double h = half_height * std::sqrt(1 - 0.25);  // the lid at ±a/2
  const double pts[6][2] = {{cx - a, cy}, {cx - a / 2, cy - h}, {cx + a / 2, cy - h},
                            {cx + a, cy}, {cx + a / 2, cy + h}, {cx - a / 2, cy + h}};
  for (int k = 0; k < 6; ++k) d.s.col(36 + k) = Eigen::Vector2d(pts[k][0], pts[k][1]);
  return d;
}

// The same eye closed: skin with the lash line (2 px, grey 40) between the corners, the landmarks
// still those of the open eye `half_height` (the cascade closes the tracked lids only partly).
DrawnEye draw_closed_eye(double half_height) {
  DrawnEye d = draw_eye(100, 60, half_height);
  d.px.assign(200 * 120, 120);
  for (int y = 0; y < 120; ++y)
    for (int x = 82; x <= 118; ++x)
      if (std::fabs(y - (60 + 2 * (1 - std::pow((x - 100) / 20.0, 2)))) <= 1) d.px[size_t(y * 200 + x)] = 40;
  return d;
}

// A frontal head in `cam` (mean identity, neutral) whose model right-eye corners sit on the drawn
// eye's: corner distance 40 px, midpoint (100, 60).
DdeShape frontal_on_drawn_eye(const FaceModel& model, const PinholeCamera& cam) {
  DdeShape shape;
  shape.rotation = rotation_from_euler_deg(0, 0, 0);
  const Eigen::VectorXd lm =
      model.landmarks(Eigen::VectorXd::Zero(model.num_identity()), Eigen::VectorXd::Zero(kNumIctExpressions));
  const Eigen::Vector3d c36 = lm.segment<3>(3 * 36), c39 = lm.segment<3>(3 * 39);
  const double z = cam.focal_px * (c39 - c36).head<2>().norm() / 40.0;
  shape.translation_mm = Eigen::Vector3d((100 - cam.cx()) * z / cam.focal_px, (60 - cam.cy()) * z / cam.focal_px, z) -
                         shape.rotation * (0.5 * (c36 + c39));
  return shape;
}

// The left eye's landmarks: a closed opening off the drawing (the image holds only the right eye).
Landmarks2d with_left_eye_closed(Landmarks2d s) {
  for (int k = 0; k < 6; ++k) s.col(42 + k) = Eigen::Vector2d(150 + k, 20);
  return s;
}

TEST(Gaze, PupilLocatorFindsTheIrisCentre) {
  PupilWorkspace ws;
  for (double dx : {-8.0, 0.0, 6.0}) {
    const DrawnEye d = draw_eye(100 + dx, 60, 9);
    const PupilFix f = locate_pupil(d.view(), d.s, 0, ws);
    ASSERT_TRUE(f.found) << dx;
    EXPECT_NEAR(f.px.x(), 100 + dx, 1.0) << dx;
    EXPECT_NEAR(f.px.y(), 60, 1.0) << dx;
  }
}

TEST(Gaze, ANarrowOpeningIsNotSearched) {
  PupilWorkspace ws;
  const DrawnEye d = draw_eye(100, 60, 1.5);  // aperture ≈ 0.065 of the corner distance
  const PupilFix f = locate_pupil(d.view(), d.s, 0, ws);
  EXPECT_FALSE(f.found);
  EXPECT_LT(f.aperture, kMinAperture);
  EXPECT_NEAR(f.px.x(), 100, 1e-9);  // the six landmarks' centre
}

// Corner distance 40 px for ≈ 30 mm: 4/3 px per mm.
constexpr double kDrawnPxPerMm = 40.0 / 30.0;

TEST(Blink, LidMeasuresSeparateAnOpenFromAClosedEye) {
  for (double dx : {-8.0, 0.0, 6.0}) {  // the iris anywhere in the opening
    const DrawnEye open = draw_eye(100 + dx, 60, 9);
    const DrawnEye closed = draw_closed_eye(9);
    const LidGap o = measure_lid_gap(open.view(), open.s, 0, kDrawnPxPerMm);
    const LidGap c = measure_lid_gap(closed.view(), closed.s, 0, kDrawnPxPerMm);
    ASSERT_TRUE(o.valid && c.valid) << dx;
    EXPECT_GT(o.vertical_edges, 2 * c.vertical_edges) << dx;  // the iris' sides vs the lash line
    EXPECT_GT(o.mm, 2.5 * c.mm) << dx;                        // the iris' height vs the line's
    EXPECT_NEAR(c.mm, 2 / kDrawnPxPerMm, 1.0) << dx;          // the line: 2 px
  }
  DrawnEye flat = draw_eye(100, 60, 9);
  flat.px.assign(200 * 120, 120);
  EXPECT_FALSE(measure_lid_gap(flat.view(), flat.s, 0, kDrawnPxPerMm).valid);
  const DrawnEye open = draw_eye(100, 60, 9);
  EXPECT_FALSE(measure_lid_gap(open.view(), open.s, 0, 40.0).valid);  // the band leaves the image
}

TEST(Blink, EachEyeIsReadAgainstItsOwnRest) {
  BlinkEstimator b;
  auto gap = [](double edges, double mm) {
    LidGap g;
    g.valid = true, g.vertical_edges = edges, g.mm = mm;
    return g;
  };
  // Two people's eyes in one: the right eye's open measures are twice the left's.
  for (int i = 0; i < 40; ++i) {
    EXPECT_EQ(b.update(0, gap(0.4, 8)), 0.0);
    EXPECT_EQ(b.update(1, gap(0.2, 4)), 0.0);
  }
  // A wink of the right eye: 1; the left, open, 0.
  EXPECT_EQ(b.update(0, gap(0.12, 2)), 1.0);
  EXPECT_EQ(b.update(1, gap(0.2, 4)), 0.0);
  // The left eye at the right eye's closed level is part open for it: its ratios are 0.6 (edges)
  // and 0.5 (mm).
  const double o = BlinkEstimator::kEdgesWeight * 0.6 + (1 - BlinkEstimator::kEdgesWeight) * 0.5;
  EXPECT_NEAR(b.update(1, gap(0.12, 2)), (BlinkEstimator::kOpen - o) / (BlinkEstimator::kOpen - BlinkEstimator::kClosed),
              1e-6);
  // Not measured: no value, and nothing learnt (the rest stays).
  EXPECT_TRUE(std::isnan(b.update(0, LidGap{})));
  EXPECT_EQ(b.update(0, gap(0.4, 8)), 0.0);
  b.reset();  // a new person: the first frame is its own rest
  EXPECT_EQ(b.update(0, gap(0.12, 2)), 0.0);
}

TEST(Gaze, EyeRotationInvertsTheProjection) {
  PinholeCamera cam{800, 640, 480};
  DdeShape shape;
  shape.rotation = rotation_from_euler_deg(14, -6, 4);
  shape.translation_mm = {20, -10, 550};
  const Eigen::Vector3d centre(31.9, 1.8, -1.7);
  const Eigen::Vector2d shift(1.5, -2.0);
  for (auto [yaw, pitch] : {std::pair{0.0, 0.0}, std::pair{20.0, -12.0}, std::pair{-25.0, 15.0}}) {
    const double y = yaw * M_PI / 180, p = pitch * M_PI / 180;
    const Eigen::Vector3d g(std::sin(y) * std::cos(p), std::sin(p), std::cos(y) * std::cos(p));
    const Eigen::Vector3d x = shape.rotation * (centre + kPupilRadiusMm * g) + shape.translation_mm;
    const Eigen::Vector2d px(cam.focal_px * x.x() / x.z() + cam.cx() + shift.x(), cam.focal_px * x.y() / x.z() + cam.cy() + shift.y());
    double got_yaw = 0, got_pitch = 0;
    EXPECT_TRUE(eye_rotation_deg(px, centre, shift, shape, cam, &got_yaw, &got_pitch));
    EXPECT_NEAR(got_yaw, yaw, 1e-6);
    EXPECT_NEAR(got_pitch, pitch, 1e-6);
  }
}

TEST(Gaze, EyeLookWeightsFollowArkitSides) {
  std::array<EyeGaze, 2> eyes{};
  eyes[0].yaw_deg = eyes[1].yaw_deg = 15;     // toward the subject's left
  eyes[0].pitch_deg = eyes[1].pitch_deg = -5;  // down
  std::array<float, kNumBlendshapes> w{};
  write_eye_look(eyes, w);
  auto at = [&](const char* n) { return w[size_t(arkit_index(n))]; };
  EXPECT_FLOAT_EQ(at("eyeLookInRight"), 0.5f);  // the right eye turns toward the nose
  EXPECT_FLOAT_EQ(at("eyeLookOutRight"), 0.0f);
  EXPECT_FLOAT_EQ(at("eyeLookOutLeft"), 0.5f);  // the left eye turns away from it
  EXPECT_FLOAT_EQ(at("eyeLookInLeft"), 0.0f);
  EXPECT_FLOAT_EQ(at("eyeLookDownLeft"), float(5 / kEyeLookFullPitchDeg));
  EXPECT_FLOAT_EQ(at("eyeLookUpRight"), 0.0f);
  eyes[0].yaw_deg = eyes[1].yaw_deg = -90;  // clamped
  write_eye_look(eyes, w);
  EXPECT_FLOAT_EQ(at("eyeLookOutRight"), 1.0f);
  EXPECT_FLOAT_EQ(at("eyeLookInLeft"), 1.0f);
}

// The estimator on a frontal face model with a drawn iris: turning the iris moves the yaw the right
// way; a closed eye (the refit's eyeBlink above the hold level) keeps the last rotation.
TEST(Gaze, EstimatorHoldsThroughABlink) {
  auto model = FaceModel::load(default_face_model_path());
  ASSERT_TRUE(model) << model.error().to_string();
  GazeEstimator est(*model);
  const DrawnEye open_left = draw_eye(94, 60, 9);  // the iris toward the image's left
  const PinholeCamera cam{1000, 200, 120};
  const DdeShape shape = frontal_on_drawn_eye(*model, cam);
  const Eigen::VectorXd u = Eigen::VectorXd::Zero(model->num_identity());
  const Landmarks2d s = with_left_eye_closed(open_left.s);
  const auto g1 = est.update(open_left.view(), s, shape, u, cam);
  EXPECT_TRUE(g1[0].seen);
  EXPECT_FALSE(g1[1].seen);
  // Facing the camera, the subject's left (+x, +yaw) is the image's right: an iris left of centre
  // looks toward the subject's right.
  EXPECT_LT(g1[0].yaw_deg, -5);
  EXPECT_FLOAT_EQ(g1[0].yaw_deg, g1[1].yaw_deg);  // both eyes move together
  DdeShape closed = shape;
  closed.expression[ict_index("eyeBlink_R")] = 0.9;
  const DrawnEye centred = draw_eye(106, 60, 9);
  const auto g2 = est.update(centred.view(), s, closed, u, cam);
  EXPECT_FALSE(g2[0].seen);
  EXPECT_FLOAT_EQ(g2[0].yaw_deg, g1[0].yaw_deg);  // held
  const auto g3 = est.update(centred.view(), s, shape, u, cam);
  EXPECT_TRUE(g3[0].seen);
  EXPECT_GT(g3[0].yaw_deg, g1[0].yaw_deg + 5);  // reopened: follows the iris again
  EXPECT_LT(est.blinks()[0], 0.1);
  EXPECT_TRUE(std::isnan(est.blinks()[1]));  // the left eye's band is flat skin: not measured

  // The image closes the eye while its landmarks and the refit stay open (the cascade's blink):
  // the image's eyeBlinkRight is written, the refit's eyeBlinkLeft stays, the gaze is held.
  for (int i = 0; i < 10; ++i) est.update(centred.view(), s, shape, u, cam);
  const DrawnEye shut = draw_closed_eye(9);
  const auto g4 = est.update(shut.view(), s, shape, u, cam);
  EXPECT_GT(est.blinks()[0], 0.85);
  EXPECT_FALSE(g4[0].seen);
  EXPECT_FLOAT_EQ(g4[0].yaw_deg, g3[0].yaw_deg);
  std::array<float, kNumBlendshapes> w{};
  w[size_t(arkit_index("eyeBlinkLeft"))] = 0.25f;  // the refit's
  est.write_blinks(w);
  EXPECT_FLOAT_EQ(w[size_t(arkit_index("eyeBlinkRight"))], float(est.blinks()[0]));
  EXPECT_FLOAT_EQ(w[size_t(arkit_index("eyeBlinkLeft"))], 0.25f);
  // A refit that reads more than the image keeps its value (a narrow eye the image cannot tell
  // from a closed one).
  const auto g5 = est.update(centred.view(), s, shape, u, cam);
  ASSERT_LT(est.blinks()[0], 0.5);
  EXPECT_TRUE(g5[0].seen);
  w[size_t(arkit_index("eyeBlinkRight"))] = 0.7f;
  est.write_blinks(w);
  EXPECT_FLOAT_EQ(w[size_t(arkit_index("eyeBlinkRight"))], 0.7f);
}

// The estimator's pitch is the eye rotation of the found pupil times kPitchGain (the locator's
// vertical compression, gaze.h); yaw is passed as found. One fresh estimator, one frame (no
// smoothing, no rest).
TEST(Gaze, PitchIsScaledByTheLocatorsVerticalGain) {
  auto model = FaceModel::load(default_face_model_path());
  ASSERT_TRUE(model) << model.error().to_string();
  GazeEstimator est(*model);
  const DrawnEye up = draw_eye(104, 57, 9);  // the iris above the opening's middle
  const PinholeCamera cam{1000, 200, 120};
  const DdeShape shape = frontal_on_drawn_eye(*model, cam);
  const Eigen::VectorXd u = Eigen::VectorXd::Zero(model->num_identity());
  const Landmarks2d s = with_left_eye_closed(up.s);
  PupilWorkspace ws;
  const PupilFix fix = locate_pupil(up.view(), s, 0, ws);
  ASSERT_TRUE(fix.found);
  const auto centre = EyeballModel(*model).centres(*model, u, shape.expression);
  double yaw = 0, pitch = 0;
  eye_rotation_deg(fix.px, centre[0], Eigen::Vector2d::Zero(), shape, cam, &yaw, &pitch);
  ASSERT_GT(pitch, 2);  // the drawn iris reads as looking up
  const auto g = est.update(up.view(), s, shape, u, cam);
  ASSERT_TRUE(g[0].seen);
  EXPECT_NEAR(g[0].pitch_deg, kPitchGain * pitch, 1e-3);
  EXPECT_NEAR(g[0].yaw_deg, yaw, 1e-3);
}

// Relative to rest: the rest starts from kRestPriorFrames frames at 0, so the first frame reads
// n0 / (1 + n0) of the measured rotation (not 0, as a plain running mean would), and a gaze held
// for long becomes the rest.
TEST(Gaze, TheRestStartsFromAPriorAtTheMeasuredRotation) {
  auto model = FaceModel::load(default_face_model_path());
  ASSERT_TRUE(model) << model.error().to_string();
  const PinholeCamera cam{1000, 200, 120};
  const DdeShape shape = frontal_on_drawn_eye(*model, cam);
  const Eigen::VectorXd u = Eigen::VectorXd::Zero(model->num_identity());
  const DrawnEye left = draw_eye(94, 60, 9);
  const Landmarks2d s = with_left_eye_closed(left.s);
  GazeEstimator raw(*model), rel(*model, true);
  const auto m = raw.update(left.view(), s, shape, u, cam)[0];
  ASSERT_LT(m.yaw_deg, -5);
  const double n0 = GazeEstimator::kRestPriorFrames;
  const auto g = rel.update(left.view(), s, shape, u, cam)[0];
  EXPECT_NEAR(g.yaw_deg, m.yaw_deg * n0 / (1 + n0), 1e-3);
  EXPECT_NEAR(g.pitch_deg, m.pitch_deg * n0 / (1 + n0), 1e-3);
  double y = 0;
  for (int i = 0; i < 1200; ++i) y = rel.update(left.view(), s, shape, u, cam)[0].yaw_deg;
  EXPECT_NEAR(y, 0, 0.01 * std::fabs(m.yaw_deg));
  rel.reset();  // a new person: the prior again
  EXPECT_NEAR(rel.update(left.view(), s, shape, u, cam)[0].yaw_deg, m.yaw_deg * n0 / (1 + n0), 1e-3);
}

}  // namespace
}  // namespace facet::tracker
