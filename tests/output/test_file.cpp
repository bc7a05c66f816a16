#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/videoio.hpp>

#include "facet/output/file_sink.h"
#include "facet/output/sink.h"
#include "pose_fixtures.h"
#include "test_data.h"

using namespace facet;
using namespace facet::output;
using nlohmann::json;

namespace {

const bool kRegistered = (register_builtin_sinks(), true);

// A grey (or BGR) frame of w×h with a flat value.
hal::FramePtr make_frame(int w, int h, bool bgr) {
  auto f = std::make_shared<hal::Frame>();
  size_t luma = size_t(w) * h, native = bgr ? luma * 3 : 0;
  auto storage = std::make_shared<hal::HeapStorage>(luma + native);
  std::memset(storage->bytes.get(), 60, luma + native);
  f->luma = {storage->bytes.get(), w, h, w};
  if (bgr) {
    f->native_format = hal::PixelFormat::kBgr;
    f->native = {storage->bytes.get() + luma, native};
    f->native_width = w;
    f->native_height = h;
  }
  f->storage = storage;
  return f;
}

template <size_t N>
void expect_same(const std::array<float, N>& a, const std::array<float, N>& b, const char* what) {
  for (size_t i = 0; i < N; ++i) EXPECT_EQ(std::memcmp(&a[i], &b[i], sizeof(float)), 0) << what << "[" << i << "]";
}

}  // namespace

TEST(FileSink, JsonLinesRoundTrip) {
  std::string dir = test::scratch_dir("file_jsonl");
  auto s = create_sink("file", {{"jsonl", dir + "/sub/results.jsonl"}, {"video", ""}});
  ASSERT_TRUE(s) << s.error().message;
  ASSERT_TRUE((*s)->open());
  tracker::TrackResult a = test::golden_result();
  a.confidence = 0.123456789f;  // not exactly representable in short decimal
  tracker::TrackResult b = a;
  b.seq += 1;
  b.state = tracker::TrackState::kLost;
  b.blendshapes[3] = 1.0f / 3.0f;
  ASSERT_TRUE((*s)->publish(a, nullptr));
  ASSERT_TRUE((*s)->publish(b, nullptr));
  (*s)->close();
  std::ifstream in(dir + "/sub/results.jsonl");
  std::string line;
  std::vector<tracker::TrackResult> back;
  while (std::getline(in, line)) {
    json j = json::parse(line);
    EXPECT_EQ(j["state"], back.empty() ? "tracking" : "lost");
    if (back.empty()) {
      EXPECT_NEAR(j["pose"]["yaw"].get<double>(), 20, 1e-3);
    } else {  // not tracking: no pose at all (not yaw 180° from an identity rotation)
      EXPECT_TRUE(j["pose"].is_null()) << j["pose"].dump();
      EXPECT_TRUE(j["rotation"].is_null());
      EXPECT_TRUE(j["translation_mm"].is_null());
    }
    auto r = result_from_json(j);
    ASSERT_TRUE(r) << r.error().message;
    back.push_back(*r);
  }
  ASSERT_EQ(back.size(), 2u);
  const tracker::TrackResult* want[2] = {&a, &b};
  for (int k = 0; k < 2; ++k) {
    const auto& w = *want[k];
    const auto& g = back[size_t(k)];
    EXPECT_EQ(g.seq, w.seq);
    EXPECT_EQ(g.capture_ns, w.capture_ns);
    EXPECT_EQ(g.done_ns, w.done_ns);
    EXPECT_EQ(g.state, w.state);
    EXPECT_EQ(g.faces_seen, w.faces_seen);
    EXPECT_EQ(std::memcmp(&g.confidence, &w.confidence, 4), 0);
    if (w.state == tracker::TrackState::kTracking) {
      expect_same(g.rotation, w.rotation, "rotation");
      expect_same(g.translation_mm, w.translation_mm, "translation");
    } else {  // read back as "no pose": the defaults
      EXPECT_EQ(g.rotation, (std::array<float, 4>{1, 0, 0, 0}));
      EXPECT_EQ(g.translation_mm, (std::array<float, 3>{0, 0, 0}));
    }
    expect_same(g.blendshapes, w.blendshapes, "blendshapes");
    for (int i = 0; i < tracker::kNumLandmarks; ++i) {
      EXPECT_EQ(g.landmarks[size_t(i)].x, w.landmarks[size_t(i)].x);
      EXPECT_EQ(g.landmarks[size_t(i)].y, w.landmarks[size_t(i)].y);
    }
    EXPECT_EQ(g.focal_px, w.focal_px);
    EXPECT_EQ(g.frame_width, w.frame_width);
    EXPECT_EQ(g.frame_height, w.frame_height);
    EXPECT_EQ(g.times_us.regress, w.times_us.regress);
    EXPECT_EQ(g.times_us.post_process, w.times_us.post_process);
  }
  EXPECT_EQ((*s)->counters().published, 2u);
}

TEST(FileSink, ResultFromJsonNamesTheBadField) {
  json j = result_to_json(test::golden_result());
  j["landmarks"].erase(0);
  auto r = result_from_json(j);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("result.landmarks"), std::string::npos);
  json k = result_to_json(test::golden_result());
  k["blendshapes"].erase("jawOpen");
  auto q = result_from_json(k);
  ASSERT_FALSE(q);
  EXPECT_NE(q.error().message.find("result.blendshapes.jawOpen"), std::string::npos);
}

