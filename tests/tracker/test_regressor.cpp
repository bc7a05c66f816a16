// Regressor core: training reduces error every stage, fern lookup, mirror remap, model file checks.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <numeric>
#include <random>

#include "facet/tracker/fixed_regressor.h"
#include "train/quantize.h"
#include "facet/tracker/regressor.h"
#include "facet/tracker/shape_space.h"
#include "synthetic_faces.h"
#include "test_data.h"
#include "tiny_training.h"
#include "train/face_set.h"
#include "train/pairs.h"
#include "train/trainer.h"

using namespace facet;
using namespace facet::tracker;

namespace {

struct TinySet {
  std::vector<test::SyntheticFace> faces;
  std::vector<hal::LumaView> views;
  std::vector<train::TrainSample> samples;
  std::vector<float> mean;
};

// Pairs: each face's truth, initial = the mean shape placed by the face's similarity, jittered.
TinySet make_set(int faces, int per_face, uint64_t seed) {
  TinySet s;
  std::mt19937_64 rng(seed);
  for (int i = 0; i < faces; ++i) s.faces.push_back(test::render_face(rng));
  for (const auto& f : s.faces) s.views.push_back(f.view());
  std::vector<std::vector<float>> shapes;
  for (const auto& f : s.faces) shapes.push_back(f.landmarks);
  s.mean = train::procrustes_mean(shapes);
  std::normal_distribution<float> g(0, 1);
  for (int i = 0; i < faces; ++i) {
    for (int r = 0; r < per_face; ++r) {
      train::TrainSample t;
      t.image = i;
      t.truth = s.faces[size_t(i)].landmarks;
      Similarity p = fit_similarity(s.mean, t.truth);
      p.tx += 2.5f * g(rng);
      p.ty += 2.5f * g(rng);
      p.a *= 1 + 0.05f * g(rng);
      t.current.resize(t.truth.size());
      for (size_t k = 0; k < kNumLandmarks; ++k) p.apply(s.mean[2 * k], s.mean[2 * k + 1], t.current[2 * k], t.current[2 * k + 1]);
      s.samples.push_back(std::move(t));
    }
  }
  return s;
}

double mean_point_error(const std::vector<train::TrainSample>& samples) {
  double e = 0;
  for (const auto& s : samples)
    for (size_t k = 0; k < kNumLandmarks; ++k)
      e += std::hypot(s.truth[2 * k] - s.current[2 * k], s.truth[2 * k + 1] - s.current[2 * k + 1]);
  return e / double(samples.size() * kNumLandmarks);
}

RegressorModel train_tiny(TinySet& set, std::vector<train::StageReport>* report = nullptr) {
  LandmarkSpace space;
  const std::vector<float> scale(136, 1.f);
  auto m = train::train_regressor(set.views, set.samples, space, set.mean, scale, facet::test::tiny_train_options(), report);
  EXPECT_TRUE(m.has_value()) << (m ? "" : m.error().message);
  return m ? std::move(*m) : RegressorModel{};
}

}  // namespace

TEST(RegressorTraining, ReducesErrorEveryStageAndGeneralises) {
  TinySet set = make_set(40, 6, 11);
  const double before = mean_point_error(set.samples);
  std::vector<train::StageReport> report;
  RegressorModel model = train_tiny(set, &report);
  ASSERT_EQ(report.size(), 4u);
  for (size_t t = 0; t < report.size(); ++t) {
    EXPECT_LT(report[t].residual_after, report[t].residual_before) << "stage " << t;
    if (t > 0) {
      EXPECT_LT(report[t].residual_before, report[t - 1].residual_before) << "stage " << t;
    }
  }
  EXPECT_LT(mean_point_error(set.samples), 0.7 * before);

  // Held-out faces: the runtime moves fresh initial guesses toward the truth, stage after stage.
  TinySet test_set = make_set(15, 1, 99);
  Regressor reg(model);
  RegressorWorkspace ws;
  ws.prepare(reg.model());
  LandmarkSpace space;
  std::vector<double> err(5, 0.0);
  for (auto& s : test_set.samples) {
    std::vector<float> state = s.current;
    for (int t = 0; t <= 4; ++t) {
      if (t > 0) reg.run(test_set.views[size_t(s.image)], space, state, ws, t - 1, t);
      for (size_t k = 0; k < kNumLandmarks; ++k)
        err[size_t(t)] += std::hypot(s.truth[2 * k] - state[2 * k], s.truth[2 * k + 1] - state[2 * k + 1]);
    }
  }
  for (int t = 1; t <= 4; ++t) EXPECT_LT(err[size_t(t)], err[size_t(t - 1)]) << "held-out stage " << t;
}

