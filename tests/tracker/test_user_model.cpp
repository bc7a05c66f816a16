// The per-user mode (train/user_model.h, eval/eval_user.h; issue 34): the calibration prompts, the
// joint user fit, the user's training labels, the still look at a captured frame, and the Tracker
// with the user's identity held.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <opencv2/imgproc.hpp>

#include "eval/eval_user.h"
#include "facet/tracker/dde_shape.h"
#include "facet/tracker/fitter.h"
#include "facet/tracker/tracker_tuning.h"
#include "model_fixture.h"
#include "synthetic_source.h"
#include "test_data.h"
#include "train/quantize.h"
#include "train/user_model.h"

namespace facet::tracker {
namespace {

using test::committed_model;
using tools::SequenceStep;

// Every prompt is there, poses near their targets, expressions only on the expression prompts,
// and the user never jumps: consecutive frames differ by at most a few degrees and 0.3 of a weight.
TEST(UserCalibration, ScriptHasThePromptsAndMovesBetweenThem) {
  const std::vector<SequenceStep> s = tools::calibration_script();
  int captured = 0;
  std::map<std::string, int> per_prompt;
  for (const SequenceStep& st : s)
    if (tools::is_capture(st)) ++captured, ++per_prompt[st.segment.substr(8)];
  EXPECT_EQ(captured, 59);
  EXPECT_EQ(s.size(), 127u);
  EXPECT_EQ(per_prompt.size(), 17u);
  EXPECT_EQ(per_prompt["yaw-30"], 3);
  EXPECT_EQ(per_prompt["wink_left"], 5);
  for (const SequenceStep& st : s) {
    if (!tools::is_capture(st)) continue;
    const std::string p = st.segment.substr(8);
    const double level = st.expression.maxCoeff();
    if (p == "yaw-30") {
      EXPECT_NEAR(st.yaw, -30, 2.01) << p;
    }
    if (p == "pitch+15") {
      EXPECT_NEAR(st.pitch, 15, 2.01) << p;
    }
    if (p == "wink_left") {
      EXPECT_GE(st.expression[ict_index("eyeBlink_L")], 0.7) << p;
      EXPECT_EQ(st.expression[ict_index("eyeBlink_R")], 0) << p;
    } else if (p == "smile") {
      EXPECT_GE(st.expression[ict_index("mouthSmile_L")], 0.6) << p;
    } else if (p == "mouth_stretch") {
      EXPECT_GE(st.expression[ict_index("jawOpen")], 0.6) << p;
    } else if (p == "brow_raise") {
      EXPECT_GE(st.expression[ict_index("browInnerUp_R")], 0.6) << p;
    } else {
      EXPECT_EQ(level, 0) << p;
    }
  }
  for (size_t i = 1; i < s.size(); ++i) {
    EXPECT_LT(std::fabs(s[i].yaw - s[i - 1].yaw), 13) << i;
    EXPECT_LT((s[i].expression - s[i - 1].expression).cwiseAbs().maxCoeff(), 0.31) << i;
  }
}

// Each expression prompt's frame is accepted only when the generic tracker's outputs show that
// expression: the neutral face passes the pose prompts only, each expression its own prompt only
// (at the level its renders read, 0.3-0.5), and a blink of both eyes is not a wink.
TEST(UserCalibration, EachExpressionPromptChecksTheTrackersOutputs) {
  const std::vector<train::CalibrationPrompt> prompts = train::calibration_prompts();
  auto face = [](std::initializer_list<std::pair<const char*, float>> w) {
    std::array<float, kNumBlendshapes> a{};
    for (const auto& [n, v] : w) a[size_t(arkit_index(n))] = v;
    return a;
  };
  const std::map<std::string, std::array<float, kNumBlendshapes>> shown = {
      {"mouth_stretch", face({{"jawOpen", 0.3f}})},
      {"smile", face({{"mouthSmileLeft", 0.3f}, {"mouthSmileRight", 0.25f}})},
      {"brow_raise", face({{"browOuterUpLeft", 0.3f}, {"browOuterUpRight", 0.2f}})},
      {"wink_left", face({{"eyeBlinkLeft", 0.5f}, {"eyeBlinkRight", 0.1f}})}};
  const auto neutral = face({{"jawOpen", 0.1f}, {"mouthSmileLeft", 0.1f}, {"eyeBlinkLeft", 0.1f}});
  int expression_prompts = 0;
  for (const train::CalibrationPrompt& p : prompts) {
    EXPECT_EQ(train::shows_expression(p, neutral), !p.is_expression()) << p.name;
    for (const auto& [name, a] : shown) EXPECT_EQ(train::shows_expression(p, a), !p.is_expression() || name == p.name) << p.name << " shown " << name;
    expression_prompts += p.is_expression();
  }
  EXPECT_EQ(expression_prompts, int(shown.size()));
  const auto wink = std::find_if(prompts.begin(), prompts.end(), [](const auto& p) { return p.name == "wink_left"; });
  ASSERT_NE(wink, prompts.end());
  EXPECT_FALSE(train::shows_expression(*wink, face({{"eyeBlinkLeft", 1.0f}, {"eyeBlinkRight", 0.95f}})));
  const auto brow = std::find_if(prompts.begin(), prompts.end(), [](const auto& p) { return p.name == "brow_raise"; });
  ASSERT_NE(brow, prompts.end());
  EXPECT_TRUE(train::shows_expression(*brow, face({{"browInnerUp", 0.25f}})));
  EXPECT_FALSE(train::shows_expression(*brow, face({{"browOuterUpLeft", 0.3f}})));  // one brow, mean 0.15
}

// Captured frames of one person with exact landmarks: the model's, with identity u* at the
// calibration poses and expressions.
std::vector<train::CapturedFrame> exact_frames(const Eigen::VectorXd& u, const PinholeCamera& cam,
                                               std::vector<DdeShape>* shapes = nullptr) {
  std::vector<train::CapturedFrame> frames;
  for (const SequenceStep& st : tools::calibration_script()) {
    if (!tools::is_capture(st)) continue;
    DdeShape p;
    p.rotation = rotation_from_euler_deg(st.yaw, st.pitch, st.roll);
    p.translation_mm = Eigen::Vector3d(5, -3, 700);
    p.expression = st.expression;
    frames.push_back({st.segment, cv::Mat(), project_landmarks(committed_model(), u, cam, p)});
    if (shapes) shapes->push_back(p);
  }
  return frames;
}

Eigen::VectorXd test_identity() {
  Eigen::VectorXd u = Eigen::VectorXd::Zero(committed_model().num_identity());
  u.head(4) << 2.0, -1.5, 1.0, 0.8;
  return u;
}

double identity_nme(const Eigen::VectorXd& a, const Eigen::VectorXd& b, const PinholeCamera& cam) {
  return train::identity_shape_nme(committed_model(), a, b, cam);
}

// The joint fit over the captured frames finds the person's face shape and the camera's f (exact
// landmarks; every third captured frame, to keep the test short). The coefficients of u are not
// all observable from 68 points (notes/fit-feasibility.md), so the shape is what is checked.
TEST(UserFit, RecoversFaceShapeAndFocalFromExactLandmarks) {
  const PinholeCamera cam{1000, 256, 256};
  const Eigen::VectorXd u = test_identity(), zero = Eigen::VectorXd::Zero(u.size());
  std::vector<train::CapturedFrame> all = exact_frames(u, cam), frames;
  for (size_t i = 0; i < all.size(); i += 3) frames.push_back(all[i]);
  PinholeCamera start = cam;
  start.focal_px = 1.2 * 256;  // the Tracker's guess
  train::UserFitOptions o;
  o.focal_steps = 6;
  auto user = train::fit_user(committed_model(), frames, start, o);
  ASSERT_TRUE(user.has_value()) << user.error().to_string();
  ASSERT_EQ(user->frames.size(), frames.size());
  const double mean_face = identity_nme(zero, u, cam), fitted = identity_nme(user->identity, u, cam);
  EXPECT_LT(fitted, 0.5 * mean_face) << "f " << user->camera.focal_px;
  EXPECT_NEAR(user->camera.focal_px, 1000, 250);
  EXPECT_LT(user->mean_nme_3d, 1.0);
  // The prior pulls u towards the mean face: much stronger, much nearer 0.
  train::UserFitOptions strong = o;
  strong.lambda_identity = 500;
  auto shrunk = train::fit_user(committed_model(), frames, start, strong);
  ASSERT_TRUE(shrunk.has_value());
  EXPECT_LT(shrunk->identity.norm(), 0.5 * user->identity.norm());
  // Held f: the start camera's.
  train::UserFitOptions held = o;
  held.adapt_focal = false;
  auto fixed = train::fit_user(committed_model(), frames, start, held);
  ASSERT_TRUE(fixed.has_value());
  EXPECT_EQ(fixed->camera.focal_px, start.focal_px);
  EXPECT_FALSE(train::fit_user(committed_model(), {}, start).has_value());
  std::printf("identity NME: fitted %.2f %% mean face %.2f %%; f %.0f; |u| %.2f (strong prior %.2f)\n", fitted, mean_face,
              user->camera.focal_px, user->identity.norm(), shrunk->identity.norm());
}

// The prompt as a prior (UserFitOptions::prompt_prior, neutral_prior): a pose prompt's frame
// toward the neutral face on every weight but the eyes', an expression prompt's toward what was
// asked on the asked weights, an unknown prompt none; and in the fit, a brow raise the landmarks
// under-read (they show browInnerUp/browOuterUp 0.25 where 0.9 was asked; without the prior the
// fit reads even less, the L1 prior and u taking it) comes out higher with the prior, while the
// landmarks still have their say (below the target).
TEST(UserFit, ThePromptedExpressionIsAPriorOnTheFrame) {
  std::vector<train::CapturedFrame> named = {{"front", cv::Mat(), {}}, {"brow_raise", cv::Mat(), {}}, {"capture:front", cv::Mat(), {}}};
  const auto q = train::prompt_priors(named, 3000, 100);
  ASSERT_EQ(q.size(), 3u);
  EXPECT_EQ(q[0].weight[ict_index("jawOpen")], 100);
  EXPECT_EQ(q[0].weight[ict_index("eyeBlink_L")], 0);  // people blink whatever was asked
  EXPECT_EQ(q[0].target.norm(), 0);
  EXPECT_EQ(q[1].weight[ict_index("browInnerUp_L")], 3000);
  EXPECT_EQ(q[1].target[ict_index("browOuterUp_R")], 0.9);
  EXPECT_EQ(q[1].weight[ict_index("jawOpen")], 0);
  EXPECT_EQ(q[2].weight.norm(), 0);
  EXPECT_TRUE(train::prompt_priors(named, 0, 0).empty());

  const PinholeCamera cam{1000, 256, 256};
  const Eigen::VectorXd u = test_identity();
  std::vector<train::CapturedFrame> frames;
  const char* brows[] = {"browInnerUp_L", "browInnerUp_R", "browOuterUp_L", "browOuterUp_R"};
  for (int i = 0; i < 6; ++i) {
    DdeShape p;
    p.rotation = rotation_from_euler_deg(6.0 * (i % 3) - 6, 0, 0);
    p.translation_mm = Eigen::Vector3d(5, -3, 700);
    const bool raise = i >= 3;
    if (raise)
      for (const char* b : brows) p.expression[ict_index(b)] = 0.25;  // what the tracker saw
    frames.push_back({raise ? "brow_raise" : "front", cv::Mat(), project_landmarks(committed_model(), u, cam, p)});
  }
  train::UserFitOptions off{5, false};
  off.prompt_prior = off.neutral_prior = 0;
  train::UserFitOptions on = off;
  on.prompt_prior = 3000, on.neutral_prior = 100;
  auto a = train::fit_user(committed_model(), frames, cam, off), b = train::fit_user(committed_model(), frames, cam, on);
  ASSERT_TRUE(a.has_value()) << a.error().to_string();
  ASSERT_TRUE(b.has_value()) << b.error().to_string();
  const int k = ict_index("browInnerUp_L");
  for (size_t i = 3; i < frames.size(); ++i) {
    EXPECT_LE(a->frames[i].shape.expression[k], 0.35) << i;  // at most what the landmarks show (L1 prior)
    EXPECT_GT(b->frames[i].shape.expression[k], a->frames[i].shape.expression[k] + 0.15) << i;
    EXPECT_LT(b->frames[i].shape.expression[k], 0.9) << i;
  }
  // The fitter refuses priors that are not one per observation, naming both counts.
  FitOptions fo;
  std::vector<ExpressionPrior> two(2);
  fo.expression_priors = two;
  std::vector<FitObservation> obs = {{frames[0].landmarks, cam}};
  auto bad = fit_subject(committed_model(), obs, fo);
  ASSERT_FALSE(bad.has_value());
  EXPECT_NE(bad.error().message.find("2 expression priors for 1 observations"), std::string::npos) << bad.error().message;
}

// The training labels of the captured frames are the fit's landmarks with the asked share of D:
// none = the 3D part, all = the captured points; the views follow the frames.
TEST(UserTrainingSet, LabelsAreTheFitsLandmarksWithTheAskedShareOfD) {
  const PinholeCamera cam{1000, 256, 256};
  const Eigen::VectorXd u = test_identity();
  std::vector<DdeShape> shapes;
  std::vector<train::CapturedFrame> frames = exact_frames(u, cam, &shapes);
  frames.resize(8);
  // Images: the bare model rendered at each frame's pose (the profiler's synthetic faces); the
  // captured points are the exact ones moved by a fixed offset pattern (a tracker's error).
  for (size_t i = 0; i < frames.size(); ++i) {
    FitRecord r;
    r.camera = cam, r.identity = u, r.shape = shapes[i];
    r.contour = contour_from_pose(committed_model(), u, cam, r.shape);
    frames[i].image = test::profiler().render_synthetic(r);
    for (int k = 0; k < kNumLandmarks; ++k) frames[i].landmarks(0, k) += (k % 3) - 1.0;
  }
  auto user = train::fit_user(committed_model(), frames, cam, train::UserFitOptions{5, false});
  ASSERT_TRUE(user.has_value());
  train::UserSetOptions none;
  none.keep_displacement = 0;
  none.views_per_frame = 2;
  auto a = train::user_training_set(test::profiler(), frames, *user, none);
  ASSERT_TRUE(a.has_value()) << a.error().to_string();
  EXPECT_EQ(a->frames, 8);
  EXPECT_EQ(a->views, 16);
  EXPECT_EQ(a->images.size(), 24u);
  train::UserSetOptions all = none;
  all.keep_displacement = 1;
  all.views_per_frame = 0;
  auto b = train::user_training_set(test::profiler(), frames, *user, all);
  ASSERT_TRUE(b.has_value());
  EXPECT_EQ(b->images.size(), 8u);
  double moved = 0;
  for (size_t i = 0; i < frames.size(); ++i) {
    DdeShape p = user->frames[i].shape;
    p.displacement.setZero();
    const Landmarks2d model_part = project_landmarks(committed_model(), user->identity, user->camera, p);
    for (int k = 0; k < kNumLandmarks; ++k) {
      EXPECT_NEAR(a->landmarks[i][2 * size_t(k)], model_part(0, k), 1e-2) << i << " " << k;
      EXPECT_NEAR(b->landmarks[i][2 * size_t(k)], frames[i].landmarks(0, k), 1e-2) << i << " " << k;
      EXPECT_NEAR(b->landmarks[i][2 * size_t(k) + 1], frames[i].landmarks(1, k), 1e-2) << i << " " << k;
      moved += std::fabs(a->landmarks[i][2 * size_t(k)] - b->landmarks[i][2 * size_t(k)]);
    }
  }
  EXPECT_GT(moved / (8 * kNumLandmarks), 0.2);  // the offset pattern is not in the model's part
}

// The still look at a captured frame lands closer to the face than a poor tracked estimate, and
// a tracked weight of 1 returns the tracked points.
TEST(UserCapture, StillLookImprovesAPoorEstimate) {
  FACET_REQUIRE_DATA("faces-300w/dev/landmarks.tsv");
  const test::Source src = test::dev_face("helen_test_2988557119_1");
  ASSERT_FALSE(src.image.empty());
  auto detect = load_cascade(default_fixed_regressor_path(), true);
  ASSERT_TRUE(detect.has_value()) << detect.error().to_string();
  const tools::SequenceRenderer r(test::profiler(), src.image, src.fit, tools::RenderMode::kRealFace);
  auto f = r.render({"front", 10, 0, 0, ExpressionVector::Zero()});
  ASSERT_TRUE(f.has_value());
  Landmarks2d poor = f->landmarks;
  poor.row(0).array() += 4;  // 4 px off to the side, ~6 % of the eye distance
  const double eye = (f->landmarks.col(36) - f->landmarks.col(45)).norm();
  auto nme = [&](const Landmarks2d& p) { return 100 * (p - f->landmarks).colwise().norm().mean() / eye; };
  const Landmarks2d look = train::capture_landmarks(*detect, f->image, poor, 9, 0);
  EXPECT_LT(nme(look), 0.7 * nme(poor)) << nme(look) << " vs " << nme(poor);
  EXPECT_LT((train::capture_landmarks(*detect, f->image, poor, 9, 1) - poor).norm(), 1e-9);
}

// 40 frames: the head turning ±20° (and nodding ±pitch_deg) while the jaw opens and closes.
std::vector<SequenceStep> turning_with_the_jaw(double pitch_deg) {
  std::vector<SequenceStep> steps;
  for (int i = 0; i < 40; ++i) {
    SequenceStep s{"s", 20 * std::sin(i * 0.3), pitch_deg * std::sin(i * 0.2), 0, ExpressionVector::Zero()};
    s.expression[ict_index("jawOpen")] = 0.5 * (1 - std::cos(i * 0.4));
    steps.push_back(s);
  }
  return steps;
}

// Held identity: the Tracker fits with the given u and runs no DEM, so its f stays where it
// started; the person's own u explains the rendered face better than the mean face held.
TEST(UserTracker, HeldIdentityIsUsedAndDemDoesNotRun) {
  FACET_REQUIRE_DATA("faces-300w/dev/landmarks.tsv");
  const test::Source src = test::dev_face("helen_test_2988557119_1");
  ASSERT_FALSE(src.image.empty());
  const tools::SequenceRenderer r(test::profiler(), src.image, src.fit, tools::RenderMode::kRealFace);
  const std::vector<SequenceStep> steps = turning_with_the_jaw(0);
  auto run = [&](const Eigen::VectorXd& identity, double* residual) {
    TrackerOptions o;
    o.dem_async = false;
    TrackerTuning t;
    t.identity = identity;
    auto tracker = create_tracker(o, t);
    ASSERT_TRUE(tracker.has_value()) << tracker.error().to_string();
    auto e = tools::track_sequence(**tracker, r, steps, "held", 1000, nullptr);
    ASSERT_TRUE(e.has_value());
    *residual = 0;
    int n = 0;
    for (const tools::FrameEval& f : *e)
      if (f.tracked) *residual += f.fit_residual, ++n;
    ASSERT_GT(n, 35);
    *residual /= n;
  };
  // The f the Tracker reports, frame by frame.
  auto focals = [&](const Eigen::VectorXd& identity) {
    TrackerOptions o;
    o.dem_async = false;
    TrackerTuning t;
    t.identity = identity;
    auto tracker = create_tracker(o, t);
    EXPECT_TRUE(tracker.has_value());
    std::vector<float> f;
    if (!tracker) return f;
    auto e = tools::track_sequence(**tracker, r, steps, "focal", 1000, nullptr);
    EXPECT_TRUE(e.has_value());
    if (e)
      for (const tools::FrameEval& fe : *e) f.push_back(fe.focal_px);
    return f;
  };
  const std::vector<float> dem = focals({}), held = focals(src.fit.identity);
  EXPECT_NE(dem.back(), dem.front()) << "DEM should have re-estimated f";
  for (float f : held) EXPECT_EQ(f, held.front());
  double own = 0, mean_face = 0;
  run(src.fit.identity, &own);
  run(Eigen::VectorXd::Zero(src.fit.identity.size()), &mean_face);
  EXPECT_LT(own, mean_face) << "the person's u should explain their face better";
}

// The 2013 runtime (TrackerTuning::shape_starts): the user's shapes as starts, their median. It
// tracks the face as well as the shipped single start does, it is a different computation (the
// results differ), and off (shape_starts 0, shapes given or not) it is exactly the shipped runtime.
TEST(UserTracker, TheLStartsRuntimeTracksAndIsOffByDefault) {
  FACET_REQUIRE_DATA("faces-300w/dev/landmarks.tsv");
  const test::Source src = test::dev_face("helen_test_2988557119_1");
  ASSERT_FALSE(src.image.empty());
  const tools::SequenceRenderer r(test::profiler(), src.image, src.fit, tools::RenderMode::kRealFace);
  const std::vector<SequenceStep> steps = turning_with_the_jaw(5);
  // Start shapes: the truth of other poses and expressions than the test's (a user's training set).
  std::vector<std::vector<float>> shapes;
  for (int i = 0; i < 12; ++i) {
    SequenceStep s{"t", -25.0 + 5 * i, i % 3 * 6.0 - 6, 0, ExpressionVector::Zero()};
    s.expression[ict_index("jawOpen")] = 0.1 * (i % 5);
    auto f = r.render(s);
    ASSERT_TRUE(f.has_value());
    std::vector<float> v(2 * kNumLandmarks);
    for (int k = 0; k < kNumLandmarks; ++k) v[2 * size_t(k)] = float(f->landmarks(0, k)), v[2 * size_t(k) + 1] = float(f->landmarks(1, k));
    shapes.push_back(v);
  }
  auto run = [&](int starts, bool give_shapes) {
    TrackerOptions o;
    o.dem_async = false;
    TrackerTuning t;
    t.identity = src.fit.identity;
    t.shape_starts = starts;
    if (give_shapes) t.start_shapes = shapes;
    auto tracker = create_tracker(o, t);
    EXPECT_TRUE(tracker.has_value()) << tracker.error().to_string();
    std::vector<tools::FrameEval> e;
    if (!tracker) return e;
    auto ev = tools::track_sequence(**tracker, r, steps, "starts", 1000, nullptr);
    EXPECT_TRUE(ev.has_value());
    return ev ? *ev : e;
  };
  const auto shipped = run(0, false), off = run(0, true), five = run(5, true), clamped = run(50, true);
  ASSERT_EQ(shipped.size(), steps.size());
  ASSERT_EQ(off.size(), steps.size());
  ASSERT_EQ(five.size(), steps.size());
  ASSERT_EQ(clamped.size(), steps.size());
  double nme_shipped = 0, nme_five = 0, moved = 0;
  int tracked_five = 0, tracked_clamped = 0;
  for (size_t i = 0; i < steps.size(); ++i) {
    EXPECT_EQ(off[i].tracked, shipped[i].tracked) << i;
    EXPECT_EQ(off[i].tracked_landmarks, shipped[i].tracked_landmarks) << i;
    tracked_five += five[i].tracked, tracked_clamped += clamped[i].tracked;
    if (shipped[i].tracked && five[i].tracked) {
      nme_shipped += shipped[i].nme, nme_five += five[i].nme;
      moved += (five[i].tracked_landmarks - shipped[i].tracked_landmarks).colwise().norm().mean();
    }
  }
  EXPECT_GE(tracked_five, 35);
  EXPECT_GE(tracked_clamped, 35);  // 50 starts of 12 shapes: all 12
  EXPECT_GT(moved, 0) << "the L starts should give other landmarks than the single start";
  EXPECT_LT(nme_five, 1.5 * nme_shipped) << "the L starts' median should track the face about as well";
}

// The unguided capture (UnguidedCapture): untracked, just-restarted and blurred frames are refused;
// each pose bin keeps its sharpest frames min_gap apart, each expression its strongest; the frontal
// bin comes first and no name is a prompt's (no prompt prior: nothing was asked).
TEST(UnguidedCapture, ChoosesSharpTrackedFramesAcrossPosesAndExpressions) {
  cv::Mat sharp(240, 240, CV_8UC1), blurred;
  cv::randu(sharp, 0, 255);
  cv::GaussianBlur(sharp, blurred, {0, 0}, 3);
  train::UnguidedOptions o;
  o.min_gap = 4, o.per_pose_bin = 2, o.per_expression = 2, o.max_frames = 7;
  train::UnguidedCapture pick(o);
  auto result = [](double yaw, double pitch, float jaw) {
    TrackResult r;
    r.state = TrackState::kTracking;
    const Eigen::Quaterniond q(rotation_from_euler_deg(yaw, pitch, 0));
    r.rotation = {float(q.w()), float(q.x()), float(q.y()), float(q.z())};
    for (int k = 0; k < kNumLandmarks; ++k) r.landmarks[size_t(k)] = {float(60 + 120 * (k % 9) / 8), float(60 + 120 * (k / 9) / 7)};
    r.blendshapes[size_t(arkit_index("jawOpen"))] = jaw;
    return r;
  };
  long i = 0;
  for (; i < 10; ++i) pick.offer(i, sharp, result(1, 0, 0));  // frontal
  EXPECT_FALSE(pick.offer(i++, blurred, result(1, 0, 0)));      // blurred
  TrackResult lost = result(1, 0, 0);
  lost.state = TrackState::kLost;
  EXPECT_FALSE(pick.offer(i++, sharp, lost));
  TrackResult restarted = result(1, 0, 0);
  restarted.restarted = true;
  EXPECT_FALSE(pick.offer(i++, sharp, restarted));
  for (int k = 0; k < 10; ++k) pick.offer(i++, sharp, result(17, 0, 0));  // yaw bin +16
  EXPECT_TRUE(pick.offer(i++, sharp, result(-1, 13, 0.2f)));  // pitch bin +12; jawOpen below 0.3
  EXPECT_TRUE(pick.offer(i++, sharp, result(0, 0, 0.9f)));    // the mouth open
  EXPECT_EQ(pick.offered(), i);
  EXPECT_EQ(pick.blurred(), 1);
  EXPECT_EQ(pick.tracked(), i - 2);
  EXPECT_EQ(pick.pose_bins(), 3u);
  EXPECT_EQ(pick.expression_bins(), 1u);
  const std::vector<train::UnguidedCapture::Selected> got = pick.frames();
  ASSERT_FALSE(got.empty());
  EXPECT_EQ(got.front().frame.prompt, train::kUnguidedFront);
  EXPECT_LE(got.size(), size_t(o.max_frames));
  EXPECT_EQ(pick.kept(), int(got.size()));
  o.max_frames = 100;  // uncapped: every distinct frame of the bins
  train::UnguidedCapture all(o);
  for (long k = 0; k < 40; ++k) {
    all.offer(k, sharp, result(k % 2 ? 17 : 1, 0, 0));
    EXPECT_EQ(all.kept(), int(all.frames().size())) << k;
  }
  EXPECT_EQ(all.kept(), 4) << "two bins of 2";
  std::map<std::string, std::vector<long>> by_name;
  bool jaw = false;
  for (const auto& s : got) {
    by_name[s.frame.prompt].push_back(s.index);
    jaw |= s.index == i - 1;
    EXPECT_EQ(s.frame.image.type(), CV_8UC3);
    EXPECT_NE(s.index, 10) << "the blurred frame";
  }
  EXPECT_TRUE(jaw) << "the open mouth is the jawOpen bin's";
  for (const auto& [name, idx] : by_name) {
    EXPECT_EQ(name.rfind("seen:", 0), 0u) << name;
    for (size_t a = 0; a < idx.size(); ++a)
      for (size_t b = a + 1; b < idx.size(); ++b) EXPECT_GE(std::abs(idx[a] - idx[b]), o.min_gap) << name;
  }
  EXPECT_EQ(by_name.count("seen:yaw+16_pitch+0"), 1u);
  EXPECT_EQ(by_name.count("seen:yaw-0_pitch+12") + by_name.count("seen:yaw+0_pitch+12"), 1u);
  std::vector<train::CapturedFrame> frames;
  for (const auto& s : got) frames.push_back(s.frame);
  for (const ExpressionPrior& p : train::prompt_priors(frames, 3000, 100)) EXPECT_EQ(p.weight.maxCoeff(), 0) << "no prompt, no prior";
}

}  // namespace
}  // namespace facet::tracker

