// CameraIntrinsics::focal_px (tracker.h): the focal length of a known camera at a frame size.
#include <gtest/gtest.h>

#include <cmath>

#include "facet/tracker/tracker.h"

using facet::tracker::CameraIntrinsics;

TEST(CameraIntrinsics, FocalSpansTheFrameWidth) {
  // 90° across 640 px: f = 320 / tan 45° = 320.
  EXPECT_NEAR((CameraIntrinsics{90, 0}.focal_px(640, 480)), 320, 1e-9);
  // The Pi camera module 2 (IMX219, 62.2°) at 640 × 480 from its 4:3 sensor: no crop.
  EXPECT_NEAR((CameraIntrinsics{62.2, 4.0 / 3}.focal_px(640, 480)), 320 / std::tan(31.1 * M_PI / 180), 1e-9);
}

TEST(CameraIntrinsics, AFrameNarrowerThanTheSensorIsACrop) {
  // A 16:9 sensor (IMX708, 66°) delivering 640 × 480: the frame's height is the sensor's, its width
  // a crop of 480 · 16/9 = 853.3 px of field: f = 426.7 / tan 33°.
  const CameraIntrinsics v3{66, 16.0 / 9};
  EXPECT_NEAR(v3.focal_px(640, 480), 0.5 * 480 * 16 / 9 / std::tan(33 * M_PI / 180), 1e-9);
  // A wider frame than the sensor (a vertical crop) keeps the full width.
  EXPECT_NEAR(v3.focal_px(1920, 800), 960 / std::tan(33 * M_PI / 180), 1e-9);
}

TEST(CameraIntrinsics, UnknownOrDegenerateIsZero) {
  EXPECT_FALSE(CameraIntrinsics{}.known());
  EXPECT_EQ(CameraIntrinsics{}.focal_px(640, 480), 0);
  EXPECT_EQ((CameraIntrinsics{180, 0}.focal_px(640, 480)), 0);
  EXPECT_EQ((CameraIntrinsics{60, 0}.focal_px(0, 480)), 0);
}