TEST(RegressorTraining, BestThresholdAndLearningRateStillLowerTheErrorEveryStage) {
  std::vector<double> first_stage_after;
  for (const float rate : {1.f, 0.5f}) {
    TinySet set = make_set(40, 6, 11);
    auto opt = facet::test::tiny_train_options();
    opt.best_threshold = true;
    opt.learning_rate = rate;
    LandmarkSpace space;
    std::vector<train::StageReport> report;
    auto m = train::train_regressor(set.views, set.samples, space, set.mean, std::vector<float>(136, 1.f), opt, &report);
    ASSERT_TRUE(m.has_value());
    for (size_t t = 0; t < report.size(); ++t)
      EXPECT_LT(report[t].residual_after, report[t].residual_before) << "rate " << rate << " stage " << t;
    first_stage_after.push_back(report[0].residual_after);
  }
  // The shrunk ferns move less per stage.
  EXPECT_GT(first_stage_after[1], first_stage_after[0]);
}

TEST(BestSplit, MatchesBruteForceAndFindsAPlantedStep) {
  std::mt19937_64 rng(7);
  std::uniform_int_distribution<int> ud(-60, 60);
  std::normal_distribution<float> g(0, 1);
  const size_t n = 500;
  std::vector<int> d(n);
  Eigen::VectorXf target(n);
  for (size_t i = 0; i < n; ++i) {
    d[i] = ud(rng);
    target(Eigen::Index(i)) = (d[i] > 17 ? 2.f : -1.f) + 0.3f * g(rng);
  }
  EXPECT_EQ(train::best_split(d, target, 0.1f), 17.5f);

  // Pure noise: the brute-force least-squares cut among those with >= 10 % on each side.
  for (size_t i = 0; i < n; ++i) target(Eigen::Index(i)) = g(rng);
  double best = -1;
  float want = 0;
  for (int c = -61; c <= 60; ++c) {
    double sl = 0, sr = 0;
    int nl = 0;
    for (size_t i = 0; i < n; ++i) (d[i] <= c ? (sl += target(Eigen::Index(i)), ++nl) : (sr += target(Eigen::Index(i)), 0));
    if (nl < 50 || nl > 450) continue;
    const double r = sl * sl / nl + sr * sr / double(int(n) - nl);
    if (r > best) best = r, want = float(c) + 0.5f;
  }
  EXPECT_EQ(train::best_split(d, target, 0.1f), want);

  // All values equal: no admissible cut, the median's.
  std::vector<int> same(n, 4);
  EXPECT_EQ(train::best_split(same, target, 0.1f), 4.5f);
}

TEST(RegressorTraining, DeterministicForSeedAndThreads) {
  TinySet a = make_set(20, 3, 3), b = make_set(20, 3, 3);
  const auto ma = serialize(train_tiny(a)), mb = serialize(train_tiny(b));
  EXPECT_EQ(ma, mb);
}

