// DdeSpace (the DDE parametrisation of the regressor): residual/apply round trip, landmarks equal
// project_landmarks, the mirror tables, and a tiny DDE cascade that reduces error every stage.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <random>

#include "model/dde_space.h"
#include "model/model_fixture.h"
#include "synthetic_faces.h"
#include "tiny_training.h"
#include "train/trainer.h"

using namespace facet;
using namespace facet::tracker;

namespace {

const FaceModel& model() { return facet::tracker::test::committed_model(); }

// A random plausible face state seen by camera `cam`.
std::vector<float> random_state(const DdeSpace& space, const PinholeCamera& cam, std::mt19937_64& rng, double d_px = 2) {
  std::uniform_real_distribution<double> u(-1, 1);
  std::normal_distribution<double> g(0, 1);
  DdeShape p;
  p.rotation = rotation_from_euler_deg(25 * u(rng), 12 * u(rng), 10 * u(rng));
  p.translation_mm = Eigen::Vector3d(15 * u(rng), 15 * u(rng), 600 + 50 * u(rng));
  for (int j = 0; j < kNumIctExpressions; ++j) p.expression[j] = std::max(0.0, 0.4 * u(rng));
  for (int k = 0; k < kNumLandmarks; ++k) p.displacement.col(k) = d_px * Eigen::Vector2d(g(rng), g(rng));
  Eigen::VectorXd id(model().num_identity());
  for (int i = 0; i < id.size(); ++i) id[i] = 0.5 * g(rng);
  return space.pack(p, cam, id);
}

Similarity frame_of(const DdeSpace& space, std::span<const float> state, std::span<const float> mean) {
  std::vector<float> lm(2 * kNumLandmarks);
  space.landmarks(state, lm);
  return fit_similarity(mean, lm);
}

std::vector<float> mean_of(const DdeSpace& space, const std::vector<std::vector<float>>& states) {
  std::vector<std::vector<float>> shapes;
  for (const auto& s : states) {
    std::vector<float> lm(2 * kNumLandmarks);
    space.landmarks(s, lm);
    shapes.push_back(lm);
  }
  return train::procrustes_mean(shapes);
}

}  // namespace

TEST(DdeSpace, ApplyOfResidualReachesTheTruth) {
  const DdeSpace space(model());
  const PinholeCamera cam{900, 320, 240};
  std::mt19937_64 rng(3);
  std::vector<std::vector<float>> states;
  for (int i = 0; i < 12; ++i) states.push_back(random_state(space, cam, rng));
  const auto mean = mean_of(space, states);
  EXPECT_EQ(space.dim(), 195);
  EXPECT_EQ(space.state_size(), 198 + model().num_identity());
  for (int i = 0; i + 1 < 12; ++i) {
    const auto& truth = states[size_t(i)];
    std::vector<float> cur = states[size_t(i + 1)];
    // Identity and camera are held outside P: the pair shares them.
    std::copy(truth.begin() + DdeSpace::kFocal, truth.end(), cur.begin() + DdeSpace::kFocal);
    const Similarity frame = frame_of(space, cur, mean);
    std::vector<float> r(size_t(space.dim()));
    space.residual(truth, cur, frame, r);
    space.apply(cur, r, frame);
    DdeShape pt, pc;
    PinholeCamera ct, cc;
    Eigen::VectorXd ut, uc;
    space.unpack(truth, pt, ct, ut);
    space.unpack(cur, pc, cc, uc);
    EXPECT_LT((pt.rotation - pc.rotation).norm(), 1e-5) << i;
    EXPECT_LT((pt.translation_mm - pc.translation_mm).norm(), 1e-3) << i;
    EXPECT_LT((pt.expression - pc.expression).cwiseAbs().maxCoeff(), 1e-6) << i;
    EXPECT_LT((pt.displacement - pc.displacement).cwiseAbs().maxCoeff(), 1e-3) << i;
    EXPECT_EQ(ut, uc);
    EXPECT_EQ(ct.focal_px, cc.focal_px);
  }
}

