// libcamera backend: implemented in the HAL's libcamera work (issue: foundation). Until then it reports so.
#include "backends.h"

namespace facet::hal {

Result<std::unique_ptr<Camera>> open_libcamera_camera(const Uri& uri) {
  return fail(ENOTSUP, "libcamera:" + uri.path + ": the libcamera backend is not built in yet");
}
std::vector<CameraListing> list_libcamera_cameras() { return {}; }

}  // namespace facet::hal
