// FaceDetector on dev faces placed in a 640×480 frame: the whole-frame search and the search near a
// last known box find the face in frame coordinates; a box away from the face finds nothing;
// malformed input is an error, a box outside the frame an empty result.
#include <gtest/gtest.h>

#include <filesystem>
#include <opencv2/imgproc.hpp>
#include <optional>

#include "facet/tracker/face_detector.h"
#include "test_data.h"
#include "train/face_set.h"
#include "train/pairs.h"

using namespace facet;
using namespace facet::tracker;

namespace {

constexpr int kFaces = 12;

struct Placed {
  cv::Mat canvas;  // 640×480 grey, flat 96 around the face crop
  FaceBox truth;   // the face's landmark box, frame pixels
  hal::LumaView view() const { return {canvas.data, canvas.cols, canvas.rows, int(canvas.step)}; }
};

// Dev face i, its crop shrunk to 200 px high, at (ox, oy) of a 640×480 frame.
Placed place(const train::FaceSet& set, size_t i, int ox, int oy) {
  Placed p{cv::Mat(480, 640, CV_8UC1, cv::Scalar(96)), {}};
  cv::Mat grey, small;
  cv::cvtColor(set.images[i], grey, cv::COLOR_BGR2GRAY);
  const double k = 200.0 / grey.rows;
  cv::resize(grey, small, cv::Size(), k, k, cv::INTER_AREA);
  small.copyTo(p.canvas(cv::Rect(ox, oy, small.cols, small.rows)));
  std::vector<float> pts(136);
  for (size_t j = 0; j < 68; ++j)
    pts[2 * j] = float(set.landmarks[i][2 * j] * k + ox),
            pts[2 * j + 1] = float(set.landmarks[i][2 * j + 1] * k + oy);
  p.truth = train::landmark_bbox(pts);
  return p;
}

bool hits(const std::vector<FaceBox>& faces, const FaceBox& truth) {
  for (const FaceBox& b : faces)
    if (box_iou(b, truth) >= 0.25f) return true;
  return false;
}

class FaceDetectorTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (test::data_dir().empty() ||
        !std::filesystem::exists(test::data_dir() + "/faces-300w/dev/landmarks.tsv"))
      GTEST_SKIP() << "no dev faces";
    auto s = train::load_face_set(test::data_dir() + "/faces-300w/dev", true);
    ASSERT_TRUE(s.has_value()) << s.error().message;
    set_ = std::move(*s);
    auto d = FaceDetector::create();
    if (!d) GTEST_SKIP() << d.error().message;  // no opencv-data cascade
    det_.emplace(std::move(*d));
  }
  train::FaceSet set_;
  std::optional<FaceDetector> det_;
};

}  // namespace

TEST_F(FaceDetectorTest, WholeFrameAndNearSearchFindThePlacedFace) {
  int full = 0, near = 0;
  for (size_t i = 0; i < kFaces; ++i) {
    // Right half of the frame, so that a box at the same place in frame coordinates cannot be a
    // region-relative box by accident.
    const Placed p = place(set_, i, 380 + int(i % 4) * 10, 200 + int(i % 3) * 20);
    auto f = det_->detect(p.view());
    ASSERT_TRUE(f.has_value()) << f.error().message;
    full += hits(*f, p.truth);
    const FaceBox moved{p.truth.x - 0.1f * p.truth.w, p.truth.y + 0.08f * p.truth.h, p.truth.w,
                        p.truth.h};
    auto n = det_->detect_near(p.view(), moved);
    ASSERT_TRUE(n.has_value()) << n.error().message;
    near += hits(*n, p.truth);
    for (const FaceBox& b :
         *n) {  // inside the searched region: the moved box grown by half its size
      EXPECT_GE(b.x, moved.x - 0.5f * moved.w - 1);
      EXPECT_LE(b.x + b.w, moved.x + 1.5f * moved.w + 1);
    }
  }
  // Measured 10/12 and 10/12 (docs/experiments/2026-12-13-fixed_point.md: 152/165 and 153/165 over all dev faces).
  EXPECT_GE(full, kFaces - 3);
  EXPECT_GE(near, kFaces - 3);
}

TEST_F(FaceDetectorTest, NearSearchAwayFromTheFaceFindsNothing) {
  for (size_t i = 0; i < kFaces; ++i) {
    const Placed p = place(set_, i, 400, 240);
    // The same size of box on the empty left part of the frame.
    const FaceBox away{40, 60, p.truth.w, p.truth.h};
    auto n = det_->detect_near(p.view(), away);
    ASSERT_TRUE(n.has_value()) << n.error().message;
    EXPECT_FALSE(hits(*n, p.truth));
    EXPECT_TRUE(n->empty()) << "face " << i << ": " << n->size() << " boxes on a flat region";
  }
}

TEST_F(FaceDetectorTest, MalformedInputIsAnErrorAndABoxOutsideTheFrameFindsNothing) {
  const Placed p = place(set_, 0, 100, 100);
  EXPECT_FALSE(det_->detect(hal::LumaView{}).has_value());
  EXPECT_FALSE(det_->detect_near(hal::LumaView{}, p.truth).has_value());
  EXPECT_FALSE(det_->detect_near(p.view(), FaceBox{10, 10, 0, 50}).has_value());
  EXPECT_FALSE(det_->detect_near(p.view(), FaceBox{10, 10, 50, -1}).has_value());
  auto out = det_->detect_near(p.view(), FaceBox{2000, 2000, 100, 100});
  ASSERT_TRUE(out.has_value()) << out.error().message;
  EXPECT_TRUE(out->empty());
  // Mostly outside: the part inside the frame is smaller than the smallest face searched.
  auto edge = det_->detect_near(p.view(), FaceBox{-140, 200, 100, 100});
  ASSERT_TRUE(edge.has_value()) << edge.error().message;
  EXPECT_TRUE(edge->empty());
}
