// The "display" sink through the registry: option validation, and a short offscreen run that
// writes an MP4 and PNG frames.
#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "facet/output/sink.h"
#include "image_compare.h"
#include "test_data.h"

namespace facet::output {
namespace {

class DisplaySink : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { register_builtin_sinks(); }
};

TEST_F(DisplaySink, OptionsAreValidatedByField) {
  auto s = create_sink("display", nlohmann::json{{"width", 5}});
  ASSERT_FALSE(s);
  EXPECT_NE(s.error().message.find("sinks.display.width"), std::string::npos) << s.error().message;
  s = create_sink("display", nlohmann::json{{"backend", "hdmi"}});
  ASSERT_FALSE(s);
  EXPECT_NE(s.error().message.find("sinks.display.backend"), std::string::npos) << s.error().message;
  s = create_sink("display", nlohmann::json{{"mode", "big"}});
  ASSERT_FALSE(s);
  EXPECT_NE(s.error().message.find("mode"), std::string::npos) << s.error().message;
  s = create_sink("display", nlohmann::json{{"colour", 1}});
  EXPECT_FALSE(s);
  EXPECT_TRUE(create_sink("display", nlohmann::json::object()));
}

TEST_F(DisplaySink, OffscreenRunWritesAnMp4AndFramesThatFollowTheWeights) {
  const std::string dir = test::scratch_dir("display_sink");
  auto s = create_sink("display", nlohmann::json{{"width", 160},
                                                 {"height", 120},
                                                 {"mp4", dir + "/avatar.mp4"},
                                                 {"png_dir", dir + "/frames"},
                                                 {"pip", false}});
  ASSERT_TRUE(s) << s.error().to_string();
  auto open = (*s)->open();
  if (!open && open.error().code == ENODEV) GTEST_SKIP() << open.error().to_string();
  ASSERT_TRUE(open) << open.error().to_string();
  tracker::TrackResult r;
  r.state = tracker::TrackState::kSearching;
  ASSERT_TRUE((*s)->publish(r, nullptr));
  r.state = tracker::TrackState::kTracking;
  r.rotation = {0, 1, 0, 0};  // looking into the camera
  r.translation_mm = {0, 0, 600};
  r.blendshapes[size_t(tracker::arkit_index("jawOpen"))] = 1;
  ASSERT_TRUE((*s)->publish(r, nullptr));
  ASSERT_TRUE((*s)->publish(r, nullptr));
  (*s)->close();
  EXPECT_EQ((*s)->counters().published, 3u);

  cv::VideoCapture cap(dir + "/avatar.mp4");
  ASSERT_TRUE(cap.isOpened());
  EXPECT_EQ(int(cap.get(cv::CAP_PROP_FRAME_COUNT)), 3);
  const cv::Mat f0 = cv::imread(dir + "/frames/frame_000000.png");
  const cv::Mat f1 = cv::imread(dir + "/frames/frame_000001.png");
  const cv::Mat f2 = cv::imread(dir + "/frames/frame_000002.png");
  ASSERT_FALSE(f0.empty());
  ASSERT_FALSE(f2.empty());
  EXPECT_EQ(f0.cols, 160);
  // Neutral (searching) vs jaw open: different; the two identical results: the same image.
  EXPECT_GT(test::compare_images(f0, f1, 24).differing_share, 0.005);
  EXPECT_EQ(test::compare_images(f1, f2, 0).differing_share, 0.0);
}

}  // namespace
}  // namespace facet::output
