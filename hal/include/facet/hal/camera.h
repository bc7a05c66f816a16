#pragma once
// Camera: the one interface every frame source implements (DESIGN §1), selected by a URI:
//   replay:PATH[?fps=N&loop=1&pace=realtime|fast&drop=N&stall_ms=N&stall_at=N&vanish_after=N]
//   v4l2:/dev/videoN[?width=&height=&fps=&format=yuyv|nv12|grey|mjpeg]
//   libcamera:[camera-id][?width=&height=]   (no id: the first camera; ids from list_cameras())
//
// Life cycle: open_camera() → start() → next()… → stop() (start() again resumes). The caller owns
// the Camera (std::unique_ptr); frames it returns are shared (FramePtr).
//
// Buffers and frames (v4l2, libcamera): a frame holds one of the camera's few driver buffers
// (typically 4) from next() until its last FramePtr is dropped; then the buffer goes back to the
// driver. Consequences:
//  - Hold frames briefly. When every buffer is held, next() times out (ETIMEDOUT, the message says
//    so): the driver has nowhere to capture into.
//  - A frame stays valid after stop(), after ENODEV and after the Camera is destroyed: the buffers,
//    the mappings and the device stay open until the last frame goes (each frame shares ownership
//    of them). So dropping the Camera does not release the device while frames are held —
//    drop the frames too before reopening the same device.
// Thread safety: one thread calls start/next/stop (and destroys the Camera); frames may be passed
// to, read on and dropped on any other threads (dropping re-queues the buffer under the camera's
// lock).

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
  // ENODATA (a finite source has ended), EBADMSG (this frame's data cannot be decoded; the camera
  // is still open and the next call moves on), ENODEV (the device went away; reopen to recover).
  virtual Result<FramePtr> next(std::chrono::milliseconds timeout) = 0;
  virtual void stop() = 0;
  virtual const CameraInfo& info() const = 0;
};

// Opens the camera named by `uri` (see above). Errors name the URI part that is wrong.
Result<std::unique_ptr<Camera>> open_camera(std::string_view uri);
// Checks a camera URI's syntax and scheme without opening anything (config validation).
Result<void> check_camera_uri(std::string_view uri);

// One line per camera this machine has: V4L2 capture nodes and libcamera cameras, as URIs.
struct CameraListing {
  std::string uri;
  std::string description;
};
std::vector<CameraListing> list_cameras();

}  // namespace facet::hal
