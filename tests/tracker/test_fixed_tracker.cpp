// The Tracker with the fixed-point cascade (TrackerOptions::fixed_point, the firmware default) on the
// franck clip: it tracks like the float reference, and its landmarks stay close to the float ones.
// And with the firmware's settings (DEM on its worker thread), a tracked frame allocates nothing on
// the tracking thread once warmed up. Tracked frames run the tracking cascade.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <thread>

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
  qo.fixed_point = true;  // loads tracker/models/landmarks_detect.qmodel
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
  for (int i = 0; i < 60; ++i) {
    auto f = (*cam)->next(std::chrono::milliseconds(5000));
    ASSERT_TRUE(f.has_value()) << f.error().message;
    auto a = (*flt)->track(**f);
    auto b = (*fix)->track(**f);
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
  std::printf("fixed vs float: %.3f %% of the outer-eye distance over %d frames\n", 100 * dist / iod, both);
}

// Plain, and with test-time mirroring in every tracked frame (its mirror band is reused).
class SteadyTracking : public ::testing::TestWithParam<bool> {};

TEST_P(SteadyTracking, AllocatesNothingOnTheTrackingThread) {
  FACET_REQUIRE_DATA("video/franck.mp4");
  TrackerOptions o;
  o.fixed_point = true;
  o.dem_async = true;  // the firmware setting: DEM solves on the tracker's worker thread
  o.mirror_tracking = GetParam();
  auto tracker = Tracker::create(o);
  ASSERT_TRUE(tracker.has_value()) << tracker.error().message;
  auto cam = hal::open_camera("replay:" + test::data_dir() + "/video/franck.mp4?pace=fast");
  ASSERT_TRUE(cam.has_value()) << cam.error().message;
  ASSERT_TRUE((*cam)->start().has_value());
  // Counted: frames in state tracking that ran no detector (a detection is a re-acquisition, and
  // OpenCV's cascade allocates), after 20 frames of warm-up. The run goes on until DEM has been
  // adopted (the focal length moved) and then 40 frames more, so the hand-over to the worker and
  // the adoption of its result (a new identity for the refit) are inside the counted window.
  long allocations = 0;
  int counted = 0, after_dem = 0;
  float first_focal = 0;
  bool dem_adopted = false;
  for (int i = 0; i < 4000 && after_dem < 40; ++i) {
    auto f = (*cam)->next(std::chrono::milliseconds(5000));
    ASSERT_TRUE(f.has_value()) << f.error().message;
    // Frames a little apart, like a camera's: a solve spans a few hundred fast-paced frames
    // when the machine is loaded, and a camera never delivers that many in one solve.
    if (i >= 20) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    const long before = test::allocation_count();
    auto r = (*tracker)->track(**f);
    const long used = test::allocation_count() - before;
    ASSERT_TRUE(r.has_value()) << r.error().message;
    if (i == 0) first_focal = r->focal_px;
    dem_adopted |= r->focal_px != first_focal;
    after_dem += dem_adopted;
    if (i >= 20 && r->state == TrackState::kTracking && r->times_us.detect == 0) {
      allocations += used;
      ++counted;
      EXPECT_EQ(used, 0) << "frame " << i;
    }
  }
  EXPECT_TRUE(dem_adopted) << "DEM never finished: the counted window did not include its hand-over";
  EXPECT_GE(counted, 40);
  EXPECT_EQ(allocations, 0);
  // The counter does count on this thread: a vector allocates.
  const long mid = test::allocation_count();
  std::vector<int> probe(100);
  EXPECT_GT(test::allocation_count(), mid);
  EXPECT_EQ(probe.size(), 100u);
}

INSTANTIATE_TEST_SUITE_P(FixedTracker, SteadyTracking, ::testing::Values(false, true),
                         [](const ::testing::TestParamInfo<bool>& p) { return p.param ? "Mirrored" : "Plain"; });

// Two cascades (docs/experiments/2026-12-18-regressor.md): a detection's frame runs the detection cascade only, the tracked
// frames after it the tracking cascade (TrackerOptions::tracking_regressor_path). Against a
// tracker whose detection cascade does both ("none"): the same landmarks in the detection's frame,
// other landmarks in the tracked frames.
TEST(FixedTracker, TrackedFramesRunTheTrackingCascade) {
  FACET_REQUIRE_DATA("video/franck.mp4");
  auto make = [](const std::string& track_model) {
    TrackerOptions o;
    o.fixed_point = true;
    o.dem_async = false;
    o.tracking_regressor_path = track_model;
    return Tracker::create(o);
  };
  auto two = make(""), one = make("none");
  ASSERT_TRUE(two.has_value()) << two.error().message;
  ASSERT_TRUE(one.has_value()) << one.error().message;
  auto cam = hal::open_camera("replay:" + test::data_dir() + "/video/franck.mp4?pace=fast");
  ASSERT_TRUE(cam.has_value()) << cam.error().message;
  ASSERT_TRUE((*cam)->start().has_value());
  for (int i = 0; i < 6; ++i) {
    auto f = (*cam)->next(std::chrono::milliseconds(5000));
    ASSERT_TRUE(f.has_value()) << f.error().message;
    auto a = (*two)->track(**f), b = (*one)->track(**f);
    ASSERT_TRUE(a.has_value() && b.has_value());
    ASSERT_EQ(a->state, TrackState::kTracking) << "frame " << i;
    ASSERT_EQ(b->state, TrackState::kTracking) << "frame " << i;
    double d = 0;
    for (size_t k = 0; k < kNumLandmarks; ++k)
      d += std::hypot(a->landmarks[k].x - b->landmarks[k].x, a->landmarks[k].y - b->landmarks[k].y);
    if (i == 0) EXPECT_EQ(d, 0.0) << "the detection's frame";
    else EXPECT_GT(d / kNumLandmarks, 0.05) << "tracked frame " << i << ": mean px between the two trackers";
  }
}

TEST(FixedTracker, MissingTrackingCascadeNamesTheFile) {
  TrackerOptions o;
  o.fixed_point = true;
  o.tracking_regressor_path = "/nonexistent/track.qmodel";
  auto tracker = Tracker::create(o);
  ASSERT_FALSE(tracker.has_value());
  EXPECT_NE(tracker.error().message.find("/nonexistent/track.qmodel"), std::string::npos) << tracker.error().message;
}