TEST(Fern, BinLookupMatchesBruteForce) {
  std::mt19937_64 rng(7);
  std::uniform_int_distribution<int> px(0, 255), idx(0, 49);
  std::uniform_real_distribution<float> thr(-60, 60);
  for (int trial = 0; trial < 200; ++trial) {
    const int depth = 1 + trial % 8;
    std::vector<FernTest> tests(static_cast<size_t>(depth));
    for (auto& t : tests) {
      t.a = uint16_t(idx(rng));
      do t.b = uint16_t(idx(rng)); while (t.b == t.a);
      t.threshold = std::round(thr(rng)) + (trial % 2 ? 0.5f : 0.f);
    }
    std::vector<uint8_t> v(50);
    for (auto& x : v) x = uint8_t(px(rng));
    // Reference: enumerate every bin and keep the one whose bit pattern agrees with all tests.
    int expect = -1;
    for (int b = 0; b < (1 << depth); ++b) {
      bool ok = true;
      for (int f = 0; f < depth; ++f) {
        const bool bit = (b >> f) & 1;
        const bool greater = int(v[tests[size_t(f)].a]) - int(v[tests[size_t(f)].b]) > tests[size_t(f)].threshold;
        ok &= bit == greater;
      }
      if (ok) expect = b;
    }
    EXPECT_EQ(fern_bin(tests.data(), depth, v.data()), expect);
  }
}

TEST(Mirror, PermutationIsAnInvolutionAndMirrorsTwiceToIdentity) {
  const auto& p = mirror_permutation();
  for (int i = 0; i < kNumLandmarks; ++i) EXPECT_EQ(p[p[size_t(i)]], i);
  EXPECT_EQ(p[36], 45);
  EXPECT_EQ(p[48], 54);
  EXPECT_EQ(p[8], 8);
  EXPECT_EQ(p[0], 16);
  std::mt19937_64 rng(1);
  const auto face = test::render_face(rng);
  std::vector<float> m(136), mm(136);
  mirror_landmarks(face.landmarks, face.size, m);
  mirror_landmarks(m, face.size, mm);
  for (size_t i = 0; i < 136; ++i) EXPECT_NEAR(mm[i], face.landmarks[i], 1e-4);
  // The mirrored right eye corner (36) is where the left one (45) was, reflected.
  EXPECT_NEAR(m[2 * 36], float(face.size - 1) - face.landmarks[2 * 45], 1e-4);
}

TEST(ModelFile, RoundTripAndRejectsCorruption) {
  TinySet set = make_set(12, 2, 4);
  const RegressorModel model = train_tiny(set);
  const std::vector<uint8_t> bytes = serialize(model);
  auto back = parse_regressor(bytes, "mem");
  ASSERT_TRUE(back.has_value()) << back.error().message;
  EXPECT_EQ(serialize(*back), bytes);

  // Any flipped byte: checksum (or header) mismatch.
  for (size_t pos : {size_t(0), size_t(9), size_t(20), bytes.size() / 2, bytes.size() - 1}) {
    auto bad = bytes;
    bad[pos] ^= 0x40;
    EXPECT_FALSE(parse_regressor(bad, "mem").has_value()) << "flipped byte " << pos;
  }
  // Truncated or extended files.
  EXPECT_FALSE(parse_regressor(std::span(bytes.data(), bytes.size() - 5), "mem").has_value());
  auto longer = bytes;
  longer.push_back(0);
  EXPECT_FALSE(parse_regressor(longer, "mem").has_value());
  // A valid checksum over an invalid table: an out-of-range point index is still refused.
  RegressorModel broken = model;
  broken.test[3].a = uint16_t(broken.points + 2);
  auto e = parse_regressor(serialize(broken), "mem");
  ASSERT_FALSE(e.has_value());
  EXPECT_NE(e.error().message.find("fern test 3"), std::string::npos) << e.error().message;
  broken = model;
  broken.point[1].corner[2] = 70;
  EXPECT_FALSE(parse_regressor(serialize(broken), "mem").has_value());
  broken = model;
  broken.bins[5] = std::nanf("");
  EXPECT_FALSE(parse_regressor(serialize(broken), "mem").has_value());

  const std::string dir = test::scratch_dir("regressor");
  ASSERT_TRUE(save_regressor(model, dir + "/m.model").has_value());
  auto loaded = load_regressor(dir + "/m.model");
  ASSERT_TRUE(loaded.has_value());
  EXPECT_EQ(serialize(*loaded), bytes);
  EXPECT_FALSE(load_regressor(dir + "/absent.model").has_value());
}

