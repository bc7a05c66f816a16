// facet-eval synthetic (tools/eval_synthetic.h): the renderer's truth is the rendered face's, and
// the Tracker follows a rendered yaw sweep and a jaw ramp.
#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "facet/tracker/fitter.h"
#include "facet/tracker/tracker.h"
#include "model_fixture.h"
#include "synthetic_source.h"
#include "test_data.h"
#include "eval/eval_synthetic.h"
#include "train/face_set.h"

namespace facet::tracker {
namespace {

using test::committed_model;
using test::dev_face;
using test::profiler;
using test::Source;
using tools::SequenceStep;

// One of the faces facet-eval synthetic picks by default (near-frontal: yaw −7.5°, pitch 3.8°, roll 7.9°).
constexpr const char* kFace = "helen_test_2988557119_1";

double inner_mouth_grey(const cv::Mat& bgr, const Landmarks2d& p) {
  std::vector<cv::Point> poly;
  for (int k = 60; k < 68; ++k) poly.emplace_back(int(std::lround(p(0, k))), int(std::lround(p(1, k))));
  cv::Mat mask = cv::Mat::zeros(bgr.size(), CV_8U), grey;
  cv::fillPoly(mask, std::vector<std::vector<cv::Point>>{poly}, cv::Scalar(255));
  cv::erode(mask, mask, cv::getStructuringElement(cv::MORPH_ELLIPSE, {3, 3}));
  cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
  EXPECT_GT(cv::countNonZero(mask), 20);
  return cv::mean(grey, mask)[0];
}

// The frame's truth: at the fit's own pose and expression the landmarks are the annotation; at a
// new pose and expression the truth pose and weights are the script's, the landmarks are
// project_landmarks of the truth, and the image shows the change (the mouth opens, dark inside).
TEST(EvalSynthetic, RendererTruthIsTheRenderedFace) {
  FACET_REQUIRE_DATA("faces-300w/dev/landmarks.tsv");
  const Source src = dev_face(kFace);
  ASSERT_FALSE(src.image.empty());
  ASSERT_EQ(train::check_fit(src.fit), train::FitCheck::kOk);
  const tools::SequenceRenderer r(profiler(), src.image, src.fit, tools::RenderMode::kRealFace);
  const Eigen::Vector3d eu = euler_deg_from_rotation(src.fit.shape.rotation);

  SequenceStep same{"same", eu.x(), eu.y(), eu.z(), src.fit.shape.expression};
  auto f0 = r.render(same);
  ASSERT_TRUE(f0.has_value()) << f0.error().to_string();
  EXPECT_LT((f0->landmarks - src.annotation).colwise().norm().maxCoeff(), 0.05);

  SequenceStep neutral{"neutral", 0, 0, 0, ExpressionVector::Zero()};
  SequenceStep moved = neutral;
  moved.yaw = 20, moved.pitch = -8, moved.roll = 5;
  moved.expression[ict_index("jawOpen")] = 0.8;
  auto fn = r.render(neutral);
  auto fm = r.render(moved);
  ASSERT_TRUE(fn.has_value() && fm.has_value());
  const Eigen::Vector3d te = euler_deg_from_rotation(fm->truth.rotation);
  EXPECT_NEAR(te.x(), 20, 1e-6);
  EXPECT_NEAR(te.y(), -8, 1e-6);
  EXPECT_NEAR(te.z(), 5, 1e-6);
  EXPECT_EQ(fm->truth.expression, moved.expression);
  const Landmarks2d proj = project_landmarks(committed_model(), src.fit.identity, src.fit.camera, fm->truth);
  EXPECT_LT((proj - fm->landmarks).colwise().norm().maxCoeff(), 1e-6);
  // The truth's mouth opens by the model's jawOpen (inner lips 62–66 apart by > 10 px at this size).
  const double gap_n = (fn->landmarks.col(66) - fn->landmarks.col(62)).norm();
  const double gap_m = (fm->landmarks.col(66) - fm->landmarks.col(62)).norm();
  EXPECT_GT(gap_m - gap_n, 10.0);
  // And the image does too: between the inner lips it is darker (the shaded mouth interior, teeth
  // included; measured 106 -> 79 grey levels).
  const double g_n = inner_mouth_grey(fn->image, fn->landmarks), g_m = inner_mouth_grey(fm->image, fm->landmarks);
  EXPECT_LT(g_m, g_n - 15) << "neutral " << g_n << ", jaw open " << g_m;
  std::printf("mouth gap %.1f -> %.1f px, inner-mouth grey %.0f -> %.0f\n", gap_n, gap_m, g_n, g_m);
}

// A short yaw sweep (±25°) and a jawOpen ramp, rendered and tracked (fixed-point firmware cascade,
// DEM in line): the tracker tracks every frame, its yaw follows the truth and its jawOpen rises
// with the truth's. Measured: 24/24 tracked, rotation error mean 3.9° (max 8.3°), yaw gain 0.85
// corr 0.997, NME 4.4 %, jawOpen gain 1.07 corr 0.93, 0.98 at the peak; the bounds are generous
// (a broken renderer truth, a mirrored yaw or a tracker that loses the face fails them).
TEST(EvalSynthetic, TrackerFollowsYawSweepAndJawRamp) {
  FACET_REQUIRE_DATA("faces-300w/dev/landmarks.tsv");
  const Source src = dev_face(kFace);
  ASSERT_FALSE(src.image.empty());
  tools::SequenceOptions so;
  so.segment_frames = 12;
  so.yaw_deg = 25;
  std::vector<SequenceStep> script;
  for (const SequenceStep& s : tools::default_sequence(so))
    if (s.segment == "yaw" || s.segment == "jawOpen") script.push_back(s);
  ASSERT_EQ(script.size(), 24u);
  TrackerOptions opt;
  opt.dem_async = false;
  auto tracker = Tracker::create(opt);
  ASSERT_TRUE(tracker.has_value()) << tracker.error().to_string();
  const tools::SequenceRenderer r(profiler(), src.image, src.fit, tools::RenderMode::kRealFace);
  std::vector<tools::FrameEval> evals;
  std::vector<double> yaw_t, yaw_y, jaw_t, jaw_y;
  const int jaw = arkit_index("jawOpen");
  for (size_t i = 0; i < script.size(); ++i) {
    auto f = r.render(script[i]);
    ASSERT_TRUE(f.has_value());
    cv::Mat grey;
    cv::cvtColor(f->image, grey, cv::COLOR_BGR2GRAY);
    hal::Frame hf;
    hf.luma = {grey.data, grey.cols, grey.rows, int(grey.step)};
    hf.sequence = i;
    auto res = (*tracker)->track(hf);
    ASSERT_TRUE(res.has_value());
    const tools::FrameEval e = tools::evaluate_frame(*f, *res);
    evals.push_back(e);
    if (!e.tracked) continue;
    if (script[i].segment == "yaw") yaw_t.push_back(e.truth_euler.x()), yaw_y.push_back(e.tracked_euler.x());
    else jaw_t.push_back(e.truth_arkit[size_t(jaw)]), jaw_y.push_back(e.tracked_arkit[size_t(jaw)]);
  }
  const tools::SyntheticSummary s = tools::summarise(evals);
  const tools::Response yr = tools::response(yaw_t, yaw_y), jr = tools::response(jaw_t, jaw_y);
  std::printf("tracked %d/%d, rotation error mean %.2f max %.2f deg, yaw gain %.2f corr %.3f, NME %.2f%%, "
              "jawOpen gain %.2f corr %.3f at peak %.2f\n",
              s.tracked, s.frames, s.rot_mean, s.rot_max, yr.gain, yr.corr, s.nme_mean, jr.gain, jr.corr,
              jr.tracked_at_peak);
  EXPECT_EQ(s.tracked, s.frames);
  EXPECT_LT(s.rot_mean, 8.0);
  EXPECT_GT(yr.corr, 0.95);
  EXPECT_GT(yr.gain, 0.6);
  EXPECT_LT(yr.gain, 1.4);
  EXPECT_LT(s.nme_mean, 8.0);
  EXPECT_GT(jr.corr, 0.8);
  EXPECT_GT(jr.tracked_at_peak, 0.3);
}

// The dev face with the largest rest-shape bias of those facet-eval synthetic picks (its expr_mae
// is the worst of the 8: 0.096).
constexpr const char* kBiasedFace = "helen_test_3160850636_1";

// The rest-shape bias (TrackerOptions::relative_to_rest, rest_offset.h). The default script
// (12 frames per exercise) and 24 frames of neutral frontal rest at the end, tracked by the
// firmware cascades with DEM in line, once with the weights relative to the person's rest and once
// as the refit gives them. At the final rest the refit reports the face's rest shape as
// expressions (measured with the tracking cascade: largest output 0.760, mouthLeft 0.158, mean over
// the observed outputs 0.0699; with the detection cascade alone, before it: mouthLeft 0.60, mean
// 0.101); relative to the rest: 0.422, 0.061, mean 0.0508 (before: mouthLeft 0.155, mean 0.061),
// while the jawOpen and blink ramps keep their peaks (0.98 and 0.14 both ways). And reset()
// forgets the rest: the frames after it are those of a fresh tracker.
TEST(EvalSynthetic, NeutralFaceReadsZeroRelativeToRest) {
  FACET_REQUIRE_DATA("faces-300w/dev/landmarks.tsv");
  const Source src = dev_face(kBiasedFace);
  ASSERT_FALSE(src.image.empty());
  tools::SequenceOptions so;
  so.segment_frames = 12;
  std::vector<SequenceStep> script = tools::default_sequence(so);
  for (int i = 0; i < 24; ++i) script.push_back({"rest", 0, 0, 0, ExpressionVector::Zero()});
  const tools::SequenceRenderer r(profiler(), src.image, src.fit, tools::RenderMode::kRealFace);
  std::vector<cv::Mat> frames;
  for (const SequenceStep& st : script) {
    auto f = r.render(st);
    ASSERT_TRUE(f.has_value());
    cv::Mat grey;
    cv::cvtColor(f->image, grey, cv::COLOR_BGR2GRAY);
    frames.push_back(grey);
  }
  auto run = [&](Tracker& t, size_t count) {
    std::vector<TrackResult> out;
    for (size_t i = 0; i < count; ++i) {
      hal::Frame hf;
      hf.luma = {frames[i].data, frames[i].cols, frames[i].rows, int(frames[i].step)};
      hf.sequence = i;
      auto res = t.track(hf);
      EXPECT_TRUE(res.has_value());
      out.push_back(res ? *res : TrackResult{});
    }
    return out;
  };
  TrackerOptions on, off;
  on.dem_async = off.dem_async = false;
  off.relative_to_rest = false;
  auto t_on = Tracker::create(on), t_off = Tracker::create(off);
  ASSERT_TRUE(t_on.has_value() && t_off.has_value());
  const std::vector<TrackResult> a = run(**t_on, frames.size()), b = run(**t_off, frames.size());
  for (size_t i = 0; i < frames.size(); ++i) EXPECT_EQ(a[i].state, TrackState::kTracking) << "frame " << i;
  // The final rest: mean tracked output per weight (truth 0).
  auto rest_means = [&](const std::vector<TrackResult>& res) {
    std::array<double, kNumBlendshapes> m{};
    int n = 0;
    for (size_t i = frames.size() - 24; i < frames.size(); ++i) {
      if (res[i].state != TrackState::kTracking) continue;
      for (int k = 0; k < kNumBlendshapes; ++k) m[size_t(k)] += res[i].blendshapes[size_t(k)];
      ++n;
    }
    EXPECT_GT(n, 20);
    for (double& v : m) v /= std::max(n, 1);
    return m;
  };
  const auto rest_on = rest_means(a), rest_off = rest_means(b);
  double max_on = 0, max_off = 0, mean_on = 0, mean_off = 0;
  int observed = 0, argmax_on = 0, argmax_off = 0;
  for (int k = 0; k < kNumBlendshapes; ++k) {
    if (!tools::arkit_observed(k)) continue;
    if (rest_on[size_t(k)] > max_on) max_on = rest_on[size_t(k)], argmax_on = k;
    if (rest_off[size_t(k)] > max_off) max_off = rest_off[size_t(k)], argmax_off = k;
    mean_on += rest_on[size_t(k)], mean_off += rest_off[size_t(k)], ++observed;
  }
  mean_on /= observed, mean_off /= observed;
  // The peaks of the jawOpen and both-eye blink ramps (the segments' middle frames).
  auto peak = [&](const std::vector<TrackResult>& res, const char* segment, const char* output) {
    double p = 0;
    for (size_t i = 0; i < script.size(); ++i)
      if (script[i].segment == segment) p = std::max(p, double(res[i].blendshapes[size_t(arkit_index(output))]));
    return p;
  };
  const double jaw_on = peak(a, "jawOpen", "jawOpen"), jaw_off = peak(b, "jawOpen", "jawOpen");
  const double blink_on = peak(a, "eyeBlink", "eyeBlinkRight"), blink_off = peak(b, "eyeBlink", "eyeBlinkRight");
  std::printf("final rest: max output %s %.3f -> %s %.3f\n", std::string(kArkitNames[size_t(argmax_off)]).c_str(), max_off,
              std::string(kArkitNames[size_t(argmax_on)]).c_str(), max_on);
  std::printf("final rest: max output %.3f -> %.3f, mean observed %.4f -> %.4f; peaks jawOpen %.2f -> %.2f, "
              "eyeBlinkRight %.2f -> %.2f\n", max_off, max_on, mean_off, mean_on, jaw_off, jaw_on, blink_off, blink_on);
  const int mouth_left = arkit_index("mouthLeft");
  std::printf("mouthLeft at the final rest %.3f -> %.3f; %s %.3f -> %.3f\n", rest_off[size_t(mouth_left)],
              rest_on[size_t(mouth_left)], std::string(kArkitNames[size_t(argmax_off)]).c_str(), max_off,
              rest_on[size_t(argmax_off)]);
  EXPECT_GT(max_off, 0.3);  // the bias this is about
  // The weight that reads most without the rest offset reads less with it (with the
  // refit's landmark weights another weight can be the largest with it on).
  EXPECT_LT(rest_on[size_t(argmax_off)], 0.9 * max_off);
  EXPECT_LT(mean_on, 0.9 * mean_off);
  EXPECT_LE(rest_on[size_t(mouth_left)], rest_off[size_t(mouth_left)]);
  EXPECT_GT(jaw_on, jaw_off - 0.05);
  EXPECT_GT(blink_on, blink_off - 0.05);

  // reset(): the next frames are a fresh tracker's (the rest estimate starts again).
  (*t_on)->reset();
  auto t_fresh = Tracker::create(on);
  ASSERT_TRUE(t_fresh.has_value());
  const std::vector<TrackResult> again = run(**t_on, 20), fresh = run(**t_fresh, 20);
  for (size_t i = 0; i < 20; ++i) EXPECT_EQ(again[i].blendshapes, fresh[i].blendshapes) << "frame " << i;
}

TEST(EvalSynthetic, ScriptAndObservedOutputs) {
  const auto steps = tools::default_sequence({});
  EXPECT_EQ(steps.size(), 240u);
  // Every segment starts and ends at rest (frontal, neutral): the next one starts where it ended.
  EXPECT_EQ(steps.front().yaw, 0);
  EXPECT_EQ(steps[24].expression.sum(), 0);
  EXPECT_FALSE(tools::arkit_observed(arkit_index("eyeLookInLeft")));
  EXPECT_FALSE(tools::arkit_observed(arkit_index("jawForward")));
  EXPECT_FALSE(tools::arkit_observed(arkit_index("tongueOut")));
  EXPECT_TRUE(tools::arkit_observed(arkit_index("jawOpen")));
  EXPECT_TRUE(tools::arkit_observed(arkit_index("eyeBlinkLeft")));
  const tools::Response r = tools::response({0, 0.5, 1, 0.5}, {0.1, 0.35, 0.6, 0.35});
  EXPECT_NEAR(r.gain, 0.5, 1e-12);
  EXPECT_NEAR(r.offset, 0.1, 1e-12);
  EXPECT_NEAR(r.corr, 1.0, 1e-12);
  EXPECT_DOUBLE_EQ(r.truth_peak, 1.0);
  EXPECT_DOUBLE_EQ(r.tracked_at_peak, 0.6);
  // A constant offset between tracked and truth rotations is removed by the relative error; a
  // tracked turn of 10° for a true one of 20° is not.
  std::vector<tools::FrameEval> seq(3);
  const Eigen::Matrix3d offset = rotation_from_euler_deg(3, -7, 2);
  for (int i = 0; i < 3; ++i) {
    seq[size_t(i)].tracked = true;
    seq[size_t(i)].truth_rotation = rotation_from_euler_deg(10.0 * i, 0, 0);
    seq[size_t(i)].tracked_rotation = seq[size_t(i)].truth_rotation * offset;
  }
  EXPECT_LT(tools::relative_rotation_error_deg(seq), 1e-6);
  seq[2].tracked_rotation = rotation_from_euler_deg(10, 0, 0) * offset;
  EXPECT_GT(tools::relative_rotation_error_deg(seq), 1.0);
}

}  // namespace
}  // namespace facet::tracker
