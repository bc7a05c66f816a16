#pragma once
// The USB webcam (DESIGN §4, §4.1; docs/uvc.md): the gadget's UVC function serving the tracker's own
// camera frames, optionally with the landmarks drawn.
//
//   parse_uvc_options(json)      sinks.uvc, validated like every sink (unknown fields refused,
//                                ranges named: "sinks.uvc.modes[1].width: ...")
//   uvc_function_spec(opt, cam)  the modes served: the configured ones (default YUYV 640×480 and
//                                MJPEG 1280×720 at 30 fps) plus the camera's native mode, each with
//                                the frame rates it really achieves (no faster than the camera; an
//                                uncompressed mode no faster than the isochronous budget allows)
//   build_uvc_function(fs, dir)  the configfs tree of functions/uvc.<n> (golden listing in tests)
//   UvcFrameEncoder              a Frame → the committed mode's bytes (YUYV or JPEG)
//   UvcStreamer                  the gadget's video node: events, probe/commit, STREAMON/OFF,
//                                V4L2 OUTPUT buffers (mmap), an encoder thread
//   make_uvc_sink(streamer)      the facetd sink that hands frames to the streamer
//
// Lifecycle rule (Linux 6.1 f_uvc): the function connects when a process subscribes to
// UVC_EVENT_SETUP on the gadget's video node and disconnects the WHOLE composite gadget when that
// subscription goes (close). So the UvcStreamer opens the node once, right after the UDC is bound,
// and keeps it open until the gadget is unbound; host close/reopen, STREAMOFF/ON, format changes
// and unplug/replug (DISCONNECT/CONNECT events) are handled inside without closing it.

#include <nlohmann/json_fwd.hpp>

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "facet/hal/camera.h"
#include "facet/hal/error.h"
#include "facet/hal/frame.h"
#include "facet/output/sink.h"
#include "facet/output/usb/gadget.h"
#include "facet/output/usb/uvc_control.h"

namespace facet::output::usb {

struct UvcModeOption {
  bool mjpeg = false;       // "format": "yuyv" | "mjpeg"
  int width = 0, height = 0;  // 16..4096, even
  std::vector<int> fps;     // 1..120 each, highest first after parsing; the first is the default
};

struct UvcOptions {
  std::vector<UvcModeOption> modes;  // default: yuyv 640×480 @30, mjpeg 1280×720 @30
  bool native = true;                // also serve the camera's own size (and MJPEG if it gives MJPEG)
  bool overlay = false;              // draw the 68 landmarks (when tracked)
  int mjpeg_quality = 85;            // 1..100
  int maxpacket = 3072;              // streaming_maxpacket: 1..3072; above 1024 a multiple of 1024
  int interval = 1;                  // streaming_interval, 1..16 (2^(n-1) microframes at high speed)
  int buffers = 4;                   // V4L2 OUTPUT buffers, 2..8
};

// sinks.uvc options. EINVAL naming the field ("sinks.uvc.mjpeg_quality: ...").
Result<UvcOptions> parse_uvc_options(const nlohmann::json& options);

// Payload bytes per second the isochronous endpoint carries at high speed: (maxpacket − 12-byte
// payload header) × 8000 / 2^(interval−1).
double uvc_iso_budget_bytes_per_s(int maxpacket, int interval);
// Bytes of one uncompressed YUYV frame (the UVC worst case for MJPEG as well).
inline uint32_t uvc_yuyv_frame_bytes(int width, int height) { return uint32_t(width) * uint32_t(height) * 2; }

struct UvcFunctionSpec {
  std::vector<UvcFormatDesc> formats;  // [0] = YUYV (if any), then MJPEG (if any)
  int maxpacket = 3072, interval = 1, maxburst = 0;
  std::vector<std::string> notes;      // modes dropped or rates capped, and why (for the log)
};

// The modes served for `opt` and the camera (`camera` may be null when unknown; then no native mode
// and no camera cap). EINVAL when no mode is left.
Result<UvcFunctionSpec> uvc_function_spec(const UvcOptions& opt, const hal::CameraInfo* camera);

// Creates the UVC function's tree under `function_dir` (functions/uvc.<n>, already made):
//   control/header/h → control/class/{fs,ss}; streaming/uncompressed/u/<W>x<H> (YUY2) and
//   streaming/mjpeg/m/<W>x<H> with wWidth, wHeight, dwMinBitRate = dwMaxBitRate (bytes × 8 × the
//   default rate), dwMaxVideoFrameBufferSize, dwDefaultFrameInterval, dwFrameInterval (one per
//   line); streaming/header/h → u, m; streaming/class/{fs,hs,ss}/h → the header;
//   streaming_maxpacket, streaming_interval, streaming_maxburst.
// Frame attributes are written before their format is linked (the kernel refuses them after).
Result<void> build_uvc_function(ConfigfsOps& fs, const std::string& function_dir, const UvcFunctionSpec& spec);
// Removes what build_uvc_function made (links first), leaving the function folder itself.
Result<void> teardown_uvc_function(ConfigfsOps& fs, const std::string& function_dir);

// Converts frames to the committed mode. YUYV: a Frame whose native buffer is YUYV of that size
// (and no overlay) is copied byte for byte; anything else goes through BGR (OpenCV: resize with
// INTER_AREA, BT.601 limited-range YUYV, chroma of each pixel pair averaged). MJPEG: a native JPEG
// of that size is passed through; otherwise libjpeg-turbo encodes 4:2:2 at `quality`.
// Landmarks (when given) are drawn scaled to the output size. One thread at a time.
class UvcFrameEncoder {
 public:
  UvcFrameEncoder();
  ~UvcFrameEncoder();
  UvcFrameEncoder(const UvcFrameEncoder&) = delete;
  UvcFrameEncoder& operator=(const UvcFrameEncoder&) = delete;

