// The Tracker state machine on the franck clip through the replay camera: it acquires the face, a
// 2-second black gap (a covered lens) is noticed, and tracking resumes within a few frames after it.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <thread>

#include "facet/hal/camera.h"
#include "facet/tracker/regressor.h"
#include "facet/tracker/tracker.h"
#include "test_data.h"

using namespace facet;
using namespace facet::tracker;

TEST(Tracker, RecoversAfterTwoSecondBlackGap) {
  FACET_REQUIRE_DATA("video/franck.mp4");
  if (!std::filesystem::exists(default_regressor_path())) GTEST_SKIP() << "no shipped model " << default_regressor_path();
  TrackerOptions opt;
  opt.fixed_point = false;
  opt.dem_async = false;  // deterministic
  auto tracker = Tracker::create(opt);
  ASSERT_TRUE(tracker.has_value()) << tracker.error().message;
  // franck.mp4 is 24 fps: frames 60..107 (2 s) black.
  auto cam = hal::open_camera("replay:" + test::data_dir() + "/video/franck.mp4?pace=fast&black_at=60&black_count=48");
  ASSERT_TRUE(cam.has_value()) << cam.error().message;
  ASSERT_TRUE((*cam)->start().has_value());
  std::vector<TrackState> states;
  for (int i = 0; i < 140; ++i) {
    auto f = (*cam)->next(std::chrono::milliseconds(5000));
    ASSERT_TRUE(f.has_value()) << f.error().message;
    auto r = (*tracker)->track(**f);
    ASSERT_TRUE(r.has_value()) << r.error().message;
    states.push_back(r->state);
    if (r->state == TrackState::kTracking) {
      EXPECT_GT(r->confidence, 0.f);
      const auto& q = r->rotation;
      EXPECT_NEAR(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3], 1.f, 1e-3f);
    }
  }
  // Acquired before the gap and held for most of it.
  int tracked_before = 0;
  for (int i = 10; i < 60; ++i) tracked_before += states[size_t(i)] == TrackState::kTracking;
  EXPECT_GE(tracked_before, 45);
  // The black frames are not tracked (noticed at once: a flat frame has no texture).
  for (int i = 61; i < 108; ++i) EXPECT_NE(states[size_t(i)], TrackState::kTracking) << "black frame " << i;
  // Back within 5 frames of the gap's end, and held.
  int first = -1;
  for (int i = 108; i < 140 && first < 0; ++i)
    if (states[size_t(i)] == TrackState::kTracking) first = i;
  ASSERT_GE(first, 108);
  EXPECT_LE(first, 112);
  // And held after recovery (before the refit fix it dropped the face again: 16 of 28 frames).
  int held = 0;
  for (int i = first; i < 140; ++i) held += states[size_t(i)] == TrackState::kTracking;
  EXPECT_GE(held, (140 - first) * 9 / 10);
}

TEST(Tracker, BackgroundDemIsAdopted) {
  FACET_REQUIRE_DATA("video/franck.mp4");
  TrackerOptions opt;
  opt.dem_async = true;  // the firmware's setting
  auto tracker = Tracker::create(opt);
  ASSERT_TRUE(tracker.has_value()) << tracker.error().message;
  auto cam = hal::open_camera("replay:" + test::data_dir() + "/video/franck.mp4?pace=fast");
  ASSERT_TRUE(cam.has_value()) << cam.error().message;
  ASSERT_TRUE((*cam)->start().has_value());
  float first_focal = 0;
  int tracked = 0, frames = 0;
  bool adopted = false;
  // The first 120 frames must track; then run on (up to the clip's 4800 frames) until the worker's
  // result shows: no wall-clock assumption about how fast the solve finishes.
  for (; frames < 4800 && !(frames >= 120 && adopted); ++frames) {
    auto f = (*cam)->next(std::chrono::milliseconds(5000));
    ASSERT_TRUE(f.has_value()) << f.error().message;
    auto r = (*tracker)->track(**f);
    ASSERT_TRUE(r.has_value()) << r.error().message;
    if (frames == 0) first_focal = r->focal_px;
    if (frames < 120) tracked += r->state == TrackState::kTracking;
    adopted |= r->focal_px != first_focal;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));  // a camera's pace, roughly
  }
  EXPECT_GE(tracked, 110);
  const int focal_changes = adopted ? 1 : 0;
  EXPECT_GT(focal_changes, 0) << "the background DEM result (focal length search) was never adopted";
}

