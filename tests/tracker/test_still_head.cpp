// facet-eval video's still-head measure, the time-local reading (StillHead::windows_summary): windows
// are taken only where dlib's size holds and the head is frontal, and each reports the sinks' z range.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "eval/still_head.h"
#include "facet/tracker/dde_shape.h"

namespace facet::tracker::tools {
namespace {

// dlib's 68 points: a fixed face layout scaled by `size` about (320, 240).
std::vector<float> dlib_points(double size) {
  std::vector<float> p(2 * kNumLandmarks);
  for (int k = 0; k < kNumLandmarks; ++k) {
    p[2 * size_t(k)] = float(320 + size * std::cos(0.37 * k) * (1 + k % 5));
    p[2 * size_t(k) + 1] = float(240 + size * std::sin(0.37 * k) * (1 + k % 3));
  }
  return p;
}

TrackResult frame(uint64_t seq, double z_mm, double yaw_deg) {
  TrackResult r;
  r.seq = seq;
  r.capture_ns = int64_t(seq) * 33333333;  // 30 fps: facetd's smoothing runs on capture time
  r.state = TrackState::kTracking;
  r.focal_px = 600;
  const Eigen::Quaterniond q(rotation_from_euler_deg(yaw_deg, 0, 0));
  r.rotation = {float(q.w()), float(q.x()), float(q.y()), float(q.z())};
  r.translation_mm = {0, 0, float(z_mm)};
  for (int k = 0; k < kNumLandmarks; ++k) r.landmarks[size_t(k)] = {float(300 + k), float(200 + k % 7)};
  return r;
}

double field(const std::string& line, const std::string& key) {
  const size_t at = line.find(" " + key + "=");
  return at == std::string::npos ? NAN : std::stod(line.substr(at + key.size() + 2));
}

TEST(StillHead, WindowsOnlyWhereTheSizeHoldsAndTheHeadIsFrontal) {
  StillHead still;
  uint64_t seq = 0;
  // 0–89: size and z held (three 30-frame windows, z range 0); 90–119: the size grows 5 % (none);
  // 120–149: size held, head turned 20° (none); 150–179: size held, z steps by 20 mm at 165 (one
  // window whose z range shows the step).
  for (int i = 0; i < 90; ++i) still.add(frame(seq++, 500, 0), dlib_points(10));
  for (int i = 0; i < 30; ++i) still.add(frame(seq++, 500, 0), dlib_points(10 * (1 + 0.05 * (i + 1) / 30)));
  for (int i = 0; i < 30; ++i) still.add(frame(seq++, 500, 20), dlib_points(10.5));
  for (int i = 0; i < 30; ++i) still.add(frame(seq++, i < 15 ? 500 : 520, 0), dlib_points(10.5));
  const std::string line = still.windows_summary(30, 0.01);
  std::printf("%s\n", line.c_str());
  EXPECT_EQ(field(line, "windows"), 4);
  EXPECT_LT(field(line, "median"), 0.05);
  EXPECT_GT(field(line, "max"), 10);  // the step, through facetd's smoothing
  EXPECT_LE(field(line, "max"), 20.01);
  // A window longer than any run that holds finds none.
  EXPECT_EQ(field(still.windows_summary(100, 0.01), "windows"), 0);
}

}  // namespace
}  // namespace facet::tracker::tools
