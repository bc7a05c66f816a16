#include "facet/hal/camera.h"

#include "backends.h"

namespace facet::hal {

std::string_view to_string(PixelFormat f) {
  switch (f) {
    case PixelFormat::kGrey: return "grey";
    case PixelFormat::kYuyv: return "yuyv";
    case PixelFormat::kNv12: return "nv12";
    case PixelFormat::kMjpeg: return "mjpeg";
    case PixelFormat::kBgr: return "bgr";
  }
  return "?";
}

Result<void> check_camera_uri(std::string_view text) {
  auto uri = parse_uri(text);
  if (!uri) return fail(uri.error().code, "camera " + uri.error().message);
  if (uri->scheme == "replay" || uri->scheme == "v4l2" || uri->scheme == "libcamera") return {};
  return fail(EINVAL, "camera '" + std::string(text) + "': unknown scheme '" + uri->scheme +
                          "' (known: replay, v4l2, libcamera)");
}

Result<std::unique_ptr<Camera>> open_camera(std::string_view text) {
  if (auto r = check_camera_uri(text); !r) return unexpected<Error>(r.error());
  auto uri = parse_uri(text);
  if (uri->scheme == "replay") return open_replay_camera(*uri);
  if (uri->scheme == "v4l2") return open_v4l2_camera(*uri);
  return open_libcamera_camera(*uri);
}

std::vector<CameraListing> list_cameras() {
  auto out = list_v4l2_cameras();
  auto lc = list_libcamera_cameras();
  out.insert(out.end(), lc.begin(), lc.end());
  return out;
}

}  // namespace facet::hal
