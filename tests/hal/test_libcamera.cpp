// The libcamera backend on this machine. Build machines have no camera, so what runs here is the
// "no cameras" path, which must be a clear Error (not an abort inside libcamera); with a camera
// attached the zero-camera case skips and the unknown-id case still runs.

#include <gtest/gtest.h>

#include "facet/hal/camera.h"

namespace facet::hal {
namespace {

bool has_libcamera_camera() {
  for (const auto& c : list_cameras()) {
    if (c.uri.rfind("libcamera:", 0) == 0) return true;
  }
  return false;
}

TEST(Libcamera, NoCamerasIsAClearError) {
  if (has_libcamera_camera()) GTEST_SKIP() << "this machine has a libcamera camera";
  for (const char* uri : {"libcamera:", "libcamera:?width=640&height=480", "libcamera:/base/some/id"}) {
    auto cam = open_camera(uri);
    ASSERT_FALSE(cam) << uri;
    EXPECT_EQ(cam.error().code, ENODEV) << uri;
    EXPECT_EQ(cam.error().message, "libcamera: no cameras found") << uri;
  }
}

TEST(Libcamera, BadOptionsAreRefusedBeforeOpening) {
  auto typo = open_camera("libcamera:?widht=640");
  ASSERT_FALSE(typo);
  EXPECT_EQ(typo.error().code, EINVAL);
  EXPECT_NE(typo.error().message.find("widht"), std::string::npos) << typo.error().message;
  auto half = open_camera("libcamera:?width=640");
  ASSERT_FALSE(half);
  EXPECT_NE(half.error().message.find("both width and height"), std::string::npos) << half.error().message;
}

TEST(Libcamera, UnknownIdNamesTheId) {
  if (!has_libcamera_camera()) GTEST_SKIP() << "needs a libcamera camera (the no-camera case is tested above)";
  auto cam = open_camera("libcamera:no-such-camera");
  ASSERT_FALSE(cam);
  EXPECT_EQ(cam.error().code, ENODEV);
  EXPECT_NE(cam.error().message.find("no-such-camera"), std::string::npos) << cam.error().message;
}

// The manager is shared: listing while a camera object is alive must not start a second
// CameraManager (libcamera aborts on that), and repeated opens must not leak or crash: each round
// gives the same answer, an opened camera exactly when one is listed. (With a camera attached, as
// vimc in the emulated board, the open path runs; here the no-camera path does.)
TEST(Libcamera, RepeatedListAndOpen) {
  const bool present = has_libcamera_camera();
  std::string first;
  for (int i = 0; i < 3; ++i) {
    SCOPED_TRACE("round " + std::to_string(i));
    auto a = list_cameras();
    auto cam = open_camera("libcamera:");
    auto b = list_cameras();
    EXPECT_EQ(a.size(), b.size());
    EXPECT_EQ(bool(cam), present) << (cam ? std::string("opened") : cam.error().message);
    const std::string outcome = cam ? "opened" : cam.error().message;
    if (i == 0) first = outcome;
    EXPECT_EQ(outcome, first);
  }
}

}  // namespace
}  // namespace facet::hal
