// Golden images of the ICT avatar (tests/output/display/golden/*.png), rendered offscreen on EGL
// surfaceless (llvmpipe here) and compared with a tolerance: llvmpipe's rasterisation differs a
// little across CPUs and LLVM versions. Regenerate with the commands in docs/display.md, e.g.
//   build/bin/facet-avatar render --size 320x240 --weights jawOpen=1 --out tests/output/display/golden/jaw_open.png
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <initializer_list>
#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "facet/output/display/avatar_display.h"
#include "facet/output/display/backend.h"
#include "facet/output/display/display_mesh.h"
#include "image_compare.h"

namespace facet::output::display {
namespace {

constexpr int kW = 320, kH = 240;
constexpr int kChannelThreshold = 24;   // a pixel differs when a channel moves by more than this
constexpr double kMaxDifferingShare = 0.01;  // ... and at most 1 % of the pixels may

class Golden : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    auto mesh = load_display_mesh("");  // what facetd draws
    ASSERT_TRUE(mesh) << mesh.error().to_string();
    auto be = OffscreenBackend::create(kW, kH);
    if (!be) GTEST_SKIP() << "no EGL surfaceless platform: " << be.error().to_string();
    backend_ = be->release();
    auto r = AvatarRenderer::create(*mesh, {});
    ASSERT_TRUE(r) << r.error().to_string();
    renderer_ = r->release();
  }
  static void TearDownTestSuite() {
    delete renderer_;  // while the context is current
    delete backend_;
  }
  void SetUp() override {
    if (!backend_ || !renderer_) GTEST_SKIP() << "no renderer";
  }

  // The same input `facet-avatar render` builds.
  static cv::Mat render(const char* weight, float yaw) {
    AvatarInput in;
    if (weight) in.weights[size_t(tracker::arkit_index(weight))] = 1;
    frame_avatar(head_rotation_deg(yaw, 0, 0), {0, 0, 0}, {}, in);
    EXPECT_TRUE(backend_->begin_frame());
    EXPECT_TRUE(renderer_->draw(in, kW, kH));
    EXPECT_TRUE(backend_->end_frame());
    cv::Mat img(kH, kW, CV_8UC3);
    EXPECT_TRUE(backend_->read_bgr({img.data, img.total() * 3}));
    return img;
  }
  // The head 300 mm away (the eyes ≈ 3 × larger than at the default 650 mm), `weights` set.
  static cv::Mat render_close(std::initializer_list<std::pair<const char*, float>> weights, AvatarRenderer* r = nullptr) {
    AvatarInput in;
    for (const auto& [name, w] : weights) in.weights[size_t(tracker::arkit_index(name))] = w;
    AvatarFraming framing;
    framing.distance_mm = 300;
    frame_avatar(head_rotation_deg(0, 0, 0), {0, 0, 0}, framing, in);
    EXPECT_TRUE(backend_->begin_frame());
    EXPECT_TRUE((r ? r : renderer_)->draw(in, kW, kH));
    EXPECT_TRUE(backend_->end_frame());
    cv::Mat img(kH, kW, CV_8UC3);
    EXPECT_TRUE(backend_->read_bgr({img.data, img.total() * 3}));
    return img;
  }
  static cv::Mat golden(const std::string& name) {
    const std::string path = std::string(FACET_DISPLAY_GOLDEN) + "/" + name;
    cv::Mat g = cv::imread(path, cv::IMREAD_COLOR);
    EXPECT_FALSE(g.empty()) << "missing golden " << path;
    return g;
  }
  static void expect_matches(const cv::Mat& img, const std::string& name) {
    const cv::Mat g = golden(name);
    const auto d = test::compare_images(img, g, kChannelThreshold);
    EXPECT_LE(d.differing_share, kMaxDifferingShare)
        << name << ": " << d.differing_share * 100 << " % of pixels differ (max channel delta "
        << d.max_channel_delta << ")";
    if (d.differing_share > kMaxDifferingShare)
      cv::imwrite(::testing::TempDir() + "/actual_" + name, img);
  }

  static OffscreenBackend* backend_;
  static AvatarRenderer* renderer_;
};
OffscreenBackend* Golden::backend_ = nullptr;
AvatarRenderer* Golden::renderer_ = nullptr;

TEST_F(Golden, Neutral) { expect_matches(render(nullptr, 0), "neutral.png"); }
TEST_F(Golden, JawOpen) { expect_matches(render("jawOpen", 0), "jaw_open.png"); }
TEST_F(Golden, EyeBlinkLeft) { expect_matches(render("eyeBlinkLeft", 0), "eye_blink_left.png"); }
TEST_F(Golden, Yaw30) { expect_matches(render(nullptr, 30), "yaw_30.png"); }

// The tolerance is not so loose that the four states would pass for each other.
TEST_F(Golden, TheGoldensAreDistinguishable) {
  const cv::Mat n = golden("neutral.png");
  for (const char* other : {"jaw_open.png", "eye_blink_left.png", "yaw_30.png"}) {
    const auto d = test::compare_images(n, golden(other), kChannelThreshold);
    EXPECT_GT(d.differing_share, 0.002) << other;
  }
}