// Quantisation (quantize.h): at full rank the fixed-point cascade lands where the float one does;
// at low rank it still improves every held-out start; thresholds and weights follow the stated rules.
TEST(Quantize, FixedPointCascadeFollowsTheFloatOne) {
  TinySet set = make_set(40, 6, 11);
  const RegressorModel model = train_tiny(set);
  QuantizeReport full_rep, low_rep;
  auto full = quantize(model, QuantizeOptions{136}, &full_rep);
  ASSERT_TRUE(full.has_value()) << full.error().message;
  auto low = quantize(model, QuantizeOptions{4}, &low_rep);
  ASSERT_TRUE(low.has_value()) << low.error().message;
  EXPECT_GT(full_rep.energy_kept, 0.999999);
  EXPECT_LT(low_rep.energy_kept, full_rep.energy_kept);
  EXPECT_LT(full_rep.rms_bin_error, low_rep.rms_bin_error);
  EXPECT_LE(full_rep.max_weight_error, 1);
  for (size_t i = 0; i < model.test.size(); ++i) {
    // Exact on integer differences: d > t  <=>  d > floor(t).
    for (int d = -255; d <= 255; d += 17)
      ASSERT_EQ(float(d) > model.test[i].threshold, d > full->test[i].threshold) << "test " << i << " d " << d;
  }
  for (const FixedPoint& p : full->point) EXPECT_EQ(p.weight[0] + p.weight[1] + p.weight[2], 4096);
  EXPECT_FALSE(quantize(model, QuantizeOptions{0}).has_value());

  TinySet test_set = make_set(15, 1, 99);
  const Regressor reg(model);
  const FixedRegressor fixed_full(std::move(*full)), fixed_low(std::move(*low));
  RegressorWorkspace ws, wq_full, wq_low;
  ws.prepare(reg.model());
  wq_full.prepare(fixed_full.model());
  wq_low.prepare(fixed_low.model());
  LandmarkSpace space;
  double start_err = 0, float_err = 0, full_err = 0, low_err = 0, full_vs_float = 0;
  for (auto& s : test_set.samples) {
    const hal::LumaView& view = test_set.views[size_t(s.image)];
    std::vector<float> f = s.current, qf(136), ql(136);
    std::vector<int32_t> q(136), l(136);
    for (size_t c = 0; c < 136; ++c) q[c] = l[c] = to_q16(s.current[c]);
    reg.run(view, space, f, ws);
    fixed_full.run(view, q, wq_full);
    fixed_low.run(view, l, wq_low);
    for (size_t c = 0; c < 136; ++c) qf[c] = from_q16(q[c]), ql[c] = from_q16(l[c]);
    for (size_t k = 0; k < kNumLandmarks; ++k) {
      auto err = [&](const std::vector<float>& p, const std::vector<float>& t) {
        return std::hypot(t[2 * k] - p[2 * k], t[2 * k + 1] - p[2 * k + 1]);
      };
      start_err += err(s.current, s.truth);
      float_err += err(f, s.truth);
      full_err += err(qf, s.truth);
      low_err += err(ql, s.truth);
      full_vs_float += err(qf, f);
    }
  }
  const double n = double(test_set.samples.size() * kNumLandmarks);
  EXPECT_LT(full_err, 1.05 * float_err);
  EXPECT_LT(full_vs_float / n, 0.25) << "mean px between fixed (full rank) and float";
  EXPECT_LT(low_err, 0.9 * start_err);
}