  struct Target {
    bool mjpeg = false;
    int width = 0, height = 0;
    int quality = 85;
  };
  // Writes the frame into `out` (resized to the bytes written). `landmarks` = 68 points in the
  // frame's pixel coordinates, or empty. EINVAL for a frame without pixels.
  Result<void> encode(const hal::Frame& frame, const Target& target, std::span<const float> landmarks_xy,
                      std::vector<uint8_t>& out);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

struct UvcStats {
  uint64_t attaches = 0;  // opens of the gadget's node (1 + reattachments after a UDC rebind)
  uint64_t connects = 0, disconnects = 0, streamons = 0, streamoffs = 0;
  uint64_t setups = 0, stalls = 0, bad_data = 0;
  uint64_t frames_queued = 0;   // buffers filled and queued to the gadget
  uint64_t dropped = 0;         // frames the encoder or the buffer pool could not take in time
  uint64_t encode_errors = 0;
  uint64_t buffers_mapped = 0;  // currently mapped OUTPUT buffers (0 whenever not streaming)
  bool streaming = false;
  std::string mode;             // the committed mode, e.g. "yuyv 640x480 @30" ("" before a commit)
};

// Where the streamer's log lines go: level 0 info, 1 warning, 2 error (facetd's logger; null = stderr).
using UvcLog = std::function<void(int level, const std::string& line)>;

class UvcStreamer {
 public:
  // Finds (find_node, waiting up to 3 s for it to appear) and opens the video node of the gadget
  // bound to `udc`, subscribes to the UVC events (which connects the function) and starts the
  // event and encoder threads. `streaming_interface` is the VS interface number (configfs
  // functions/uvc.N/streaming/bInterfaceNumber).
  // Unbind/rebind of the UDC while running: the kernel unregisters the node and waits until every
  // fd and mapping of it is gone, so the streamer closes it when it sees ENODEV and reattaches to
  // the new node once the gadget is bound again (stats().attaches counts).
  static Result<std::unique_ptr<UvcStreamer>> start(const std::string& udc, const UvcFunctionSpec& spec,
                                                    const UvcOptions& opt, uint8_t streaming_interface,
                                                    UvcLog log = nullptr,
                                                    const std::string& sysfs_v4l = "/sys/class/video4linux");
  ~UvcStreamer();  // stop()
  // Stops the threads, streams off, frees the buffers, closes the node (disconnecting the gadget:
  // call it just before unbinding).
  void stop();
  // Offers a frame (from the sink's thread; never blocks on USB or the encoder). Ignored while the
  // host is not streaming; when the encoder has not taken the previous one yet, that one is dropped
  // and counted.
  void submit(const hal::FramePtr& frame, std::span<const float> landmarks_xy);
  UvcStats stats() const;
  const UvcOptions& options() const { return opt_; }

  // The gadget's video node for UDC `udc`: the /sys/class/video4linux entry whose name is the
  // UDC's (f_uvc names its node after the gadget controller). ENOENT when there is none.
  static Result<std::string> find_node(const std::string& udc, const std::string& sysfs_v4l = "/sys/class/video4linux");

 private:
  UvcStreamer(UvcNegotiator n, UvcOptions opt) : neg_(std::move(n)), opt_(std::move(opt)) {}
  struct Buffer {
    void* mem = nullptr;
    size_t length = 0;
    bool queued = false;
  };
  Result<void> attach();
  void detach(const char* why);
  void event_loop();
  void encode_loop();
  void handle_event(const void* ev);
  Result<void> stream_on();
  void stream_off();
  void reap_buffers();  // DQBUF whatever the gadget has sent
  std::string mode_text(const StreamingControl& c) const;
  void say(int level, const char* fmt, ...) const __attribute__((format(printf, 3, 4)));

  UvcLog log_;
  std::string udc_, sysfs_v4l_, node_;
  int fd_ = -1, wake_fd_ = -1;  // fd_ changes (detach/attach) under mu_
  UvcNegotiator neg_;
  UvcOptions opt_;
  std::thread events_, encoder_;
  std::atomic<bool> quit_{false};

  mutable std::mutex mu_;  // everything below
  std::condition_variable cv_;
  std::vector<Buffer> buffers_;
  bool streaming_ = false;
  UvcFrameEncoder::Target target_;
  uint64_t stream_id_ = 0;  // bumps at every STREAMON/OFF: an encode for an old stream is discarded
  hal::FramePtr pending_;
  std::vector<float> pending_landmarks_;
  UvcStats stats_;
};

// The "uvc" sink: publish() submits each frame (and, with overlay on, the result's landmarks when
// tracking) to the streamer. Counters: published = frames queued to USB, dropped = the streamer's
// drops. Without a streamer (facetd without usb) open() fails ENODEV saying so.
std::unique_ptr<Sink> make_uvc_sink(UvcStreamer* streamer, UvcOptions opt);
// Registers "uvc" with the sink registry (option validation; facetd's UsbPeripheral hands out the
// connected one). Safe to call more than once.
void register_uvc_sink();

}  // namespace facet::output::usb
