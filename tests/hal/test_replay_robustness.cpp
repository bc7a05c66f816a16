// The replay camera on hostile input: damaged files end with a clear Error (never an endless
// replay, an abort or an unbounded allocation), absurd rates are refused, and a slow rate never
// makes next() wait beyond its timeout.

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "facet/hal/camera.h"
#include "test_data.h"

namespace facet::hal {
namespace {

using std::chrono::milliseconds;

// Up to `max` results of next(): the sequence numbers delivered and the error codes met, in order.
struct Events {
  std::vector<uint64_t> seqs;
  std::vector<int> errors;
};

Events drain(Camera& cam, size_t max_calls) {
  Events ev;
  EXPECT_TRUE(cam.start());
  for (size_t i = 0; i < max_calls; ++i) {
    auto f = cam.next(milliseconds(2000));
    if (f) {
      ev.seqs.push_back((*f)->sequence);
      continue;
    }
    ev.errors.push_back(f.error().code);
    if (f.error().code == ENODATA) break;
  }
  return ev;
}

TEST(ReplayRobustness, Y4mCutInsideAFrameIsAnErrorAndIsNotLooped) {
  auto dir = test::scratch_dir("y4m_cut");
  auto path = test::write_mono_y4m(dir + "/cut.y4m", 16, 8, 5, 40);
  auto cam = open_camera("replay:" + path + "?pace=fast&loop=1");
  ASSERT_TRUE(cam) << cam.error().to_string();
  auto ev = drain(**cam, 100);
  EXPECT_EQ(ev.seqs, (std::vector<uint64_t>{0, 1, 2, 3, 4}));  // played once, not replayed
  EXPECT_EQ(ev.errors, (std::vector<int>{EBADMSG, ENODATA}));
}

TEST(ReplayRobustness, UndecodableImageInAFolderIsSkippedAsBadData) {
  auto dir = test::scratch_dir("folder_bad");
  cv::Mat img(8, 8, CV_8UC3, cv::Scalar(50, 100, 150));
  for (const char* n : {"a.png", "b.png", "d.png"}) ASSERT_TRUE(cv::imwrite(dir + "/" + n, img));
  std::ofstream(dir + "/c.png") << "not a png at all";
  auto cam = open_camera("replay:" + dir + "?pace=fast");
  ASSERT_TRUE(cam) << cam.error().to_string();
  auto ev = drain(**cam, 20);
  EXPECT_EQ(ev.seqs, (std::vector<uint64_t>{0, 1, 3}));  // c.png's number is used up
  EXPECT_EQ(ev.errors, (std::vector<int>{EBADMSG, ENODATA}));
}

TEST(ReplayRobustness, AbsurdY4mHeadersAreRefusedByName) {
  auto dir = test::scratch_dir("y4m_hdr");
  struct Case {
    std::string header;
    std::string expect;
  };
  const Case cases[] = {
      {"YUV4MPEG2 W99999999999 H4 Cmono\n", "W99999999999"},
      {"YUV4MPEG2 W-5 H4 Cmono\n", "W-5"},
      {"YUV4MPEG2 W12abc H4 Cmono\n", "W12abc"},
      {"YUV4MPEG2 W8192 H8192 Cmono\n", "more than"},
      {"YUV4MPEG2 W4000 H4000 Cmono\n", "holds only"},  // 16 MB frames in a tiny file
      {"YUV4MPEG2 W4 H4 " + std::string(5000, 'X') + "\n", "header longer"},
  };
  int i = 0;
  for (const auto& c : cases) {
    std::string path = dir + "/h" + std::to_string(i++) + ".y4m";
    std::ofstream(path, std::ios::binary) << c.header << "FRAME\n" << std::string(64, 'a');
    auto cam = open_camera("replay:" + path);
    ASSERT_FALSE(cam) << c.header.substr(0, 40);
    EXPECT_NE(cam.error().message.find(c.expect), std::string::npos) << cam.error().message;
    EXPECT_NE(cam.error().message.find(path), std::string::npos) << cam.error().message;
  }
}

TEST(ReplayRobustness, FrameRatesThatBreakTheClockAreRefused) {
  auto dir = test::scratch_dir("fps");
  auto path = test::write_mono_y4m(dir + "/f.y4m", 4, 4, 2);
  for (const char* fps : {"1e-300", "0.001"}) {
    auto cam = open_camera("replay:" + path + "?fps=" + fps);
    ASSERT_FALSE(cam) << fps;
    EXPECT_EQ(cam.error().code, ERANGE);
    EXPECT_NE(cam.error().message.find(std::string("fps=") + fps), std::string::npos) << cam.error().message;
  }
  EXPECT_TRUE(open_camera("replay:" + path + "?fps=0.05"));
}

TEST(ReplayRobustness, ASlowRateNeverWaitsBeyondTheTimeout) {
  auto dir = test::scratch_dir("slow");
  auto path = test::write_mono_y4m(dir + "/s.y4m", 4, 4, 3);
  auto cam = open_camera("replay:" + path + "?fps=0.05");  // a frame every 20 s
  ASSERT_TRUE(cam);
  ASSERT_TRUE((*cam)->start());
  auto first = (*cam)->next(milliseconds(100));
  ASSERT_TRUE(first) << first.error().to_string();
  EXPECT_EQ((*first)->sequence, 0u);
  // The second frame is due in 20 s: each call gives up at its timeout and the frame stays pending.
  for (int i = 0; i < 3; ++i) {
    auto f = (*cam)->next(milliseconds(50));
    ASSERT_FALSE(f);
    EXPECT_EQ(f.error().code, ETIMEDOUT) << f.error().to_string();
  }
}

TEST(ReplayRobustness, VideoEndingBeforeItsFrameCountIsBadData) {
  FACET_REQUIRE_DATA("video/franck.mp4");
  auto dir = test::scratch_dir("mp4_cut");
  // 200 kB of franck.mp4's frame data zeroed a third of the way in: it opens (the index is intact)
  // and decoding stops there.
  std::ifstream in(test::data_dir() + "/video/franck.mp4", std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_GT(bytes.size(), 1000000u);
  std::fill(bytes.begin() + long(bytes.size() / 3), bytes.begin() + long(bytes.size() / 3 + 200000), '\0');
  std::ofstream(dir + "/damaged.mp4", std::ios::binary) << bytes;
  auto cam = open_camera("replay:" + dir + "/damaged.mp4?pace=fast");
  ASSERT_TRUE(cam) << cam.error().to_string();
  auto ev = drain(**cam, 10000);
  EXPECT_GT(ev.seqs.size(), 100u);
  EXPECT_LT(ev.seqs.size(), 4800u);
  ASSERT_FALSE(ev.errors.empty());
  EXPECT_EQ(ev.errors.front(), EBADMSG);
  EXPECT_EQ(ev.errors.back(), ENODATA);
}

TEST(ReplayRobustness, CameraUriCheckNamesAnUnknownScheme) {
  EXPECT_TRUE(check_camera_uri("replay:/x.mp4?fps=3"));
  EXPECT_TRUE(check_camera_uri("v4l2:/dev/video0"));
  EXPECT_TRUE(check_camera_uri("libcamera:"));
  auto r = check_camera_uri("webcam:/dev/video0");
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("unknown scheme 'webcam'"), std::string::npos);
  EXPECT_FALSE(check_camera_uri("no-scheme"));
}

}  // namespace
}  // namespace facet::hal