TEST(DdeSpace, ApplyClampsExpressionAndLeavesCameraAndIdentity) {
  const DdeSpace space(model());
  std::mt19937_64 rng(4);
  std::vector<float> s = random_state(space, PinholeCamera{900, 320, 240}, rng);
  const std::vector<float> before = s;
  std::vector<float> d(size_t(space.dim()), 0.f);
  d[DdeSpace::kExpression] = 5.f;
  d[DdeSpace::kExpression + 1] = -5.f;
  space.apply(s, d, Similarity{});
  EXPECT_EQ(s[DdeSpace::kExpression], 1.f);
  EXPECT_EQ(s[DdeSpace::kExpression + 1], 0.f);
  for (size_t i = DdeSpace::kFocal; i < s.size(); ++i) EXPECT_EQ(s[i], before[i]);
}

TEST(DdeSpace, LandmarksAreProjectLandmarksAndFitDisplacementHitsTheTarget) {
  const DdeSpace space(model());
  const PinholeCamera cam{800, 300, 280};
  std::mt19937_64 rng(5);
  for (int i = 0; i < 5; ++i) {
    std::vector<float> s = random_state(space, cam, rng);
    DdeShape p;
    PinholeCamera c;
    Eigen::VectorXd u;
    space.unpack(s, p, c, u);
    const Landmarks2d ref = project_landmarks(model(), u, cam, p);
    std::vector<float> lm(2 * kNumLandmarks);
    space.landmarks(s, lm);
    for (int k = 0; k < kNumLandmarks; ++k) {
      EXPECT_NEAR(lm[2 * size_t(k)], ref(0, k), 1e-3);
      EXPECT_NEAR(lm[2 * size_t(k) + 1], ref(1, k), 1e-3);
    }
    std::vector<float> target(lm.size());
    for (size_t q = 0; q < lm.size(); ++q) target[q] = lm[q] + float(q % 7) - 3.f;
    space.fit_displacement(s, target);
    space.landmarks(s, lm);
    for (size_t q = 0; q < lm.size(); ++q) EXPECT_NEAR(lm[q], target[q], 1e-3);
  }
}

TEST(DdeSpace, MirrorTablesAreInvolutionsAndMirroringTwiceRestoresTheFit) {
  const auto& m = ict_mirror_index();
  for (int j = 0; j < kNumIctExpressions; ++j) EXPECT_EQ(m[size_t(m[size_t(j)])], j);
  EXPECT_EQ(m[size_t(ict_index("browDown_L"))], ict_index("browDown_R"));
  EXPECT_EQ(m[size_t(ict_index("jawLeft"))], ict_index("jawRight"));
  EXPECT_EQ(m[size_t(ict_index("jawOpen"))], ict_index("jawOpen"));
  int moved = 0;
  for (int j = 0; j < kNumIctExpressions; ++j) moved += m[size_t(j)] != j;
  EXPECT_GE(moved, 40);  // most ICT shapes come in L/R pairs

  const DdeSpace space(model());
  const PinholeCamera cam{900, 321, 240};
  std::mt19937_64 rng(6);
  const std::vector<float> s = random_state(space, cam, rng);
  std::vector<float> lm(2 * kNumLandmarks), ml(2 * kNumLandmarks);
  space.landmarks(s, lm);
  mirror_landmarks(lm, cam.width, ml);
  const std::vector<float> mirrored = mirror_state(space, s, ml);
  std::vector<float> got(2 * kNumLandmarks);
  space.landmarks(mirrored, got);
  for (size_t q = 0; q < got.size(); ++q) EXPECT_NEAR(got[q], ml[q], 1e-3);
  // The 3D part of the mirror is the mirror image: D stays small when the face model is nearly
  // symmetric (only the identity's asymmetry and D itself remain).
  double d2 = 0;
  for (int q = DdeSpace::kDisplacement; q < DdeSpace::kDim; ++q) d2 += double(mirrored[size_t(q)]) * mirrored[size_t(q)];
  EXPECT_LT(std::sqrt(d2 / 136), 6.0);
  const std::vector<float> back = mirror_state(space, mirrored, lm);
  for (int q = 0; q < DdeSpace::kDisplacement; ++q) EXPECT_NEAR(back[size_t(q)], s[size_t(q)], 1e-4) << q;
}