// Test-time mirroring samples the frame at x -> width - 1 - x instead of building the mirror
// image: both cascades must give exactly what they give on the flipped frame, and the averaged
// result must be the mean of the two runs.
TEST(Mirror, MirroredSamplingEqualsTheFlippedImage) {
  TinySet set = make_set(20, 4, 5);
  const RegressorModel model = train_tiny(set);
  auto q = quantize(model, QuantizeOptions{32});
  ASSERT_TRUE(q.has_value()) << q.error().message;
  const Regressor reg(model);
  const FixedRegressor fixed(std::move(*q));
  LandmarkSpace space;
  RegressorWorkspace ws;
  ws.prepare(reg.model(), 3);
  RegressorWorkspace wq;
  wq.prepare(fixed.model(), 3);
  int differing_runs = 0;
  for (size_t i = 0; i < 6; ++i) {
    const hal::LumaView img = set.views[i];
    std::vector<uint8_t> flipped(size_t(img.width) * size_t(img.height));
    for (int y = 0; y < img.height; ++y)
      for (int x = 0; x < img.width; ++x) flipped[size_t(y) * size_t(img.width) + size_t(x)] = img.at(img.width - 1 - x, y);
    const hal::LumaView flip{flipped.data(), img.width, img.height, img.width};
    const std::vector<float>& start = set.samples[i * 4].current;
    std::vector<float> mstart(start.size()), a(start.size()), b(start.size()), plain(start.size()), avg(start.size());
    mirror_landmarks(start, img.width, mstart);
    // Float.
    reg.run_median(flip, space, mstart, 3, a, ws);
    ws.mirrored = true;
    reg.run_median(img, space, mstart, 3, b, ws);
    ws.mirrored = false;
    EXPECT_EQ(a, b) << "float, face " << i;
    // Fixed point.
    fixed.run_median(flip, mstart, 3, a, wq);
    wq.mirrored = true;
    fixed.run_median(img, mstart, 3, b, wq);
    wq.mirrored = false;
    EXPECT_EQ(a, b) << "fixed, face " << i;
    // The average: (plain + mirrored-back) / 2, and the workspace left unmirrored.
    fixed.run_median(img, start, 3, plain, wq);
    run_mirror_averaged(img, start, avg, wq, [&](std::span<const float> st, std::span<float> o) {
      fixed.run_median(img, st, 3, o, wq);
    });
    EXPECT_FALSE(wq.mirrored);
    std::vector<float> back(start.size());
    mirror_landmarks(b, img.width, back);
    for (size_t k = 0; k < avg.size(); ++k) ASSERT_FLOAT_EQ(avg[k], 0.5f * (plain[k] + back[k])) << "face " << i << " coord " << k;
    differing_runs += back != plain;
  }
  EXPECT_GT(differing_runs, 0);  // the mirrored run is a second estimate, not a copy
}

// A cascade run from a later stage (facet-eval images --pass-first-stage): run_median's
// `first` must reach both cascades, as running stages [first, T) by hand from the same start.
TEST(Regressor, RunMedianFromAStageRunsOnlyTheLaterStages) {
  TinySet set = make_set(20, 4, 5);
  const RegressorModel model = train_tiny(set);
  ASSERT_GE(model.stages, 3);
  auto q = quantize(model, QuantizeOptions{32});
  ASSERT_TRUE(q.has_value()) << q.error().message;
  const Regressor reg(model);
  const FixedRegressor fixed(std::move(*q));
  LandmarkSpace space;
  RegressorWorkspace ws, wq;
  ws.prepare(reg.model(), 1);
  wq.prepare(fixed.model(), 1);
  const int first = model.stages - 2;
  int moved_less = 0;
  for (size_t i = 0; i < 6; ++i) {
    const hal::LumaView img = set.views[i];
    const std::vector<float>& start = set.samples[i * 4].current;
    std::vector<float> by_hand = start, out(start.size()), all(start.size());
    reg.run(img, space, by_hand, ws, first);
    reg.run_median(img, space, start, 1, out, ws, first);
    EXPECT_EQ(out, by_hand) << "float, face " << i;
    std::vector<int32_t> q16(start.size());
    for (size_t c = 0; c < start.size(); ++c) q16[c] = to_q16(start[c]);
    fixed.run(img, q16, wq, first);
    fixed.run_median(img, start, 1, out, wq, first);
    for (size_t c = 0; c < start.size(); ++c) ASSERT_EQ(out[c], from_q16(q16[c])) << "fixed, face " << i << " coord " << c;
    // Fewer stages from a box-like start: less of the way to the truth than the whole cascade.
    fixed.run_median(img, start, 1, all, wq);
    double d_first = 0, d_all = 0;
    for (size_t c = 0; c < start.size(); ++c) d_first += std::fabs(out[c] - start[c]), d_all += std::fabs(all[c] - start[c]);
    moved_less += d_first < d_all;
  }
  EXPECT_GE(moved_less, 5);
}

