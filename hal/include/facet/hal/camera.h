#pragma once
// Camera: the one interface every frame source implements (DESIGN §1), selected by a URI:
//   replay:PATH[?fps=N&loop=1&pace=realtime|fast&drop=N&stall_ms=N&stall_at=N&vanish_after=N]
//   v4l2:/dev/videoN[?width=&height=&fps=&format=yuyv|nv12|grey|mjpeg]
//   libcamera:[camera-id][?width=&height=]
//
// Life cycle: open_camera() → start() → next()… → stop(). The caller owns the Camera
// (std::unique_ptr); frames it returns are shared (FramePtr) and may outlive stop(), but not the
// Camera object for backends whose buffers are driver-owned (they hold a reference to it).
// Thread safety: one thread calls start/next/stop; frames may be passed to other threads.

#include <chrono>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "facet/hal/error.h"
#include "facet/hal/frame.h"

namespace facet::hal {

struct CameraInfo {
  std::string uri;          // as opened
  std::string description;  // human-readable: backend, device, mode
  int width = 0;
  int height = 0;
  double fps = 0;           // nominal frame rate (0 when unknown)
  PixelFormat format = PixelFormat::kGrey;
  int64_t frame_count = -1;  // frames in a finite source (replay), -1 when endless/unknown
};

class Camera {
 public:
  virtual ~Camera() = default;

  virtual Result<void> start() = 0;
  // The next frame, waiting at most `timeout`. Errors: ETIMEDOUT (no frame in time, try again),
  // ENODATA (a finite source has ended), ENODEV (the device went away; reopen to recover).
  virtual Result<FramePtr> next(std::chrono::milliseconds timeout) = 0;
  virtual void stop() = 0;
  virtual const CameraInfo& info() const = 0;
};

// Opens the camera named by `uri` (see above). Errors name the URI part that is wrong.
Result<std::unique_ptr<Camera>> open_camera(std::string_view uri);

// One line per camera this machine has: V4L2 capture nodes and libcamera cameras, as URIs.
struct CameraListing {
  std::string uri;
  std::string description;
};
std::vector<CameraListing> list_cameras();

}  // namespace facet::hal