// A known camera (TrackerOptions::camera, issue 32): f is the camera's at the frame's size on every
// frame, through DEM's updates; the same frames with the camera unknown move f (DEM's search).
TEST(Tracker, KnownCameraHoldsItsFocal) {
  FACET_REQUIRE_DATA("video/franck.mp4");
  std::vector<float> focal[2];
  CameraIntrinsics cam{60, 0};
  for (int known = 0; known < 2; ++known) {
    TrackerOptions opt;
    opt.dem_async = false;  // deterministic: DEM updates in line
    if (known) opt.camera = cam;
    auto tracker = Tracker::create(opt);
    ASSERT_TRUE(tracker.has_value()) << tracker.error().message;
    auto src = hal::open_camera("replay:" + test::data_dir() + "/video/franck.mp4?pace=fast");
    ASSERT_TRUE(src.has_value()) << src.error().message;
    ASSERT_TRUE((*src)->start().has_value());
    int tracked = 0;
    for (int i = 0; i < 150; ++i) {
      auto f = (*src)->next(std::chrono::milliseconds(5000));
      ASSERT_TRUE(f.has_value()) << f.error().message;
      auto r = (*tracker)->track(**f);
      ASSERT_TRUE(r.has_value()) << r.error().message;
      tracked += r->state == TrackState::kTracking;
      focal[known].push_back(r->focal_px);
      if (known) {
        ASSERT_NEAR(r->focal_px, cam.focal_px(r->frame_width, r->frame_height), 1e-3) << "frame " << i;
      }
    }
    EXPECT_GE(tracked, 140) << (known ? "known" : "unknown") << " camera";
  }
  EXPECT_NE(focal[0].front(), focal[0].back()) << "DEM did not re-estimate f with the camera unknown";
}

// Hostile input to the runtime: frames one pixel high or wide are searched (no face), not thrown
// out of track(); a model path that names a folder is an error naming it, not a thrown ios_failure.
TEST(TrackerRobustness, OnePixelHighOrWideFramesAreSearchedNotThrown) {
  const TrackerModelPaths paths = tracker_model_paths(TrackerOptions());
  if (!std::filesystem::exists(paths.detect)) GTEST_SKIP() << "no shipped model " << paths.detect;
  TrackerOptions opt;
  opt.dem_async = false;
  auto tracker = Tracker::create(opt);
  ASSERT_TRUE(tracker.has_value()) << tracker.error().message;
  std::vector<uint8_t> px(4096, 128);
  for (auto [w, h] : {std::pair{640, 1}, std::pair{1, 480}, std::pair{1, 1}}) {
    SCOPED_TRACE(std::to_string(w) + "x" + std::to_string(h));
    hal::Frame f;
    f.luma = {px.data(), w, h, w};
    auto r = (*tracker)->track(f);
    ASSERT_TRUE(r.has_value()) << r.error().message;
    EXPECT_EQ(r->state, TrackState::kSearching);
  }
}

TEST(TrackerRobustness, AModelPathThatIsAFolderIsAnErrorNamingIt) {
  const std::string dir = test::scratch_dir("model_dir");
  for (int which = 0; which < 2; ++which) {
    TrackerOptions opt;
    (which == 0 ? opt.regressor_path : opt.face_model_path) = dir;
    if (which == 1 && !std::filesystem::exists(tracker_model_paths(opt).detect)) continue;
    auto t = Tracker::create(opt);
    ASSERT_FALSE(t.has_value()) << which;
    EXPECT_EQ(t.error().code, EISDIR) << t.error().message;
    EXPECT_NE(t.error().message.find(dir), std::string::npos) << t.error().message;
  }
}
