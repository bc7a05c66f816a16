// User controls: mirror, gain, recenter and the One-Euro filter.

#include <gtest/gtest.h>

#include <cmath>

#include "facet/firmware/controls.h"

namespace facet::firmware {
namespace {

using tracker::arkit_index;
using tracker::TrackResult;
using tracker::TrackState;

TrackResult tracked(int64_t t_ns) {
  TrackResult r;
  r.state = TrackState::kTracking;
  r.capture_ns = t_ns;
  r.rotation = {0, 1, 0, 0};
  return r;
}

ControlsConfig no_smoothing() {
  ControlsConfig c;
  c.smoothing.enabled = false;
  return c;
}

// Rotation by `deg` about axis (x, y, z), as w, x, y, z.
std::array<float, 4> axis_angle(float x, float y, float z, float deg) {
  float h = float(deg * M_PI / 360.0);
  return {std::cos(h), x * std::sin(h), y * std::sin(h), z * std::sin(h)};
}

std::array<float, 4> mul(const std::array<float, 4>& a, const std::array<float, 4>& b) {
  return {a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3], a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
          a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1], a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]};
}

void expect_quat_near(const std::array<float, 4>& a, const std::array<float, 4>& b) {
  float dot = std::fabs(a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]);  // q and -q are equal
  EXPECT_NEAR(dot, 1.0f, 1e-5f) << a[0] << " " << a[1] << " " << a[2] << " " << a[3];
}

TEST(Controls, MirrorSwapsSidesAndNegatesYawRollAndX) {
  auto c = no_smoothing();
  c.mirror = true;
  Controls ctl(c);
  auto r = tracked(0);
  r.blendshapes[size_t(arkit_index("eyeBlinkLeft"))] = 0.8f;
  r.blendshapes[size_t(arkit_index("eyeBlinkRight"))] = 0.1f;
  r.blendshapes[size_t(arkit_index("mouthSmileLeft"))] = 0.6f;
  r.blendshapes[size_t(arkit_index("jawOpen"))] = 0.5f;
  r.rotation = {0.9f, 0.1f, 0.3f, 0.2f};
  r.translation_mm = {12, -5, 600};
  ctl.apply(r);
  EXPECT_FLOAT_EQ(r.blendshapes[size_t(arkit_index("eyeBlinkLeft"))], 0.1f);
  EXPECT_FLOAT_EQ(r.blendshapes[size_t(arkit_index("eyeBlinkRight"))], 0.8f);
  EXPECT_FLOAT_EQ(r.blendshapes[size_t(arkit_index("mouthSmileRight"))], 0.6f);
  EXPECT_FLOAT_EQ(r.blendshapes[size_t(arkit_index("mouthSmileLeft"))], 0.0f);
  EXPECT_FLOAT_EQ(r.blendshapes[size_t(arkit_index("jawOpen"))], 0.5f);  // unsided: unchanged
  EXPECT_FLOAT_EQ(r.rotation[1], 0.1f);                                  // pitch axis kept
  EXPECT_FLOAT_EQ(r.rotation[2], -0.3f);                                 // yaw negated
  EXPECT_FLOAT_EQ(r.rotation[3], -0.2f);                                 // roll negated
  EXPECT_FLOAT_EQ(r.translation_mm[0], -12.0f);
  EXPECT_FLOAT_EQ(r.translation_mm[2], 600.0f);
}

TEST(Controls, GainScalesByShapeAndClamps) {
  auto c = no_smoothing();
  c.gain[size_t(arkit_index("jawOpen"))] = 1.5f;
  c.gain[size_t(arkit_index("browInnerUp"))] = 3.0f;
  c.gain[size_t(arkit_index("cheekPuff"))] = 0.0f;
  Controls ctl(c);
  auto r = tracked(0);
  r.blendshapes[size_t(arkit_index("jawOpen"))] = 0.4f;
  r.blendshapes[size_t(arkit_index("browInnerUp"))] = 0.5f;
  r.blendshapes[size_t(arkit_index("cheekPuff"))] = 0.7f;
  r.blendshapes[size_t(arkit_index("mouthClose"))] = 0.3f;
  ctl.apply(r);
  EXPECT_FLOAT_EQ(r.blendshapes[size_t(arkit_index("jawOpen"))], 0.6f);
  EXPECT_FLOAT_EQ(r.blendshapes[size_t(arkit_index("browInnerUp"))], 1.0f);
  EXPECT_FLOAT_EQ(r.blendshapes[size_t(arkit_index("cheekPuff"))], 0.0f);
  EXPECT_FLOAT_EQ(r.blendshapes[size_t(arkit_index("mouthClose"))], 0.3f);
}

