// The Tracker with the fixed-point cascade (TrackerOptions::fixed_point, the firmware default) on the
// franck clip: it tracks like the float reference, and its landmarks stay close to the float ones.
// (Allocations per tracked frame are counted and printed, not asserted: the post-processing after
// the regressor still allocates; the regressor itself is checked in test_fixed_golden.cpp.)
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "counting_allocator.h"
#include "facet/hal/camera.h"
#include "facet/tracker/fixed_regressor.h"
#include "facet/tracker/tracker.h"
#include "test_data.h"

using namespace facet;
using namespace facet::tracker;

TEST(FixedTracker, TracksTheClipLikeTheFloatReference) {
  FACET_REQUIRE_DATA("video/franck.mp4");
  TrackerOptions fo, qo;
  fo.fixed_point = false;
  qo.fixed_point = true;  // loads tracker/models/dde.qmodel
  fo.dem_async = qo.dem_async = false;  // deterministic
  auto flt = Tracker::create(fo);
  auto fix = Tracker::create(qo);
  ASSERT_TRUE(flt.has_value()) << flt.error().message;
  ASSERT_TRUE(fix.has_value()) << fix.error().message;
  auto cam = hal::open_camera("replay:" + test::data_dir() + "/video/franck.mp4?pace=fast");
  ASSERT_TRUE(cam.has_value()) << cam.error().message;
  ASSERT_TRUE((*cam)->start().has_value());
  int both = 0, fixed_only = 0, float_only = 0;
  double dist = 0, iod = 0;
  long tracked_allocs = 0;
  for (int i = 0; i < 60; ++i) {
    auto f = (*cam)->next(std::chrono::milliseconds(5000));
    ASSERT_TRUE(f.has_value()) << f.error().message;
    auto a = (*flt)->track(**f);
    const long before = test::allocation_count();
    auto b = (*fix)->track(**f);
    if (i >= 20 && b && b->state == TrackState::kTracking && b->times_us.detect == 0)
      tracked_allocs += test::allocation_count() - before;
    ASSERT_TRUE(a.has_value() && b.has_value());
    const bool ta = a->state == TrackState::kTracking, tb = b->state == TrackState::kTracking;
    both += ta && tb;
    fixed_only += tb && !ta;
    float_only += ta && !tb;
    if (ta && tb) {
      for (size_t k = 0; k < kNumLandmarks; ++k)
        dist += std::hypot(a->landmarks[k].x - b->landmarks[k].x, a->landmarks[k].y - b->landmarks[k].y) / kNumLandmarks;
      iod += std::hypot(a->landmarks[36].x - a->landmarks[45].x, a->landmarks[36].y - a->landmarks[45].y);
    }
  }
  EXPECT_GE(both, 50);
  EXPECT_LE(fixed_only + float_only, 5);
  ASSERT_GT(iod, 0);
  // Mean landmark distance fixed vs float, in % of the outer-eye distance: below the 8 % that
  // facet-eval video counts as the same face (measured 4.9 %: each tracker starts every frame from
  // its own previous result, so the two trajectories drift apart a little).
  EXPECT_LT(100 * dist / iod, 8.0);
  RecordProperty("fixed_vs_float_percent_iod", std::to_string(100 * dist / iod));
  std::printf("fixed vs float: %.3f %% of the outer-eye distance over %d frames; %ld allocations in tracked frames\n",
              100 * dist / iod, both, tracked_allocs);
}
