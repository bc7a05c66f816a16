// V4L2 backend: implemented in the HAL's V4L2 work (issue: foundation). Until then it reports so.
#include "backends.h"

namespace facet::hal {

Result<std::unique_ptr<Camera>> open_v4l2_camera(const Uri& uri) {
  return fail(ENOTSUP, "v4l2:" + uri.path + ": the V4L2 backend is not built in yet");
}
std::vector<CameraListing> list_v4l2_cameras() { return {}; }

}  // namespace facet::hal