TEST(FileSink, OverlayVideoDrawsOnTheFrame) {
  std::string dir = test::scratch_dir("file_video");
  for (bool bgr : {false, true}) {
    std::string path = dir + (bgr ? "/bgr.avi" : "/luma.avi");
    auto s = create_sink("file", {{"jsonl", ""}, {"video", path}, {"fps", 10}});
    ASSERT_TRUE(s) << s.error().message;
    ASSERT_TRUE((*s)->open());
    tracker::TrackResult r = test::golden_result();
    for (auto& p : r.landmarks) p = {320.f, 240.f};  // all 68 on the image centre
    for (int k = 0; k < 4; ++k) ASSERT_TRUE((*s)->publish(r, make_frame(640, 480, bgr)));
    ASSERT_TRUE((*s)->publish(r, nullptr));  // no frame: no video frame
    (*s)->close();
    cv::VideoCapture cap(path);
    ASSERT_TRUE(cap.isOpened()) << path;
    cv::Mat img;
    int frames = 0, cols = 0;
    cv::Vec3b centre, corner;
    while (cap.read(img)) {
      ++frames;
      cols = img.cols;
      centre = img.at<cv::Vec3b>(240, 322);  // inside a landmark dot (radius 2) — green
      corner = img.at<cv::Vec3b>(470, 630);  // untouched background — grey 60
    }
    EXPECT_EQ(frames, 4) << path;
    EXPECT_EQ(cols, 640);
    EXPECT_GT(int(centre[1]), int(centre[2]) + 60) << path;  // G ≫ R (MJPEG is lossy)
    EXPECT_NEAR(int(corner[1]), 60, 12) << path;
  }
}

TEST(FileSink, DefaultMp4IsWritten) {
  std::string dir = test::scratch_dir("file_mp4");
  auto s = create_sink("file", {{"jsonl", dir + "/r.jsonl"}, {"video", dir + "/o.mp4"}});
  ASSERT_TRUE(s);
  ASSERT_TRUE((*s)->open());
  for (int k = 0; k < 3; ++k) ASSERT_TRUE((*s)->publish(test::golden_result(), make_frame(320, 240, true)));
  (*s)->close();
  cv::VideoCapture cap(dir + "/o.mp4");
  ASSERT_TRUE(cap.isOpened());
  cv::Mat img;
  ASSERT_TRUE(cap.read(img));
  EXPECT_EQ(img.cols, 320);
}

TEST(FileSink, VideoTakesTheCameraFrameRateUnlessGiven) {
  std::string dir = test::scratch_dir("file_fps");
  hal::CameraInfo camera;
  camera.fps = 24;
  for (bool given : {false, true}) {
    const std::string path = dir + (given ? "/given.avi" : "/camera.avi");
    json o = {{"jsonl", ""}, {"video", path}};
    if (given) o["fps"] = 10;
    auto s = create_sink("file", o);
    ASSERT_TRUE(s) << s.error().message;
    (*s)->set_source(camera);
    ASSERT_TRUE((*s)->open());
    for (int k = 0; k < 2; ++k) ASSERT_TRUE((*s)->publish(test::golden_result(), make_frame(64, 48, false)));
    (*s)->close();
    cv::VideoCapture cap(path);
    ASSERT_TRUE(cap.isOpened()) << path;
    EXPECT_NEAR(cap.get(cv::CAP_PROP_FPS), given ? 10.0 : 24.0, 0.01) << path;
  }
}

TEST(FileSink, BadOptionsNameTheField) {
  struct Case {
    json options;
    std::string expect;
  };
  const Case cases[] = {
      {{{"fps", 0}}, "sinks.file.fps: 0 is out of range"},
      {{{"fps", "30"}}, "sinks.file.fps: expected a number"},
      {{{"top_blendshapes", 53}}, "sinks.file.top_blendshapes: 53 is out of range [0, 52]"},
      {{{"jsonl", ""}, {"video", ""}}, "sinks.file.jsonl: and video are both empty"},
      {{{"path", "x"}}, "sinks.file.path: unknown field"},
  };
  for (const auto& c : cases) {
    auto s = create_sink("file", c.options);
    ASSERT_FALSE(s) << c.options.dump();
    EXPECT_NE(s.error().message.find(c.expect), std::string::npos) << s.error().message;
  }
}

// facetd retries a sink whose open() failed (firmware/loop.h): a failed open leaves nothing
// behind (no descriptor, no rotated file), and a later open works.
TEST(FileSink, OpenAfterAFailedOpenLeaksNothing) {
  std::string dir = test::scratch_dir("file_reopen");
  std::ofstream(dir + "/blocker") << "a file where the video's folder should be";
  auto s = create_sink("file", {{"jsonl", dir + "/r.jsonl"}, {"video", dir + "/blocker/o.mp4"}});
  ASSERT_TRUE(s) << s.error().message;
  auto fds = [] {
    size_t n = 0;
    for (auto it = std::filesystem::directory_iterator("/proc/self/fd"); it != std::filesystem::directory_iterator(); ++it) ++n;
    return n;
  };
  const size_t before = fds();
  for (int k = 0; k < 3; ++k) EXPECT_FALSE((*s)->open());
  EXPECT_LE(fds(), before + 1);  // at most the one descriptor the next open() replaces
  EXPECT_FALSE(std::filesystem::exists(dir + "/r.1.jsonl"));  // the empty file was never rotated
  std::filesystem::remove(dir + "/blocker");
  ASSERT_TRUE((*s)->open());
  ASSERT_TRUE((*s)->publish(test::golden_result(), nullptr));
  (*s)->close();
  EXPECT_EQ(fds(), before);
  std::ifstream in(dir + "/r.jsonl");
  std::string line;
  ASSERT_TRUE(std::getline(in, line));
  EXPECT_EQ(json::parse(line)["seq"], 70001);
}
