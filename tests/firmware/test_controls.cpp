// User controls applied by the loop: per-shape gain and the One-Euro filter.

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

// DEM re-estimates f with the head still (issue 32, franck: 432 → 579 px): the tracker's z jumps by
// the ratio, and the smoothed z must jump with it rather than glide (the sinks' neutral follows f).
TEST(Controls, SmoothedDepthFollowsAFocalChange) {
  Controls ctl(ControlsConfig{});  // facetd's default smoothing
  int64_t t = 0;
  for (int i = 0; i < 30; ++i, t += 33333333) {
    auto r = tracked(t);
    r.focal_px = 432;
    r.translation_mm = {30, -12, 470};
    ctl.apply(r);
  }
  auto r = tracked(t);
  r.focal_px = 579;
  r.translation_mm = {30, -12, float(470.0 * 579 / 432)};  // the same image at the new f
  ctl.apply(r);
  EXPECT_NEAR(r.translation_mm[2], 470.0 * 579 / 432, 1e-2);
  EXPECT_NEAR(r.translation_mm[0], 30, 1e-3);
}

}  // namespace
}  // namespace facet::firmware