TEST(Controls, RecenterMakesThePoseAtThatMomentTheZeroPose) {
  auto c = no_smoothing();
  c.recenter = RecenterMode::kFirstTracked;
  Controls ctl(c);
  // The camera looks at the user from 20° below: their "straight ahead" is pitched in camera terms.
  const auto rest = mul(axis_angle(1, 0, 0, 20), std::array<float, 4>{0, 1, 0, 0});
  auto r = tracked(0);
  r.rotation = rest;
  ctl.apply(r);
  EXPECT_TRUE(ctl.recentered());
  expect_quat_near(r.rotation, {0, 1, 0, 0});  // now "looking into the camera"
  // A later pure turn about the head's own vertical axis stays exactly that turn.
  auto r2 = tracked(33000000);
  r2.rotation = mul(rest, axis_angle(0, 1, 0, 30));
  ctl.apply(r2);
  expect_quat_near(r2.rotation, mul(std::array<float, 4>{0, 1, 0, 0}, axis_angle(0, 1, 0, 30)));
}

TEST(Controls, RecenterRequestWaitsForATrackedFrame) {
  Controls ctl(no_smoothing());
  ctl.request_recenter();
  auto lost = tracked(0);
  lost.state = TrackState::kLost;
  lost.rotation = axis_angle(0, 1, 0, 40);
  ctl.apply(lost);
  EXPECT_FALSE(ctl.recentered());
  auto r = tracked(1);
  r.rotation = axis_angle(0, 0, 1, 10);
  ctl.apply(r);
  EXPECT_TRUE(ctl.recentered());
  expect_quat_near(r.rotation, {0, 1, 0, 0});
}

TEST(OneEuro, SmoothsNoiseAndFollowsASustainedStep) {
  OneEuroFilter f(1.0, 0.0, 1.0);
  double t = 0, y = 0;
  EXPECT_DOUBLE_EQ(f.filter(0.0, t), 0.0);
  for (int i = 1; i <= 3; ++i) y = f.filter(1.0, t += 1.0 / 30);  // a step from 0 to 1
  EXPECT_GT(y, 0.0);
  EXPECT_LT(y, 0.8);  // lagging behind: smoothed
  for (int i = 0; i < 300; ++i) y = f.filter(1.0, t += 1.0 / 30);
  EXPECT_NEAR(y, 1.0, 1e-3);  // converged
  // A higher beta reacts faster to the same step.
  OneEuroFilter slow(1.0, 0.0, 1.0), fast(1.0, 5.0, 1.0);
  slow.filter(0, 0);
  fast.filter(0, 0);
  double ys = 0, yf = 0;
  for (int i = 1; i <= 3; ++i) {
    ys = slow.filter(1.0, i / 30.0);
    yf = fast.filter(1.0, i / 30.0);
  }
  EXPECT_GT(yf, ys);
  f.reset();
  EXPECT_DOUBLE_EQ(f.filter(5.0, t + 1), 5.0);  // after a reset the first sample passes through
}

TEST(Controls, SmoothingRestartsAfterTheFaceIsLost) {
  ControlsConfig c;
  c.smoothing.min_cutoff_hz = 0.5;
  Controls ctl(c);
  auto a = tracked(0);
  a.translation_mm = {0, 0, 500};
  ctl.apply(a);
  auto b = tracked(33000000);
  b.translation_mm = {100, 0, 500};
  ctl.apply(b);
  EXPECT_LT(b.translation_mm[0], 100.0f);  // smoothed
  auto lost = tracked(66000000);
  lost.state = TrackState::kLost;
  ctl.apply(lost);
  auto again = tracked(99000000);
  again.translation_mm = {300, 0, 500};
  ctl.apply(again);
  EXPECT_FLOAT_EQ(again.translation_mm[0], 300.0f);  // no glide from the old pose
}

}  // namespace
}  // namespace facet::firmware
