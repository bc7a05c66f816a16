// The prompt overlay (prompt_overlay.h) rendered offscreen on llvmpipe over a procedural avatar:
// a glyph's pixels are FreeType's own coverage of it (rendered here, independently of the atlas)
// where the layout says; the text follows the prompt; the bar's length follows the progress; the
// display sink draws the overlay and the target pose it is given. With $FACET_OVERLAY_PNG_DIR set,
// the renders are written there as PNGs to look at.
#include <ft2build.h>
#include FT_FREETYPE_H
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "facet/output/display/avatar_display.h"
#include "facet/output/display/backend.h"
#include "facet/output/display/prompt_overlay.h"
#include "facet/output/display/renderer.h"
#include "facet/output/sink.h"
#include "test_data.h"
#include "test_mesh.h"

namespace facet::output::display {
namespace {

constexpr int kW = 640, kH = 360;

// A frame: the test avatar, then the overlay; RGBA, top row first.
class Overlay : public ::testing::Test {
 protected:
  void SetUp() override {
    auto font = find_font("");
    if (!font) GTEST_SKIP() << font.error().message;
    font_ = *font;
    auto be = OffscreenBackend::create(kW, kH);
    if (!be && be.error().code == ENODEV) GTEST_SKIP() << be.error().to_string();
    ASSERT_TRUE(be) << be.error().to_string();
    backend_ = std::move(*be);
    auto r = AvatarRenderer::create(test::make_test_mesh().mesh, {});
    ASSERT_TRUE(r) << r.error().to_string();
    renderer_ = std::move(*r);
    auto atlas = build_glyph_atlas(font_, prompt_text_sizes(kH));
    ASSERT_TRUE(atlas) << atlas.error().to_string();
    auto ov = OverlayRenderer::create(std::move(*atlas), RendererOptions{}.pip_fraction);
    ASSERT_TRUE(ov) << ov.error().to_string();
    overlay_ = std::move(*ov);
  }
  void TearDown() override {
    if (!backend_) return;
    backend_->make_current();
    overlay_.reset();
    renderer_.reset();
    backend_.reset();
  }
  cv::Mat render(const PromptOverlay* o, const std::string& png = "") {
    EXPECT_TRUE(backend_->begin_frame());
    AvatarInput in;
    in.translation_mm = {0, 0, 400};
    EXPECT_TRUE(renderer_->draw(in, kW, kH));
    if (o) {
      EXPECT_TRUE(overlay_->draw(*o, kW, kH));
    }
    EXPECT_TRUE(backend_->end_frame());
    cv::Mat rgba(kH, kW, CV_8UC4);
    EXPECT_TRUE(backend_->read_rgba({rgba.data, rgba.total() * 4}));
    if (const char* dir = std::getenv("FACET_OVERLAY_PNG_DIR"); dir && !png.empty()) {  // to look at
      cv::Mat bgr;
      cv::cvtColor(rgba, bgr, cv::COLOR_RGBA2BGR);
      cv::imwrite(std::string(dir) + "/" + png, bgr);
    }
    return rgba;
  }
  std::string font_;
  std::unique_ptr<OffscreenBackend> backend_;
  std::unique_ptr<AvatarRenderer> renderer_;
  std::unique_ptr<OverlayRenderer> overlay_;
};

PromptOverlay prompt(const char* instruction, float progress = -1) {
  PromptOverlay o;
  set_text(o.heading, "Calibration  3 / 17");
  set_text(o.instruction, instruction);
  set_text(o.detail, "accepted 1 of 3");
  o.progress = progress;
  return o;
}

TEST_F(Overlay, GlyphPixelsAreFreeTypesCoverageWhereTheLayoutPutsThem) {
  const PromptOverlay o = prompt("Wag");
  const cv::Mat img = render(&o, "wag.png");
  const PromptLayout& l = overlay_->last_layout();
  ASSERT_GE(l.num_lines, 3);
  const PromptLayout::Line& line = l.lines[1];  // the instruction, in the large set
  ASSERT_EQ(line.text, "Wag");
  const GlyphSet& set = overlay_->atlas().sets[size_t(line.set)];
  // The panel's own colour beside the text (white text is blended over it).
  const cv::Vec4b bg = img.at<cv::Vec4b>(line.baseline, l.panel.x + 2);
  FT_Library lib = nullptr;
  FT_Face face = nullptr;
  ASSERT_EQ(FT_Init_FreeType(&lib), 0);
  ASSERT_EQ(FT_New_Face(lib, font_.c_str(), 0, &face), 0);
  ASSERT_EQ(FT_Set_Pixel_Sizes(face, 0, FT_UInt(set.pixel_px)), 0);
  int pen = line.x, compared = 0, inked = 0, worst = 0;
  for (char c : line.text) {
    ASSERT_EQ(FT_Load_Char(face, FT_ULong(c), FT_LOAD_RENDER), 0);
    const FT_Bitmap& b = face->glyph->bitmap;
    const int x0 = pen + face->glyph->bitmap_left, y0 = line.baseline - face->glyph->bitmap_top;
    for (int y = 0; y < int(b.rows); ++y)
      for (int x = 0; x < int(b.width); ++x) {
        const int want = b.buffer[y * b.pitch + x];
        const cv::Vec4b px = img.at<cv::Vec4b>(y0 + y, x0 + x);
        // v = bg + (255 − bg)·a: the coverage back from each channel.
        for (int ch = 0; ch < 3; ++ch) {
          const int got = int(std::lround(255.0 * (px[ch] - bg[ch]) / (255.0 - bg[ch])));
          worst = std::max(worst, std::abs(got - want));
        }
        ++compared, inked += want > 128;
      }
    pen += int(face->glyph->advance.x >> 6);
  }
  FT_Done_Face(face);
  FT_Done_FreeType(lib);
  EXPECT_GT(inked, 3 * set.pixel_px) << "the glyphs were not drawn at all";
  EXPECT_LE(worst, 3) << compared << " pixels compared";
  // Just past the last glyph's advance, the panel is untouched.
  EXPECT_EQ(img.at<cv::Vec4b>(line.baseline - 2, pen + 2), bg);
}

TEST_F(Overlay, TextFollowsThePromptAndTheRestStaysPut) {
  PromptOverlay a = prompt("Turn your head to your left"), b = prompt("Smile");
  const cv::Mat ia = render(&a, "left.png"), ib = render(&b, "smile.png");
  const PromptLayout::Line la = [&] {
    render(&a);
    return overlay_->last_layout().lines[1];
  }();
  const GlyphSet& big = overlay_->atlas().sets[0];
  const cv::Rect instr(la.x, la.baseline - big.ascender, big.text_width("Turn your head to your left"), big.line_height);
  cv::Mat diff;
  cv::absdiff(ia(instr), ib(instr), diff);
  EXPECT_GT(cv::countNonZero(diff.reshape(1) > 40), 200) << "the instruction did not change";
  const PromptLayout::Line heading = overlay_->last_layout().lines[0];
  const cv::Rect head(heading.x, heading.baseline - 20, 120, 22);
  cv::absdiff(ia(head), ib(head), diff);
  EXPECT_EQ(cv::countNonZero(diff.reshape(1)), 0) << "the heading moved";
  // Above the panel: the avatar alone, as without an overlay.
  const cv::Mat bare = render(nullptr, "bare.png");
  const cv::Rect above(0, 0, kW, overlay_->last_layout().panel.y - 1);
  cv::absdiff(ia(above), bare(above), diff);
  EXPECT_EQ(cv::countNonZero(diff.reshape(1)), 0);
}

TEST_F(Overlay, BarLengthFollowsTheProgress) {
  for (float p : {0.0f, 0.25f, 0.5f, 0.8f, 1.0f}) {
    SCOPED_TRACE(p);
    const PromptOverlay o = prompt("Training your tracker", p);
    const cv::Mat img = render(&o, "bar_" + std::to_string(int(p * 100)) + ".png");
    const PromptLayout& l = overlay_->last_layout();
    ASSERT_GT(l.bar_back.w, 100);
    const int row = l.bar_back.y + l.bar_back.h / 2;
    int filled = 0;
    for (int x = l.bar_back.x; x < l.bar_back.x + l.bar_back.w; ++x) {
      const cv::Vec4b px = img.at<cv::Vec4b>(row, x);
      filled += px[2] > px[0] + 80;  // the normal tone's blue
    }
    EXPECT_NEAR(filled, p * float(l.bar_back.w), 1.0);
  }
  const PromptOverlay none = prompt("Fitting your face model", -1);
  render(&none);
  EXPECT_EQ(overlay_->last_layout().bar_back.w, 0);
}

TEST(OverlayLayout, LongTextWrapsAtSpacesInsideThePanel) {
  auto font = find_font("");
  if (!font) GTEST_SKIP() << font.error().message;
  auto atlas = build_glyph_atlas(*font, prompt_text_sizes(kH));
  ASSERT_TRUE(atlas) << atlas.error().to_string();
  PromptOverlay o = prompt("look at the camera and open your mouth wide, then hold it there for a moment please");
  set_text(o.detail, "capture: 23 frames accepted (at least 30 and the front prompt are needed) and more words to wrap");
  PromptLayout l;
  layout_prompt(o, *atlas, kW, kH, 0.28f, l);
  ASSERT_GE(l.num_lines, 5);  // heading, ≥ 2 instruction lines, ≥ 2 detail lines
  std::string joined;
  for (int i = 0; i < l.num_lines; ++i) {
    const PromptLayout::Line& line = l.lines[size_t(i)];
    EXPECT_LE(line.x + atlas->sets[size_t(line.set)].text_width(line.text), l.panel.x + l.panel.w) << line.text;
    EXPECT_NE(line.text.back(), ' ');
    if (i > 0 && line.set == 0) joined += std::string(joined.empty() ? "" : " ") + std::string(line.text);
  }
  EXPECT_EQ(joined, "look at the camera and open your mouth wide, then hold it there for a moment please");
  EXPECT_LE(l.panel.y + l.panel.h, kH);
}

TEST(OverlayFont, AMissingFontIsNamed) {
  auto f = find_font("/nonexistent/font.ttf");
  ASSERT_FALSE(f);
  EXPECT_NE(f.error().message.find("/nonexistent/font.ttf"), std::string::npos);
  const int bad[] = {0};
  auto a = build_glyph_atlas("/nonexistent/font.ttf", bad);
  EXPECT_FALSE(a);
}

// Through the registry, as facetd's calibration uses it: the overlay and the target pose.
TEST(OverlaySink, TheDisplaySinkDrawsTheOverlayAndTheTargetPose) {
  register_builtin_sinks();
  if (!find_font("")) GTEST_SKIP() << "no font";
  const std::string dir = test::scratch_dir("prompt_overlay_sink");
  std::filesystem::remove_all(dir + "/frames");
  auto s = create_sink("display", nlohmann::json{{"width", 320}, {"height", 180}, {"mp4", ""},
                                                 {"png_dir", dir + "/frames"}, {"pip", false}});
  ASSERT_TRUE(s) << s.error().to_string();
  auto* target = dynamic_cast<PromptOverlayTarget*>(s->get());
  ASSERT_NE(target, nullptr);
  target->enable_prompt_overlay();
  auto open = (*s)->open();
  if (!open && open.error().code == ENODEV) GTEST_SKIP() << open.error().to_string();
  ASSERT_TRUE(open) << open.error().to_string();
  PromptOverlay o = prompt("Turn your head to your left");
  tracker::TrackResult searching;
  ASSERT_TRUE((*s)->publish(searching, nullptr));  // 0: no overlay
  target->set_prompt_overlay(&o);
  ASSERT_TRUE((*s)->publish(searching, nullptr));  // 1: overlay, neutral avatar
  o.show_target = true, o.target_yaw_deg = 30;
  ASSERT_TRUE((*s)->publish(searching, nullptr));  // 2: overlay, the avatar turned
  // 3, 4: no overlay, a tracked head turned by yaw −30 and +30 (DESIGN §2) looking at the camera.
  target->set_prompt_overlay(nullptr);
  tracker::TrackResult tracked;
  tracked.state = tracker::TrackState::kTracking;
  tracked.translation_mm = {0, 0, 650};
  for (float yaw : {-30.0f, 30.0f}) {
    tracked.rotation = head_rotation_deg(yaw, 0, 0);
    ASSERT_TRUE((*s)->publish(tracked, nullptr));
  }
  (*s)->close();
  auto frame = [&](int i) { return cv::imread(dir + "/frames/frame_00000" + std::to_string(i) + ".png"); };
  const cv::Mat f0 = frame(0), f1 = frame(1), f2 = frame(2), f3 = frame(3), f4 = frame(4);
  ASSERT_FALSE(f0.empty() || f1.empty() || f2.empty() || f3.empty() || f4.empty());
  cv::Mat d;
  const cv::Rect bottom(0, 180 * 3 / 4, 320, 180 / 4), top(0, 0, 320, 180 / 2);
  auto differing = [&](const cv::Mat& a, const cv::Mat& b, const cv::Rect& r) {
    cv::absdiff(a(r), b(r), d);
    return cv::countNonZero(d.reshape(1) > 40);
  };
  EXPECT_GT(differing(f0, f1, bottom), 100) << "no overlay drawn";
  EXPECT_EQ(differing(f0, f1, top), 0);
  EXPECT_GT(differing(f1, f2, top), 200) << "the target pose did not turn the avatar";
  // The target yaw +30 is shown as the user's mirror image: the avatar turned by −30.
  EXPECT_LT(differing(f2, f3, top), 20);
  EXPECT_GT(differing(f2, f4, top), 200);
}

}  // namespace
}  // namespace facet::output::display