namespace facet::tracker::tools {
namespace {

// facet-eval synthetic reads the --user-* options before it fits any face: a bad number is refused
// at once, by name, and a good one reaches the options.
TEST(UserOptions, ParsedUpFrontAndBadNumbersNamed) {
  auto parse = [](std::vector<std::string> words) {
    words.insert(words.begin(), "facet-eval");
    std::vector<char*> argv;
    for (std::string& w : words) argv.push_back(w.data());
    const hal::Args args(int(argv.size()), argv.data(), {"user-no-eye-views", "user-labels-only"},
                         {"user-ferns", "user-rounds", "user-keep-d", "user-capture-weight", "user-prompt-prior",
                          "user-neutral-prior", "user-model-expressions", "user-keep-d-expression", "user-label-source",
                          "user-label-oracle"});
    return per_user_options(args);
  };
  const PerUserOptions defaults = parse({});
  EXPECT_EQ(defaults.rounds, 1);
  EXPECT_EQ(defaults.capture_inits, 9);
  EXPECT_EQ(defaults.train.train.ferns, train::UserTrainOptions().train.ferns);
  const PerUserOptions set = parse({"--user-ferns", "40", "--user-rounds", "2", "--user-no-eye-views"});
  EXPECT_EQ(set.train.train.ferns, 40);
  EXPECT_EQ(set.rounds, 2);
  EXPECT_FALSE(set.set.profiler_expressions);
  EXPECT_EQ(defaults.fit.prompt_prior, train::UserFitOptions().prompt_prior);
  EXPECT_EQ(defaults.set.keep_displacement_expression, train::UserSetOptions().keep_displacement_expression);
  const PerUserOptions priors = parse({"--user-prompt-prior", "20", "--user-neutral-prior", "0", "--user-model-expressions",
                                       "0.25", "--user-keep-d-expression", "-1"});
  EXPECT_EQ(priors.fit.prompt_prior, 20);
  EXPECT_EQ(priors.fit.neutral_prior, 0);
  EXPECT_EQ(priors.set.p_model_expression, 0.25);
  EXPECT_EQ(priors.set.keep_displacement_expression, -1);
  // --user-label-source: absent, the shipped points and no second source asked for; given, the source
  // named and the second look asked for (its value tracker too); --user-labels-only read.
  EXPECT_EQ(defaults.label_source, LabelSource::kTracker);
  EXPECT_FALSE(defaults.second_look);
  EXPECT_FALSE(defaults.labels_only);
  for (LabelSource k : {LabelSource::kTracker, LabelSource::kDlib, LabelSource::kMean}) {
    const PerUserOptions o = parse({"--user-label-source", label_source_name(k), "--user-labels-only"});
    EXPECT_EQ(o.label_source, k);
    EXPECT_TRUE(o.second_look);
    EXPECT_TRUE(o.labels_only);
  }
  for (const auto& [option, value] : std::vector<std::pair<std::string, std::string>>{
           {"user-ferns", "abc"}, {"user-rounds", "9"}, {"user-keep-d", "1.5"}, {"user-capture-weight", "x"},
           {"user-prompt-prior", "-1"}, {"user-neutral-prior", "lots"}, {"user-model-expressions", "2"},
           {"user-keep-d-expression", "-2"}, {"user-label-source", "dlib2"}, {"user-label-source", ""}}) {
    try {
      parse({"--" + option, value});
      ADD_FAILURE() << "--" << option << " " << value << " was accepted";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find("--" + option), std::string::npos) << e.what();
    }
  }
  // A second source and an oracle at once: refused (the oracle would replace the source's points).
  EXPECT_THROW(parse({"--user-label-source", "dlib", "--user-label-oracle", "truth"}), std::runtime_error);
}

}  // namespace
}  // namespace facet::tracker::tools