TEST(Quantize, IsDeterministicOnTheShippedFloatModel) {
  // Quantising the committed float reference twice gives the same bytes (the firmware model is
  // rebuilt by the same step from its own float source, tracker/models/README.md).
  auto model = load_regressor(default_regressor_path());
  ASSERT_TRUE(model.has_value()) << model.error().message;
  auto a = quantize(*model, QuantizeOptions{32});
  auto b = quantize(*model, QuantizeOptions{32});
  ASSERT_TRUE(a.has_value() && b.has_value());
  EXPECT_EQ(a->coef, b->coef);
  EXPECT_EQ(a->basis, b->basis);
  EXPECT_EQ(a->basis_shift, b->basis_shift);
}

TEST(Triangulation, DelaunayOfTemplateCoversThePointsAndBarycentricPointsReproduce) {
  const auto tpl = test::template_shape();
  const auto tris = train::delaunay(tpl);
  EXPECT_GT(tris.size(), 80u);  // 68 points: 2n − 2 − hull ≈ 110 triangles
  std::vector<int> used(68, 0);
  for (const auto& t : tris)
    for (int c : t) used[size_t(c)] = 1;
  EXPECT_EQ(std::count(used.begin(), used.end(), 1), 68);
  std::mt19937_64 rng(2);
  const auto pts = train::random_points(tpl, tris, 200, 0.1f, rng);
  // The points follow a similarity of the shape exactly (barycentric coordinates are affine-invariant).
  std::vector<float> moved(136), xy0(400), xy1(400);
  const Similarity s{1.3f, 0.4f, 10, -3};
  for (size_t k = 0; k < 68; ++k) s.apply(tpl[2 * k], tpl[2 * k + 1], moved[2 * k], moved[2 * k + 1]);
  place_points(pts.data(), 200, tpl, xy0.data());
  place_points(pts.data(), 200, moved, xy1.data());
  for (size_t i = 0; i < 200; ++i) {
    float x, y;
    s.apply(xy0[2 * i], xy0[2 * i + 1], x, y);
    EXPECT_NEAR(x, xy1[2 * i], 1e-3);
    EXPECT_NEAR(y, xy1[2 * i + 1], 1e-3);
  }
}