TEST(DdeRegressorTraining, ReducesErrorEveryStage) {
  const DdeSpace space(model());
  const PinholeCamera cam{200, 96, 96};
  std::mt19937_64 rng(11);
  std::normal_distribution<float> g(0, 1);
  std::uniform_real_distribution<double> u(-1, 1);
  const int jaw = ict_index("jawOpen");
  // Faces: random pose and mouth opening, D = 0, rendered as blobs at their landmarks.
  std::vector<facet::test::SyntheticFace> faces;
  std::vector<std::vector<float>> states;
  for (int i = 0; i < 40; ++i) {
    DdeShape p;
    p.rotation = rotation_from_euler_deg(15 * u(rng), 8 * u(rng), 8 * u(rng));
    p.translation_mm = Eigen::Vector3d(5 * u(rng), 5 * u(rng), 400 + 15 * u(rng));
    p.expression[jaw] = 0.3 * (u(rng) + 1);
    std::vector<float> s = space.pack(p, cam, Eigen::VectorXd::Zero(model().num_identity()));
    facet::test::SyntheticFace f;
    f.size = cam.width;
    f.landmarks.resize(2 * kNumLandmarks);
    space.landmarks(s, f.landmarks);
    facet::test::render_points(f, 0.3f * float(cam.width), rng, g);
    faces.push_back(std::move(f));
    states.push_back(std::move(s));
  }
  std::vector<hal::LumaView> views;
  for (const auto& f : faces) views.push_back(f.view());
  const auto mean = mean_of(space, states);
  // Guesses: the truth with its rotation, translation, depth and mouth perturbed.
  std::vector<train::TrainSample> samples;
  for (int i = 0; i < 40; ++i) {
    for (int r = 0; r < 6; ++r) {
      train::TrainSample t;
      t.image = i;
      t.truth = states[size_t(i)];
      t.current = t.truth;
      std::vector<float> d(size_t(space.dim()), 0.f);
      for (int q = 0; q < 3; ++q) d[size_t(q)] = 0.05f * g(rng);
      d[3] = 0.1f * g(rng), d[4] = 0.1f * g(rng), d[5] = 0.04f * g(rng);
      d[size_t(DdeSpace::kExpression + jaw)] = 0.15f * g(rng);
      space.apply(t.current, d, frame_of(space, t.current, mean));
      samples.push_back(std::move(t));
    }
  }
  const std::vector<float> scale = dde_output_scale(space, states, mean);
  ASSERT_EQ(scale.size(), size_t(space.dim()));
  for (int q = DdeSpace::kDisplacement; q < DdeSpace::kDim; ++q) EXPECT_NEAR(scale[size_t(q)], 1.f, 1e-2);
  EXPECT_LT(scale[size_t(DdeSpace::kExpression + jaw)], 10.f);  // jawOpen visibly moves landmarks
  auto point_error = [&] {
    double e = 0;
    std::vector<float> a(2 * kNumLandmarks), b(2 * kNumLandmarks);
    for (const auto& s : samples) {
      space.landmarks(s.truth, a);
      space.landmarks(s.current, b);
      for (size_t k = 0; k < kNumLandmarks; ++k) e += std::hypot(a[2 * k] - b[2 * k], a[2 * k + 1] - b[2 * k + 1]);
    }
    return e / double(samples.size() * kNumLandmarks);
  };
  const double before = point_error();
  const train::TrainOptions o = facet::test::tiny_train_options();
  std::vector<train::StageReport> report;
  auto m = train::train_regressor(views, samples, space, mean, scale, o, &report);
  ASSERT_TRUE(m.has_value()) << m.error().message;
  EXPECT_EQ(m->dim, space.dim());
  ASSERT_EQ(report.size(), 4u);
  for (size_t t = 0; t < report.size(); ++t) {
    EXPECT_LT(report[t].residual_after, report[t].residual_before) << "stage " << t;
    if (t > 0) {
      EXPECT_LT(report[t].residual_before, report[t - 1].residual_before) << "stage " << t;
    }
  }
  EXPECT_LT(point_error(), 0.7 * before);
  for (const auto& s : samples)
    for (int j = DdeSpace::kExpression; j < DdeSpace::kDisplacement; ++j) {
      EXPECT_GE(s.current[size_t(j)], 0.f);
      EXPECT_LE(s.current[size_t(j)], 1.f);
    }
}
