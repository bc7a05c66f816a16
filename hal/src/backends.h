#pragma once
// Private: the backend constructors behind open_camera(). Each takes the parsed URI.

#include <memory>

#include "facet/hal/camera.h"
#include "facet/hal/uri.h"

namespace facet::hal {

Result<std::unique_ptr<Camera>> open_replay_camera(const Uri& uri);
Result<std::unique_ptr<Camera>> open_v4l2_camera(const Uri& uri);
Result<std::unique_ptr<Camera>> open_libcamera_camera(const Uri& uri);

std::vector<CameraListing> list_v4l2_cameras();
std::vector<CameraListing> list_libcamera_cameras();

}  // namespace facet::hal