TEST(Triangulation, LandmarkPointsLieWithinTheirRadiusOfALandmarkAndCoverTheFace) {
  const auto tpl = test::template_shape();
  const auto tris = train::delaunay(tpl);
  const float eye = std::hypot(tpl[2 * 36] - tpl[2 * 45], tpl[2 * 36 + 1] - tpl[2 * 45 + 1]);
  for (const float radius : {0.1f, 0.5f}) {
    std::mt19937_64 rng(3);
    const auto pts = train::landmark_points(tpl, tris, 400, radius, rng);
    std::vector<float> xy(800);
    place_points(pts.data(), 400, tpl, xy.data());
    std::vector<int> nearest_count(68, 0);
    float farthest = 0;
    for (size_t i = 0; i < 400; ++i) {
      float best = 1e30f;
      size_t at = 0;
      for (size_t k = 0; k < 68; ++k) {
        const float d = std::hypot(xy[2 * i] - tpl[2 * k], xy[2 * i + 1] - tpl[2 * k + 1]);
        if (d < best) best = d, at = k;
      }
      farthest = std::max(farthest, best);
      ++nearest_count[at];
    }
    EXPECT_LE(farthest, radius * eye * 1.001f) << "radius " << radius;
    EXPECT_GT(farthest, 0.5f * radius * eye) << "radius " << radius;  // not all on the landmarks
    // Drawn around every part of the face: the jaw, brows, nose, eyes and mouth each get points.
    for (const auto& [first, last] : {std::pair{0, 17}, {17, 27}, {27, 36}, {36, 48}, {48, 68}})
      EXPECT_GT(std::accumulate(nearest_count.begin() + first, nearest_count.begin() + last, 0), 20)
          << "radius " << radius << ", landmarks " << first << ".." << last - 1;
  }
  // Deterministic for a seed.
  std::mt19937_64 a(9), b(9);
  const auto pa = train::landmark_points(tpl, tris, 50, 0.3f, a), pb = train::landmark_points(tpl, tris, 50, 0.3f, b);
  for (size_t i = 0; i < 50; ++i) {
    EXPECT_EQ(pa[i].corner, pb[i].corner);
    EXPECT_EQ(pa[i].weight, pb[i].weight);
  }
}

// The error breakdown of facet-eval --groups: a shift of the whole face shows in every group and
// as the signed offset (rotated into the face's frame); a jaw point moved along its contour shows
// along, not across, and in no other group.
TEST(GroupErrors, ShiftsAndContourSlidesLandWhereTheyBelong) {
  // An upright face, eye corners 36 / 45 100 px apart; the jaw on a half circle below the eyes.
  std::vector<float> truth(136);
  for (int k = 0; k < 68; ++k) truth[2 * size_t(k)] = float(10 * (k % 11)), truth[2 * size_t(k) + 1] = float(20 + 5 * (k / 11));
  for (int k = 0; k <= 16; ++k) {
    const double a = M_PI * k / 16;  // from the face's right (image left) under the chin to its left
    truth[2 * size_t(k)] = float(50 - 60 * std::cos(a));
    truth[2 * size_t(k) + 1] = float(60 + 60 * std::sin(a));
  }
  truth[2 * 36] = 0, truth[2 * 36 + 1] = 0, truth[2 * 45] = 100, truth[2 * 45 + 1] = 0;
  std::vector<float> shifted = truth;
  for (int k = 0; k < 68; ++k) shifted[2 * size_t(k)] += 2, shifted[2 * size_t(k) + 1] -= 1;  // 2 % right, 1 % up
  const train::GroupErrors g = train::group_errors({truth}, {shifted});
  ASSERT_EQ(g.faces, 1u);
  const double d = std::hypot(2.0, 1.0);
  for (double v : {g.jaw, g.brows, g.nose, g.eyes, g.mouth_outer, g.mouth_inner}) EXPECT_NEAR(v, d, 1e-4);
  EXPECT_NEAR(g.offset_x, 2, 1e-4);
  EXPECT_NEAR(g.offset_y, -1, 1e-4);
  EXPECT_GT(g.jaw_along, 0.5);
  EXPECT_GT(g.jaw_across, 0.5);

  // Point 8 (the chin, tangent horizontal) slid 17 px along the contour.
  std::vector<float> slid = truth;
  slid[2 * 8] += 17;
  const train::GroupErrors s8 = train::group_errors({truth}, {slid});
  EXPECT_NEAR(s8.jaw, 1.0, 1e-4);  // 17 % on one of 17 points
  EXPECT_NEAR(s8.jaw_along, 1.0, 1e-4);
  EXPECT_NEAR(s8.jaw_across, 0.0, 1e-4);
  EXPECT_EQ(s8.brows + s8.nose + s8.eyes + s8.mouth_outer + s8.mouth_inner, 0.0);

  // The same face rotated 90 degrees reads the same offsets in its own frame.
  auto rotate = [](std::vector<float> p) {
    for (size_t k = 0; k < 68; ++k) {
      const float x = p[2 * k], y = p[2 * k + 1];
      p[2 * k] = -y, p[2 * k + 1] = x;
    }
    return p;
  };
  const train::GroupErrors r = train::group_errors({rotate(truth)}, {rotate(shifted)});
  EXPECT_NEAR(r.offset_x, 2, 1e-4);
  EXPECT_NEAR(r.offset_y, -1, 1e-4);
  // Faces without a prediction are left out.
  EXPECT_EQ(train::group_errors({truth, truth}, {shifted, {}}).faces, 1u);
}