// eyeBlinkLeft closes the subject's left eye, which faces the viewer on the image's right.
// ICT's eyeBlinkLeft also moves the far side of the head by up to 0.2 mm (measured on the full
// mesh: 1064 vertices at x < -20 mm), which may flip an isolated silhouette pixel there; a closing
// eye changes ≥ 0.2 % of the half image.
TEST_F(Golden, BlinkLeftClosesTheEyeOnTheImageRightOnly) {
  const cv::Mat n = render(nullptr, 0), b = render("eyeBlinkLeft", 0);
  const cv::Rect image_left(0, 0, kW / 2, kH / 2), image_right(kW / 2, 0, kW / 2, kH / 2);
  EXPECT_LT(test::compare_images(n(image_left), b(image_left), kChannelThreshold).differing_share, 0.0003);
  EXPECT_GT(test::compare_images(n(image_right), b(image_right), kChannelThreshold).differing_share, 0.002);
}

// Iris pixels (blue over red by more than 25 of 255: the shader's iris is bluish, skin, lips,
// sclera and the background are not) in the upper half of one side of the image: their centroid,
// and how many. The subject's left eye faces the viewer on the image's right.
struct Iris {
  double x = 0, y = 0;
  int n = 0;
};
Iris iris(const cv::Mat& img, bool image_right) {
  Iris c;
  for (int y = 0; y < img.rows / 2; ++y)
    for (int x = image_right ? img.cols / 2 : 0; x < (image_right ? img.cols : img.cols / 2); ++x) {
      const cv::Vec3b p = img.at<cv::Vec3b>(y, x);  // BGR
      if (int(p[0]) - int(p[2]) > 25) c.x += x, c.y += y, ++c.n;
    }
  if (c.n) c.x /= c.n, c.y /= c.n;
  return c;
}

// ICT's eyeLook* shapes move only the lids; the renderer turns the eyeballs (renderer.h). Looking
// toward the subject's left (eyeLookOutLeft + eyeLookInRight = 30°) moves both irises toward the
// image's right, looking right toward its left, up up and down down; at 300 mm a 30° turn moves
// the iris by ≈ 8 mm ≈ 15 px here. Both blend paths (the GPU one where llvmpipe offers it).
TEST_F(Golden, TheIrisesFollowTheGaze) {
  std::unique_ptr<AvatarRenderer> gpu;
  {
    auto mesh = load_display_mesh("");
    ASSERT_TRUE(mesh);
    RendererOptions o;
    o.blend = BlendMode::kGpu;
    auto r = AvatarRenderer::create(*mesh, o);
    if (r) gpu = std::move(*r);
    else EXPECT_EQ(r.error().code, ENOTSUP) << r.error().to_string();
  }
  for (AvatarRenderer* r : {renderer_, gpu.get()}) {
    if (!r) continue;
    SCOPED_TRACE(r == renderer_ ? "cpu blending" : "gpu blending");
    const cv::Mat ahead = render_close({}, r);
    const cv::Mat left = render_close({{"eyeLookOutLeft", 1}, {"eyeLookInRight", 1}}, r);
    const cv::Mat right = render_close({{"eyeLookInLeft", 1}, {"eyeLookOutRight", 1}}, r);
    const cv::Mat up = render_close({{"eyeLookUpLeft", 1}, {"eyeLookUpRight", 1}}, r);
    const cv::Mat down = render_close({{"eyeLookDownLeft", 1}, {"eyeLookDownRight", 1}}, r);
    for (bool image_right : {false, true}) {
      SCOPED_TRACE(image_right ? "subject's left eye" : "subject's right eye");
      const Iris a = iris(ahead, image_right), l = iris(left, image_right), rr = iris(right, image_right),
                 u = iris(up, image_right), d = iris(down, image_right);
      for (const Iris* i : {&a, &l, &rr, &u, &d}) ASSERT_GT(i->n, 30) << "no iris found";
      EXPECT_GT(l.x - a.x, 5);  // toward the subject's left = the image's right
      EXPECT_GT(a.x - rr.x, 5);
      EXPECT_GT(l.x - rr.x, 12);
      EXPECT_LT(std::abs(l.y - rr.y), 3);
      EXPECT_GT(d.y - u.y, 4);  // image y grows downward
      EXPECT_LT(u.y, a.y);
      EXPECT_GT(d.y, a.y);
    }
  }
  // Without eyeLook* weights nothing turns: the neutral golden above still holds; and with the
  // option off the irises stay where they are looking ahead.
  auto mesh = load_display_mesh("");
  ASSERT_TRUE(mesh);
  RendererOptions o;
  o.turn_eyes = false;
  auto still = AvatarRenderer::create(*mesh, o);
  ASSERT_TRUE(still);
  const Iris a = iris(render_close({}, still->get()), true),
             l = iris(render_close({{"eyeLookOutLeft", 1}, {"eyeLookInRight", 1}}, still->get()), true);
  EXPECT_LT(std::abs(l.x - a.x), 2.5);
}

}  // namespace
}  // namespace facet::output::display
