// The GLES 2 renderer on the offscreen backend (llvmpipe) with the procedural test mesh.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "facet/output/display/backend.h"
#include "facet/output/display/renderer.h"
#include "image_compare.h"
#include "test_data.h"
#include "test_mesh.h"

namespace facet::output::display {
namespace {

constexpr int kW = 320, kH = 240;

// One offscreen context and the procedural mesh per test; skips where EGL is unavailable.
class Renderer : public ::testing::Test {
 protected:
  void SetUp() override {
    auto b = OffscreenBackend::create(kW, kH);
    if (!b) GTEST_SKIP() << "no EGL surfaceless platform: " << b.error().to_string();
    backend_ = std::move(*b);
    tm_ = test::make_test_mesh();
  }
  std::unique_ptr<AvatarRenderer> make(const RendererOptions& o = {}) {
    auto r = AvatarRenderer::create(tm_.mesh, o);
    EXPECT_TRUE(r) << r.error().to_string();
    return r ? std::move(*r) : nullptr;
  }
  std::unique_ptr<OffscreenBackend> backend_;
  test::TestMesh tm_;
};

cv::Mat render(OffscreenBackend& be, AvatarRenderer& r, const AvatarInput& in) {
  auto ok = be.begin_frame();
  EXPECT_TRUE(ok && *ok);
  auto d = r.draw(in, be.width(), be.height());
  EXPECT_TRUE(d) << (d ? "" : d.error().to_string());
  EXPECT_TRUE(be.end_frame());
  cv::Mat img(be.height(), be.width(), CV_8UC3);
  EXPECT_TRUE(be.read_bgr({img.data, img.total() * 3}));
  if (const char* dir = std::getenv("FACET_DISPLAY_DUMP")) {  // for looking at the renders
    static int n = 0;
    cv::imwrite(std::string(dir) + "/render_" + std::to_string(n++) + ".png", img);
  }
  return img;
}

// Quaternion (w x y z) of `deg` about head y, composed with the facing pose (180° about x).
std::array<float, 4> facing_yawed(float deg) {
  const float h = deg * 3.14159265f / 360.0f;
  // q_x(180°) · q_y(deg) = (0, 1, 0, 0) · (cos h, 0, sin h, 0) = (0, cos h, 0, sin h).
  return {0.0f, std::cos(h), 0.0f, std::sin(h)};
}

TEST_F(Renderer, DrawsTheHeadCentredOnTheBackground) {
  auto r = make();
  ASSERT_TRUE(r);
  AvatarInput in;
  cv::Mat img = render(*backend_, *r, in);
  const cv::Vec3b corner = img.at<cv::Vec3b>(2, 2), centre = img.at<cv::Vec3b>(kH / 2, kW / 2);
  // Background 0.10/0.11/0.14 linear → sqrt → ~81/85/95 (BGR: 95, 85, 81).
  EXPECT_NEAR(corner[2], 81, 2);
  EXPECT_NEAR(corner[0], 95, 2);
  EXPECT_GT(cv::norm(cv::Vec3d(centre) - cv::Vec3d(corner)), 40.0);
  EXPECT_GT(centre[2], centre[0]) << "skin is warm";
}

TEST_F(Renderer, JawOpenChangesTheLowerHalfOnly) {
  auto r = make();
  ASSERT_TRUE(r);
  AvatarInput in;
  cv::Mat a = render(*backend_, *r, in);
  in.weights[24] = 1;
  cv::Mat b = render(*backend_, *r, in);
  // jawOpen's bump centre is below the eyes: the top third stays, the image changes.
  const auto top = test::compare_images(a.rowRange(0, kH / 4), b.rowRange(0, kH / 4), 3);
  const auto all = test::compare_images(a, b, 3);
  EXPECT_EQ(top.differing_share, 0.0);
  EXPECT_GT(all.differing_share, 0.002);
}

TEST_F(Renderer, YawTurnsTheHeadTowardItsOwnLeft) {
  auto r = make();
  ASSERT_TRUE(r);
  // Facing the camera, the subject's left (+x) is on the image's right. Yaw + (a turn to the
  // subject's left, DESIGN §2) swings the front of the face, and so the eyeballs' bright sclera,
  // toward image right.
  auto sclera_x = [&](float yaw) {
    AvatarInput in;
    in.rotation = facing_yawed(yaw);
    cv::Mat img = render(*backend_, *r, in);
    double sx = 0, n = 0;
    for (int y = 0; y < kH; ++y)
      for (int x = 0; x < kW; ++x) {
        const cv::Vec3b p = img.at<cv::Vec3b>(y, x);
        if (p[0] > 200 && p[1] > 200 && p[2] > 200) sx += x, n += 1;
      }
    return n > 0 ? sx / n : -1.0;
  };
  const double x0 = sclera_x(0), x30 = sclera_x(30);
  ASSERT_GT(x0, 0);
  ASSERT_GT(x30, 0);
  EXPECT_NEAR(x0, kW / 2.0, 4.0);
  // Turning to its own left: the face (and its eyes) swing toward the subject's left = image right.
  EXPECT_GT(x30, x0 + 10);
}

TEST_F(Renderer, GpuBlendingMatchesCpuBlending) {
  RendererOptions go;
  go.blend = BlendMode::kGpu;
  auto cpu = make();
  auto gpu = AvatarRenderer::create(tm_.mesh, go);
  ASSERT_TRUE(cpu);
  if (!gpu && gpu.error().code == ENOTSUP) GTEST_SKIP() << gpu.error().to_string();
  ASSERT_TRUE(gpu) << gpu.error().to_string();
  AvatarInput in;
  in.weights[24] = 0.8f, in.weights[8] = 1, in.weights[43] = 0.6f, in.weights[2] = 0.4f;
  const cv::Mat a = render(*backend_, *cpu, in), b = render(*backend_, **gpu, in);
  in.weights.fill(0);
  const cv::Mat neutral = render(*backend_, *cpu, in);
  const auto d = test::compare_images(a, b, 8);
  EXPECT_LT(d.differing_share, 0.002) << "max delta " << d.max_channel_delta;
  EXPECT_GT(test::compare_images(a, neutral, 8).differing_share, 0.005) << "the weights did something";
}

TEST_F(Renderer, PictureInPictureShowsTheFrameAndLandmarks) {
  auto r = make();
  ASSERT_TRUE(r);
  // A 64×48 frame with stride 80: left half black, right half white.
  auto storage = std::make_shared<hal::HeapStorage>(80 * 48);
  for (int y = 0; y < 48; ++y)
    for (int x = 0; x < 80; ++x) storage->bytes[size_t(y * 80 + x)] = x < 32 ? 0 : 255;
  hal::Frame f;
  f.luma = {storage->bytes.get(), 64, 48, 80};
  f.storage = storage;
  std::array<tracker::Point2f, tracker::kNumLandmarks> lm{};
  for (auto& p : lm) p = {16, 24};  // all in the black half
  AvatarInput in;
  in.pip_frame = &f;
  in.pip_landmarks = &lm;
  cv::Mat img = render(*backend_, *r, in);
  // PiP: bottom-right, width 0.28 × 320 = 89 px, margin 4 → x in [227, 316), y in [..., 236).
  const cv::Vec3b dark = img.at<cv::Vec3b>(kH - 10, 235), bright = img.at<cv::Vec3b>(kH - 10, 305);
  EXPECT_LT(dark[1], 30);
  EXPECT_GT(bright[1], 225);
  // The landmark dot at frame (16, 24): PiP pixel x = 227 + 16/64·89 ≈ 249, y ≈ 236 − 24/48·66 ≈ 203.
  const cv::Vec3b dot = img.at<cv::Vec3b>(203, 249);
  EXPECT_GT(dot[1], 200);
  EXPECT_LT(dot[2], 120);
}

}  // namespace
}  // namespace facet::output::display