// Given starts (facet-train --starts: another cascade's out-of-fold predictions) are where the
// stated share of a face's pairs start; faces without one, and runs without any, are unchanged.
TEST(Pairs, AShareOfPairsStartsAtTheGivenStart) {
  std::mt19937_64 rng(11);
  std::vector<std::vector<float>> truth;
  std::vector<FaceBox> boxes;
  for (int i = 0; i < 6; ++i) {
    truth.push_back(test::render_face(rng).landmarks);
    boxes.push_back(train::landmark_bbox(truth.back()));
  }
  const std::vector<float> mean = train::procrustes_mean(truth);
  train::BoxStats st;
  train::PairOptions o;
  o.oversample = 40;
  const auto plain = train::landmark_pairs(truth, boxes, mean, st, o);
  o.given_start.assign(6, {});
  const auto none_given = train::landmark_pairs(truth, boxes, mean, st, o);
  ASSERT_EQ(none_given.size(), plain.size());
  for (size_t i = 0; i < plain.size(); ++i) ASSERT_EQ(none_given[i].current, plain[i].current) << "pair " << i;
  for (int i = 0; i < 3; ++i) {
    o.given_start[size_t(i)] = truth[size_t(i)];
    for (size_t k = 0; k < kNumLandmarks; ++k) {
      o.given_start[size_t(i)][2 * k] += 3.f;
      o.given_start[size_t(i)][2 * k + 1] -= 2.f;
    }
  }
  auto at_given = [&](const train::TrainSample& s) {
    const auto& g = o.given_start[size_t(s.image % 6)];  // image + 6: its blurred copy
    if (g.empty()) return false;
    float worst = 0;
    for (size_t k = 0; k < g.size(); ++k) worst = std::max(worst, std::abs(g[k] - s.current[k]));
    return worst < 1e-3f;
  };
  o.p_given = 1;
  o.given_jitter = 0;
  int given = 0, others = 0;
  for (const auto& s : train::landmark_pairs(truth, boxes, mean, st, o)) (s.image % 6 < 3 ? given : others) += at_given(s);
  EXPECT_EQ(given, 3 * 40);
  EXPECT_EQ(others, 0);
  o.p_given = 0.5f;
  given = 0;
  for (const auto& s : train::landmark_pairs(truth, boxes, mean, st, o)) given += at_given(s);
  EXPECT_GT(given, 35);
  EXPECT_LT(given, 85);
  // Jittered, they spread about the given start by about the stated sigma.
  o.p_given = 1;
  o.given_jitter = 0.02f;
  double moved = 0;
  int counted = 0;
  for (const auto& s : train::landmark_pairs(truth, boxes, mean, st, o)) {
    if (s.image % 6 >= 3) continue;
    EXPECT_FALSE(at_given(s));
    const auto& g = o.given_start[size_t(s.image % 6)];
    moved += std::hypot(s.current[60] - g[60], s.current[61] - g[61]);  // nose tip
    ++counted;
  }
  const double face = std::hypot(truth[0][0] - truth[0][32], truth[0][1] - truth[0][33]);
  EXPECT_GT(moved / counted, 0.005 * face);
  EXPECT_LT(moved / counted, 0.15 * face);
}
