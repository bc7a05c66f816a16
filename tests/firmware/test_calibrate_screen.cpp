// The calibration's HDMI screen (calibrate_screen.h) and its hook into run_calibration
// (CalibrateRequest::on_frame): a real calibration over a replay of franck (a few frames per
// prompt, so that it ends refused for too few frames, before the fit) calls the hooks with the
// states in order; the screen renders every frame offscreen and its end; the overlay's text for
// each state; no display sink, or one that cannot open, gives no screen.
#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "calibrate.h"
#include "calibrate_screen.h"
#include "facet/output/display/avatar_display.h"
#include "facet/output/display/renderer.h"
#include "facet/firmware/user_file.h"
#include "test_data.h"

namespace facet::firmware {
namespace {

namespace ds = output::display;

std::string text(const auto& a) { return std::string(a.data()); }

TEST(CalibrationOverlay, EachStateSaysWhatToDoAndHowFar) {
  CalibrationProgress p;
  p.prompt = "yaw+30", p.instruction = "turn your head further to your left (30 deg)";
  p.prompt_index = 3, p.prompts = 17, p.accepted = 2, p.hold = 3;
  ds::PromptOverlay o;
  tracker::TrackResult searching;
  fill_prompt_overlay(p, &searching, o);
  EXPECT_EQ(text(o.heading), "Calibration  3 / 17");
  EXPECT_EQ(text(o.instruction), "Turn your head further to your left (30 deg)");
  EXPECT_EQ(text(o.detail), "accepted 2 of 3   -   no face found");
  EXPECT_NEAR(o.progress, (2 + 2.0 / 3) / 17, 1e-6);
  EXPECT_TRUE(o.show_target);
  EXPECT_EQ(o.target_yaw_deg, 30);
  EXPECT_EQ(o.tone, ds::PromptOverlay::Tone::kNormal);
  tracker::TrackResult tracked;  // the reading of the head, DESIGN §2 angles
  tracked.state = tracker::TrackState::kTracking;
  tracked.rotation = ds::head_rotation_deg(12, -3, 5);
  fill_prompt_overlay(p, &tracked, o);
  EXPECT_EQ(text(o.detail), "accepted 2 of 3   -   you: yaw 12, pitch -3, roll 5");

  p.prompt = "smile", p.instruction = "look at the camera and smile broadly", p.prompt_index = 15;
  fill_prompt_overlay(p, nullptr, o);
  EXPECT_EQ(o.target_yaw_deg, 0);
  EXPECT_FLOAT_EQ(o.target_weights[size_t(tracker::arkit_index("mouthSmileLeft"))], 0.9f);
  EXPECT_FLOAT_EQ(o.target_weights[size_t(tracker::arkit_index("mouthSmileRight"))], 0.9f);
  EXPECT_EQ(o.target_weights[size_t(tracker::arkit_index("jawOpen"))], 0);
  EXPECT_EQ(text(o.detail), "accepted 2 of 3");

  // The unguided capture (--unguided 300): the frames watched and those kept, not "accepted".
  CalibrationProgress u;
  u.prompt = "unguided", u.instruction = "move your head and face as you like";
  u.prompt_index = 1, u.prompts = 1, u.accepted = 12, u.hold = 60, u.captured = 12, u.watched = 85, u.watch = 300;
  fill_prompt_overlay(u, &tracked, o);
  EXPECT_EQ(text(o.heading), "Calibration  (no prompts)");
  EXPECT_EQ(text(o.instruction), "Move your head and face as you like");
  EXPECT_EQ(text(o.detail), "watched 85 of 300 frames, kept 12   -   you: yaw 12, pitch -3, roll 5");
  EXPECT_NEAR(o.progress, 85.0 / 300, 1e-6);
  EXPECT_FALSE(o.show_target) << "no pose asked for";

  p.state = "training", p.progress = 0.45, p.captured = 62;
  fill_prompt_overlay(p, nullptr, o);
  EXPECT_EQ(text(o.heading), "Calibration  step 3 of 4  -  62 frames captured");
  EXPECT_EQ(text(o.instruction), "Training your tracker");
  EXPECT_EQ(text(o.detail), "45 %");
  EXPECT_FLOAT_EQ(o.progress, 0.45f);
  EXPECT_FALSE(o.show_target);

  p.state = "refused", p.message = "the user cascade is not closer than the generic one";
  fill_prompt_overlay(p, nullptr, o);
  EXPECT_EQ(o.tone, ds::PromptOverlay::Tone::kBad);
  EXPECT_LT(o.progress, 0);
  EXPECT_EQ(text(o.detail), "the user cascade is not closer than the generic one");
  p.state = "ok", p.message = "/data/users/alice.user";
  fill_prompt_overlay(p, nullptr, o);
  EXPECT_EQ(o.tone, ds::PromptOverlay::Tone::kGood);
  EXPECT_EQ(o.progress, 1);
  EXPECT_EQ(text(o.detail), "/data/users/alice.user");
}

TEST(CalibrationScreen, NoneWithoutAnEnabledDisplayOrWhenItCannotOpen) {
  EXPECT_EQ(CalibrationScreen::open({}), nullptr);
  SinkConfig file{"file", true, 2, nlohmann::json{{"jsonl", ""}}};
  SinkConfig off{"display", false, 2, nlohmann::json{{"mp4", ""}}};
  EXPECT_EQ(CalibrationScreen::open({file, off}), nullptr);
  SinkConfig no_font{"display", true, 2, nlohmann::json{{"mp4", ""}, {"font", "/nonexistent/font.ttf"}}};
  EXPECT_EQ(CalibrationScreen::open({no_font}), nullptr);
}

// An offscreen screen writing DIR/frames/frame_*.png; nullptr where EGL or the font is missing.
std::unique_ptr<CalibrationScreen> offscreen_screen(const std::string& dir, int w, int h) {
  return CalibrationScreen::open({SinkConfig{
      "display", true, 2, nlohmann::json{{"width", w}, {"height", h}, {"mp4", ""}, {"png_dir", dir + "/frames"}}}});
}

// A calibration of NAME over the franck replay, as fast as it reads, into DIR/users.
CalibrateRequest franck_request(const std::string& dir, const std::string& name) {
  CalibrateRequest rq;
  rq.name = name;
  rq.users_dir = dir + "/users";
  rq.camera_uri = "replay:" + test::data_dir() + "/video/franck.mp4?pace=fast";
  rq.tracker.dem_async = false;
  return rq;
}

TEST(CalibrationScreen, ACalibrationCallsTheHooksInOrderAndTheScreenShowsThem) {
  FACET_REQUIRE_DATA("video/franck.mp4");
  const std::string dir = test::scratch_dir("calibrate_screen");
  auto screen = offscreen_screen(dir, 320, 180);
  if (!screen) GTEST_SKIP() << "no offscreen display here (EGL surfaceless or the font)";
  CalibrateRequest rq = franck_request(dir, "alice");
  rq.prompt_frames = 4;  // 17 prompts × 4 frames: too few accepted, refused before the fit
  struct Post {
    bool frame;
    CalibrationProgress p;
  };
  std::vector<Post> posts;
  rq.on_progress = [&](const CalibrationProgress& p) { posts.push_back({false, p}); };
  screen->attach(rq);
  const auto hooked = rq.on_frame;
  rq.on_frame = [&](const hal::FramePtr& f, const tracker::TrackResult& r, const CalibrationProgress& p) {
    EXPECT_TRUE(f);
    posts.push_back({true, p});
    hooked(f, r, p);
  };
  std::atomic<bool> cancel{false};
  EXPECT_EQ(run_calibration(rq, cancel), 1);

  ASSERT_GT(posts.size(), 17u);
  int frames = 0, last_index = 0, last_accepted = 0;
  for (size_t i = 0; i + 1 < posts.size(); ++i) {
    const CalibrationProgress& p = posts[i].p;
    SCOPED_TRACE(i);
    EXPECT_EQ(p.state, "capturing");  // everything before the end is the capture
    if (posts[i].frame) {
      ++frames;
      EXPECT_EQ(p.prompt_index, last_index) << "a frame before its prompt was posted";
      EXPECT_EQ(p.accepted, last_accepted) << "a frame's progress is the last one posted";
    } else {
      if (p.prompt_index != last_index) {
        EXPECT_EQ(p.prompt_index, last_index + 1);
        EXPECT_EQ(p.accepted, 0);
      } else {
        EXPECT_EQ(p.accepted, last_accepted + 1);  // an accepted frame
        ASSERT_GT(i + 1, 0u);
        EXPECT_TRUE(posts[i + 1].frame);  // ... then that frame
      }
      last_index = p.prompt_index, last_accepted = p.accepted;
    }
  }
  EXPECT_EQ(last_index, 17);
  EXPECT_GE(frames, 17);
  EXPECT_FALSE(posts.back().frame);
  EXPECT_EQ(posts.back().p.state, "refused");
  EXPECT_FALSE(std::filesystem::exists(user_file_path(rq.users_dir, "alice")));

  // Every frame and the end were rendered; the end's detail is drawn in the refusal's red.
  EXPECT_EQ(screen->frames_shown(), uint64_t(frames) + 1);
  screen.reset();  // closes the sink
  char name[64];
  std::snprintf(name, sizeof name, "/frames/frame_%06d.png", frames);
  const cv::Mat end = cv::imread(dir + name);
  ASSERT_FALSE(end.empty()) << name;
  auto red_pixels = [](const cv::Mat& m) {  // the lower half's strong reds
    int n = 0;
    for (int y = m.rows / 2; y < m.rows; ++y)
      for (int x = 0; x < m.cols; ++x) {
        const cv::Vec3b px = m.at<cv::Vec3b>(y, x);
        n += px[2] > 200 && px[1] < 140 && px[0] < 130;
      }
    return n;
  };
  const int red = red_pixels(end);
  EXPECT_GT(red, 30);
  const cv::Mat first = cv::imread(dir + "/frames/frame_000000.png");
  ASSERT_FALSE(first.empty());
  const int red_first = red_pixels(first);
  EXPECT_LT(red_first, red / 4);
}

// facetd --calibrate NAME --unguided N: the screen says how many frames were watched of N and how
// many kept, and its bar is the share watched (not the frames kept of their most). A real unguided
// calibration over franck (40 frames, refused for more frames required than it can give).
TEST(CalibrationScreen, TheUnguidedCaptureShowsTheFramesWatchedAndKept) {
  FACET_REQUIRE_DATA("video/franck.mp4");
  const std::string dir = test::scratch_dir("calibrate_screen_unguided");
  constexpr int kW = 320, kH = 180, kWatch = 40;
  auto screen = offscreen_screen(dir, kW, kH);
  if (!screen) GTEST_SKIP() << "no offscreen display here (EGL surfaceless or the font)";
  CalibrateRequest rq = franck_request(dir, "franck");
  rq.unguided_frames = kWatch;
  rq.min_frames = 1000;
  std::vector<CalibrationProgress> frames;
  CalibrationProgress end;
  rq.on_progress = [&](const CalibrationProgress& p) { end = p; };
  screen->attach(rq);
  const auto hooked = rq.on_frame;
  rq.on_frame = [&](const hal::FramePtr& f, const tracker::TrackResult& r, const CalibrationProgress& p) {
    frames.push_back(p);
    hooked(f, r, p);
  };
  std::atomic<bool> cancel{false};
  EXPECT_EQ(run_calibration(rq, cancel), 1);
  ASSERT_EQ(frames.size(), size_t(kWatch));
  EXPECT_EQ(end.state, "refused");
  for (size_t i = 0; i < frames.size(); ++i) {
    SCOPED_TRACE(i);
    EXPECT_EQ(frames[i].watched, int(i + 1));
    EXPECT_EQ(frames[i].watch, kWatch);
    EXPECT_LE(frames[i].accepted, frames[i].watched);
    EXPECT_EQ(frames[i].captured, frames[i].accepted);
  }
  const int kept = frames.back().accepted;
  EXPECT_GE(kept, 1);
  EXPECT_LT(kept, kWatch) << "the frames kept, not those watched";
  EXPECT_EQ(end.captured, kept) << "the count shown is the count the fit would get";
  EXPECT_EQ(screen->frames_shown(), uint64_t(kWatch) + 1);
  screen.reset();

  // Frame 19 (the 20th watched): its detail and a bar at 20 / 40, measured on the PNG along the
  // layout's bar.
  ds::PromptOverlay o;
  fill_prompt_overlay(frames[19], nullptr, o);
  char want[64];
  std::snprintf(want, sizeof want, "watched 20 of 40 frames, kept %d", frames[19].accepted);
  EXPECT_EQ(text(o.detail), want);
  auto font = ds::find_font("");
  ASSERT_TRUE(font) << font.error().message;
  auto atlas = ds::build_glyph_atlas(*font, ds::prompt_text_sizes(kH));
  ASSERT_TRUE(atlas) << atlas.error().to_string();
  ds::PromptLayout l;
  ds::layout_prompt(o, *atlas, kW, kH, ds::RendererOptions{}.pip_fraction, l);
  ASSERT_GT(l.bar_back.w, 40);
  const cv::Mat img = cv::imread(dir + "/frames/frame_000019.png");
  ASSERT_FALSE(img.empty());
  const int row = l.bar_back.y + l.bar_back.h / 2;
  int filled = 0;
  for (int x = l.bar_back.x; x < l.bar_back.x + l.bar_back.w; ++x) {
    const cv::Vec3b px = img.at<cv::Vec3b>(row, x);
    filled += px[0] > px[2] + 80;  // the normal tone's blue (BGR)
  }
  EXPECT_NEAR(filled, 0.5 * l.bar_back.w, 1.0) << "the bar is the share watched";
}

}  // namespace
}  // namespace facet::firmware
