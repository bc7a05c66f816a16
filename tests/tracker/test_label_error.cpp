// facet-eval synthetic --per-user's label-error split (tracker/bench/eval/label_error.h): known bias,
// condition and noise parts put into labels of rotated and scaled frames come back out.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <stdexcept>

#include "eval/label_error.h"

namespace facet::tracker {
namespace {

using tools::kAll;
using tools::kJaw;
using tools::kMouth;
using tools::kNumGroups;

// A frame's truth: a random face-like cloud, rotated by `angle`, eye distance `d` (36 → 45).
Landmarks2d truth_frame(std::mt19937& rng, double angle, double d) {
  std::uniform_real_distribution<double> u(-1, 1);
  Landmarks2d p;
  for (int k = 0; k < kNumLandmarks; ++k) p.col(k) << u(rng), u(rng);
  p.col(36) << -0.5, 0, p.col(45) << 0.5, 0;
  Eigen::Matrix2d r;
  r << std::cos(angle), -std::sin(angle), std::sin(angle), std::cos(angle);
  return ((d * r * p).colwise() + Eigen::Vector2d(320, 240)).eval();
}

// Parts in the truth-normalised frame (% of the eye distance) mapped into the frame.
Landmarks2d into_frame(const Landmarks2d& truth, const Landmarks2d& part) {
  const Eigen::Vector2d e = truth.col(45) - truth.col(36);
  Eigen::Matrix2d back;  // R_i · d_i (the inverse of label_error.h's A_i)
  back << e.x(), -e.y(), e.y(), e.x();
  return back * part / 100;
}

TEST(LabelError, SplitsAKnownBiasConditionAndNoiseInRotatedScaledFrames) {
  std::mt19937 rng(7);
  std::normal_distribution<double> g(0, 1);
  Landmarks2d bias, cond_a, cond_b;
  for (int k = 0; k < kNumLandmarks; ++k) bias.col(k) << 2 + 0.1 * g(rng), -1 + 0.1 * g(rng);
  for (int k = 0; k < kNumLandmarks; ++k) cond_a.col(k) << 0.5 * g(rng), 0.5 * g(rng);
  cond_b = -cond_a;  // equal frame counts: the conditions' mean is 0, so the bias is exactly `bias`
  std::vector<Landmarks2d> truth, labels;
  std::vector<std::string> conditions;
  for (int i = 0; i < 8; ++i) {
    const bool a = i % 2 == 0;
    truth.push_back(truth_frame(rng, 0.3 * g(rng), 60 + 10 * i));
    Landmarks2d noise;
    for (int k = 0; k < kNumLandmarks; ++k) noise.col(k) << 0.3 * g(rng), 0.3 * g(rng);
    labels.push_back(noise);
    conditions.push_back(a ? "a" : "b");
  }
  // Each condition's noise made zero-mean, so that the parts are exactly the ones put in.
  for (const char* c : {"a", "b"}) {
    Landmarks2d m = Landmarks2d::Zero();
    for (size_t i = 0; i < labels.size(); ++i)
      if (conditions[i] == c) m += labels[i] / 4;
    for (size_t i = 0; i < labels.size(); ++i)
      if (conditions[i] == c) labels[i] -= m;
  }
  std::vector<Landmarks2d> noise = labels;
  for (size_t i = 0; i < labels.size(); ++i)
    labels[i] = truth[i] + into_frame(truth[i], bias + (conditions[i] == "a" ? cond_a : cond_b) + labels[i]);

  const tools::LabelErrorSplit s = tools::split_label_error(labels, truth, conditions);
  const tools::LabelErrorPart& all = s.groups[kAll];
  double nme = 0, bias_nme = 0, noise_nme = 0;
  for (size_t i = 0; i < labels.size(); ++i) {
    const double d = (truth[i].col(45) - truth[i].col(36)).norm();
    nme += 100 * (labels[i] - truth[i]).colwise().norm().mean() / d / double(labels.size());
    noise_nme += noise[i].colwise().norm().mean() / double(labels.size());
  }
  bias_nme = bias.colwise().norm().mean();
  EXPECT_NEAR(all.nme, nme, 1e-9);  // the frames' NME, as facet-eval scores it
  EXPECT_NEAR(all.bias_nme, bias_nme, 1e-9);
  EXPECT_NEAR(all.condition_nme, cond_a.colwise().norm().mean(), 1e-9);
  EXPECT_NEAR(all.noise_nme, noise_nme, 1e-9);
  EXPECT_NEAR(all.bias_sq + all.condition_sq + all.noise_sq, 1, 1e-12);
  EXPECT_GT(all.bias_sq, all.condition_sq);
  EXPECT_GT(all.condition_sq, all.noise_sq);
  for (int g2 = 1; g2 < kNumGroups; ++g2) EXPECT_GT(s.groups[size_t(g2)].nme, 0) << tools::landmark_group_name(g2);
  EXPECT_STREQ(tools::landmark_group_name(kJaw), "jaw");
  EXPECT_TRUE(tools::in_landmark_group(kMouth, 67) && !tools::in_landmark_group(kMouth, 47));

  // The oracles' labels: truth + bias holds the bias alone, truth + bias + condition no noise.
  const tools::LabelErrorSplit b = tools::split_label_error(s.truth_plus_bias, truth, conditions);
  EXPECT_NEAR(b.groups[kAll].bias_sq, 1, 1e-9);
  EXPECT_NEAR(b.groups[kAll].nme, bias_nme, 1e-9);
  const tools::LabelErrorSplit sys = tools::split_label_error(s.truth_plus_systematic, truth, conditions);
  EXPECT_NEAR(sys.groups[kAll].noise_sq, 0, 1e-9);
  EXPECT_NEAR(sys.groups[kAll].nme, all.without_noise_nme, 1e-9);

  const auto mean = tools::mean_label_error(std::vector<tools::LabelErrorSplit>{s, b});
  EXPECT_NEAR(mean[kAll].bias_nme, bias_nme, 1e-9);
  EXPECT_NE(tools::describe(all, kAll).find("group=all nme="), std::string::npos);
}

TEST(LabelError, RefusesMismatchedInputs) {
  std::mt19937 rng(1);
  const std::vector<Landmarks2d> one{truth_frame(rng, 0, 50)}, none;
  const std::vector<std::string> c1{"a"}, c2{"a", "b"};
  EXPECT_THROW(tools::split_label_error(none, none, {}), std::invalid_argument);
  EXPECT_THROW(tools::split_label_error(one, one, c2), std::invalid_argument);
  Landmarks2d flat = Landmarks2d::Zero();
  EXPECT_THROW(tools::split_label_error(std::vector<Landmarks2d>{flat}, std::vector<Landmarks2d>{flat}, c1), std::invalid_argument);
}

}  // namespace
}  // namespace facet::tracker
