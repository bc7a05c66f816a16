// The per-user mode in facetd's run (calibrate.h make_run_tracker, user_tracker.h): nothing changes
// for a user who never calibrated — no user selected, or a selected user whose file is absent or
// refused, gives exactly the generic Tracker's results — and create_user_tracker refuses a profile
// that does not fit, naming the part.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>

#include "calibrate.h"
#include "facet/firmware/user_file.h"
#include "facet/hal/camera.h"
#include "facet/tracker/face_model.h"
#include "facet/tracker/user_tracker.h"
#include "test_data.h"

namespace facet::firmware {
namespace {

std::vector<tracker::TrackResult> run(tracker::Tracker& t, int frames) {
  auto cam = hal::open_camera("replay:" + test::data_dir() + "/video/franck.mp4?pace=fast");
  EXPECT_TRUE(cam) << cam.error().message;
  std::vector<tracker::TrackResult> out;
  if (!cam || !(*cam)->start()) return out;
  for (int i = 0; i < frames; ++i) {
    auto f = (*cam)->next(std::chrono::milliseconds(5000));
    if (!f) break;
    auto r = t.track(**f);
    EXPECT_TRUE(r) << r.error().message;
    if (r) out.push_back(*r);
  }
  return out;
}

void expect_same(const std::vector<tracker::TrackResult>& a, const std::vector<tracker::TrackResult>& b) {
  ASSERT_EQ(a.size(), b.size());
  int tracked = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].state, b[i].state) << i;
    EXPECT_EQ(a[i].rotation, b[i].rotation) << i;
    EXPECT_EQ(a[i].translation_mm, b[i].translation_mm) << i;
    EXPECT_EQ(a[i].blendshapes, b[i].blendshapes) << i;
    EXPECT_EQ(a[i].focal_px, b[i].focal_px) << i;
    for (int k = 0; k < tracker::kNumLandmarks; ++k) {
      EXPECT_EQ(a[i].landmarks[size_t(k)].x, b[i].landmarks[size_t(k)].x) << i;
      EXPECT_EQ(a[i].landmarks[size_t(k)].y, b[i].landmarks[size_t(k)].y) << i;
    }
    tracked += a[i].state == tracker::TrackState::kTracking;
  }
  EXPECT_GT(tracked, int(a.size()) / 2);  // the clip's face was tracked: the comparison means something
}

TrackerConfig deterministic() {
  TrackerConfig c;
  c.dem_async = false;
  return c;
}

TEST(UserRun, NoUserOrAnUnusableFileIsExactlyTheGenericTracker) {
  FACET_REQUIRE_DATA("video/franck.mp4");
  const std::string dir = test::scratch_dir("user_run");
  std::ofstream(user_file_path(dir, "broken"), std::ios::binary) << "FACETUSR and then nothing useful";
  auto generic = tracker::Tracker::create(deterministic());
  ASSERT_TRUE(generic) << generic.error().message;
  const auto want = run(**generic, 90);
  for (const char* user : {"", "nobody", "broken"}) {
    SCOPED_TRACE(user);
    auto t = make_run_tracker(deterministic(), user, dir);
    ASSERT_TRUE(t) << t.error().message;
    expect_same(run(**t, 90), want);
  }
}

TEST(UserRun, AProfileThatDoesNotFitIsRefusedNamingThePart) {
  const TrackerConfig c = deterministic();
  const std::string shipped = tracker::tracker_model_paths(c).tracking;
  if (!std::filesystem::exists(shipped)) GTEST_SKIP() << "no shipped tracking cascade " << shipped;
  std::ifstream in(shipped, std::ios::binary);
  tracker::UserProfile p;
  p.tracking_cascade.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  p.focal_px = 800, p.width = 640, p.height = 480;
  p.identity.assign(3, 0.0);  // the face model has more modes
  auto r = tracker::create_user_tracker(c, p);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("user identity"), std::string::npos) << r.error().message;
  // The right mode count: a valid profile (the shipped cascade standing in for a user's).
  auto fm = tracker::FaceModel::load(tracker::tracker_model_paths(c).face_model);
  ASSERT_TRUE(fm) << fm.error().message;
  p.identity.assign(size_t(fm->num_identity()), 0.0);
  auto ok = tracker::create_user_tracker(c, p);
  ASSERT_TRUE(ok) << ok.error().message;
  EXPECT_EQ((*ok)->active(), tracker::ActiveModel::kProbation);
  p.tracking_cascade.resize(p.tracking_cascade.size() / 2);
  r = tracker::create_user_tracker(c, p);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("user cascade"), std::string::npos) << r.error().message;
}

// facetd --calibrate --unguided N: no prompts; the N frames watched (each shown through on_frame),
// the frames picked from them, then the usual end. With more frames required than 40 can give, the
// calibration is refused after the capture (before the fit), naming the count, and writes nothing.
TEST(UserRun, AnUnguidedCalibrationWatchesTheFramesAndPicksSomeWithoutPrompts) {
  FACET_REQUIRE_DATA("video/franck.mp4");
  const std::string dir = test::scratch_dir("user_unguided");
  CalibrateRequest rq;
  rq.name = "franck";
  rq.users_dir = dir;
  rq.camera_uri = "replay:" + test::data_dir() + "/video/franck.mp4?pace=fast";
  rq.tracker = deterministic();
  rq.unguided_frames = 40;
  rq.min_frames = 1000;
  std::vector<CalibrationProgress> posts;
  int frames = 0, tracked = 0;
  rq.on_progress = [&](const CalibrationProgress& p) { posts.push_back(p); };
  rq.on_frame = [&](const hal::FramePtr& f, const tracker::TrackResult& r, const CalibrationProgress& p) {
    ++frames;
    tracked += r.state == tracker::TrackState::kTracking;
    EXPECT_TRUE(f);
    EXPECT_EQ(p.prompt, "unguided");
    EXPECT_EQ(p.watched, frames);  // frames watched so far, of 40
    EXPECT_EQ(p.watch, 40);
    EXPECT_LE(p.accepted, frames);  // kept so far
  };
  const std::atomic<bool> cancel{false};
  EXPECT_EQ(run_calibration(rq, cancel), 1);
  EXPECT_EQ(frames, 40);
  EXPECT_GT(tracked, 30);
  ASSERT_FALSE(posts.empty());
  EXPECT_EQ(posts.front().prompt, "unguided");
  EXPECT_EQ(posts.back().state, "refused");
  // 40 frames of one still pose: the frontal bin's 3 frames (12 apart) and a few expressions.
  EXPECT_GE(posts.back().captured, 1);
  EXPECT_LE(posts.back().captured, 40);
  EXPECT_NE(posts.back().message.find("frames accepted"), std::string::npos) << posts.back().message;
  EXPECT_FALSE(std::filesystem::exists(user_file_path(dir, "franck")));
}

}  // namespace
}  // namespace facet::firmware
