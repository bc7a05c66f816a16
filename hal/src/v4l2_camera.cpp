// V4L2 backend: single-planar video capture with mmap streaming.
//
//   v4l2:/dev/videoN[?width=W&height=H&fps=F&format=yuyv|nv12|grey|mjpeg]
//
// open: QUERYCAP (capture + streaming), ENUM_FMT, S_FMT (the driver may adjust size and format;
// what it chose is what info() reports), S_PARM for fps, REQBUFS/QUERYBUF/mmap.
// start: QBUF every free buffer, STREAMON. next: poll() with the caller's timeout, DQBUF, make a
// Frame over the buffer; grey and NV12 luma is read in place, YUYV and MJPEG are converted into a
// luma plane that belongs to that buffer. The buffer is QBUF'd again when the frame's last
// reference goes (V4l2Storage). stop: STREAMOFF. The fd and mappings live in a V4l2Stream shared
// by the camera and its frames, so frames held past stop() or past the camera stay valid; the
// mappings are dropped and the fd closed when the last of them goes.

#include <fcntl.h>
#include <linux/videodev2.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <mutex>

#include "backends.h"
#include "facet/hal/clock.h"
#include "driver_frame.h"
#include "facet/hal/convert.h"
#include "v4l2_io.h"

namespace facet::hal {
namespace {

constexpr unsigned kBufferCount = 4;
constexpr int kDefaultWidth = 640;
constexpr int kDefaultHeight = 480;

class SystemV4l2Io final : public V4l2Io {
 public:
  int open(const char* path, int flags) override { return ::open(path, flags | O_CLOEXEC); }
  int close(int fd) override { return ::close(fd); }
  int ioctl(int fd, unsigned long request, void* arg) override {
    int r;
    do {
      r = ::ioctl(fd, request, arg);
    } while (r < 0 && errno == EINTR);
    return r;
  }
  void* mmap(size_t length, int prot, int flags, int fd, off_t offset) override {
    return ::mmap(nullptr, length, prot, flags, fd, offset);
  }
  int munmap(void* addr, size_t length) override { return ::munmap(addr, length); }
  int poll(pollfd* fds, nfds_t nfds, int timeout_ms) override { return ::poll(fds, nfds, timeout_ms); }
};

std::string fourcc_text(uint32_t f) {
  std::string s;
  for (int i = 0; i < 4; ++i) s += char((f >> (8 * i)) & 0xFF);
  return s;
}

bool to_pixel_format(uint32_t fourcc, PixelFormat& out) {
  switch (fourcc) {
    case V4L2_PIX_FMT_GREY: out = PixelFormat::kGrey; return true;
    case V4L2_PIX_FMT_YUYV: out = PixelFormat::kYuyv; return true;
    case V4L2_PIX_FMT_NV12: out = PixelFormat::kNv12; return true;
    case V4L2_PIX_FMT_MJPEG:
    case V4L2_PIX_FMT_JPEG: out = PixelFormat::kMjpeg; return true;
    default: return false;
  }
}

// Device errors that mean the camera is gone (unplugged, driver unbound, queue in error state).
bool is_gone(int err) { return err == ENODEV || err == EPIPE || err == ENXIO || err == EIO; }

std::string errstr(int err) { return errno_name(err) + " (" + std::strerror(err) + ")"; }

// The fd, the mapped buffers and their states, shared by the camera and the frames it handed out.
class V4l2Stream {
 public:
  enum class State { kIdle, kQueued, kHeld };  // ours and free / with the driver / in a Frame
  struct Buffer {
    uint8_t* map = nullptr;
    size_t length = 0;
    std::unique_ptr<uint8_t[]> luma;  // converted luma (YUYV, MJPEG); null when read in place
    State state = State::kIdle;
  };

  V4l2Stream(std::shared_ptr<V4l2Io> io, int fd, std::string dev)
      : io_(std::move(io)), fd_(fd), dev_(std::move(dev)) {}

  ~V4l2Stream() {
    std::lock_guard lock(mu_);
    if (streaming_ && !gone_) {
      int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      io_->ioctl(fd_, VIDIOC_STREAMOFF, &type);
    }
    for (auto& b : buffers_) {
      if (b.map != nullptr) io_->munmap(b.map, b.length);
    }
    if (!buffers_.empty() && !gone_) {
      v4l2_requestbuffers req{};
      req.count = 0;
      req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      req.memory = V4L2_MEMORY_MMAP;
      io_->ioctl(fd_, VIDIOC_REQBUFS, &req);
    }
    io_->close(fd_);
  }

  V4l2Io& io() { return *io_; }
  int fd() const { return fd_; }
  const std::string& dev() const { return dev_; }
  std::mutex& mutex() { return mu_; }
  std::vector<Buffer>& buffers() { return buffers_; }
  bool streaming() const { return streaming_; }
  void set_streaming(bool s) { streaming_ = s; }
  bool gone() const { return gone_; }
  void set_gone() { gone_ = true; }

  // Gives buffer `i` to the driver. Requires mu_ held.
  Result<void> queue_locked(uint32_t i) {
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = i;
    if (io_->ioctl(fd_, VIDIOC_QBUF, &b) < 0) {
      int err = errno;
      buffers_[i].state = State::kIdle;
      if (is_gone(err)) gone_ = true;
      return fail(is_gone(err) ? ENODEV : err, "v4l2:" + dev_ + ": VIDIOC_QBUF buffer " + std::to_string(i) +
                                                   ": " + errstr(err));
    }
    buffers_[i].state = State::kQueued;
    return {};
  }

  // A frame let go of buffer `i` (any thread): back to the driver while streaming.
  void release(uint32_t i) {
    std::lock_guard lock(mu_);
    buffers_[i].state = State::kIdle;
    if (streaming_ && !gone_) (void)queue_locked(i);  // a failure marks the stream gone; next() reports it
  }

 private:
  std::shared_ptr<V4l2Io> io_;
  int fd_;
  std::string dev_;
  std::mutex mu_;
  std::vector<Buffer> buffers_;
  // Atomic: next() checks them without the mutex; they change under it.
  std::atomic<bool> streaming_ = false;
  std::atomic<bool> gone_ = false;
};

using V4l2Storage = BufferLease<V4l2Stream, uint32_t>;

struct Negotiated {
  uint32_t fourcc = 0;
  PixelFormat format = PixelFormat::kGrey;
  int width = 0, height = 0, stride = 0;
  size_t size_image = 0;
  double fps = 0;
};

class V4l2Camera final : public Camera {
 public:
  V4l2Camera(std::shared_ptr<V4l2Stream> s, Negotiated n, CameraInfo info)
      : s_(std::move(s)), n_(n), info_(std::move(info)) {}
  ~V4l2Camera() override { stop(); }

  Result<void> start() override {
    std::lock_guard lock(s_->mutex());
    if (s_->gone()) return fail(ENODEV, "v4l2:" + s_->dev() + ": device is gone");
    if (s_->streaming()) return {};
    auto& bufs = s_->buffers();
    for (uint32_t i = 0; i < bufs.size(); ++i) {
      if (bufs[i].state != V4l2Stream::State::kIdle) continue;
      if (auto r = s_->queue_locked(i); !r) return r;
    }
    int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (s_->io().ioctl(s_->fd(), VIDIOC_STREAMON, &type) < 0) {
      int err = errno;
      if (is_gone(err)) s_->set_gone();
      return fail(is_gone(err) ? ENODEV : err, "v4l2:" + s_->dev() + ": VIDIOC_STREAMON: " + errstr(err));
    }
    s_->set_streaming(true);
    return {};
  }

  Result<FramePtr> next(std::chrono::milliseconds timeout) override {
    if (!s_->streaming()) return fail(EINVAL, "v4l2:" + s_->dev() + ": next() before start()");
    const int64_t deadline = monotonic_ns() + int64_t(timeout.count()) * 1000000;
    for (;;) {
      if (s_->gone()) return fail(ENODEV, "v4l2:" + s_->dev() + ": device disconnected");
      int64_t left_ms = std::max<int64_t>(0, (deadline - monotonic_ns() + 999999) / 1000000);
      pollfd p{s_->fd(), POLLIN, 0};
      int pr = s_->io().poll(&p, 1, int(std::min<int64_t>(left_ms, 1 << 30)));
      if (pr < 0) {
        if (errno == EINTR) continue;
        return fail(errno, "v4l2:" + s_->dev() + ": poll: " + errstr(errno));
      }
      if (pr == 0) return timed_out(timeout);
      // POLLIN: a buffer is done. POLLERR/POLLHUP: DQBUF tells what went wrong.
      v4l2_buffer b{};
      b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      b.memory = V4L2_MEMORY_MMAP;
      std::unique_lock lock(s_->mutex());
      if (s_->io().ioctl(s_->fd(), VIDIOC_DQBUF, &b) < 0) {
        int err = errno;
        if (err == EAGAIN) {
          lock.unlock();
          if (monotonic_ns() >= deadline) return timed_out(timeout);
          // vb2 also reports POLLERR while streaming with no buffer queued yet (every buffer
          // held by frames across a stop/start): not an unplug; wait a little for a release.
          if (p.revents & (POLLERR | POLLHUP)) sleep_until_ns(std::min(deadline, monotonic_ns() + 2000000));
          continue;
        }
        if (is_gone(err) || (p.revents & POLLHUP)) {
          s_->set_gone();
          return fail(ENODEV, "v4l2:" + s_->dev() + ": device disconnected (VIDIOC_DQBUF: " + errstr(err) + ")");
        }
        return fail(err, "v4l2:" + s_->dev() + ": VIDIOC_DQBUF: " + errstr(err));
      }
      auto& bufs = s_->buffers();
      if (b.index >= bufs.size()) {
        return fail(EPROTO, "v4l2:" + s_->dev() + ": driver returned buffer index " + std::to_string(b.index));
      }
      auto frame = make_frame(b);
      if (!frame) {
        // A corrupt or short frame: the buffer goes back to the driver and the caller hears of it
        // (EBADMSG: bad data, the camera is still there), so a camera that sends nothing but bad
        // frames can be told from a stalled one.
        ++bad_frames_;
        last_bad_ = frame.error().message;
        if (auto r = s_->queue_locked(b.index); !r) return unexpected<Error>(r.error());
        return fail(EBADMSG, "v4l2:" + s_->dev() + ": frame " + std::to_string(b.sequence) + ": " + last_bad_);
      }
      bufs[b.index].state = V4l2Stream::State::kHeld;
      return frame;
    }
  }

  void stop() override {
    std::lock_guard lock(s_->mutex());
    if (!s_->streaming()) return;
    if (!s_->gone()) {
      int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      if (s_->io().ioctl(s_->fd(), VIDIOC_STREAMOFF, &type) < 0 && is_gone(errno)) s_->set_gone();
    }
    // STREAMOFF hands every queued buffer back to us; held ones stay with their frames.
    for (auto& buf : s_->buffers()) {
      if (buf.state == V4l2Stream::State::kQueued) buf.state = V4l2Stream::State::kIdle;
    }
    s_->set_streaming(false);
  }

  const CameraInfo& info() const override { return info_; }

 private:
  Result<FramePtr> timed_out(std::chrono::milliseconds timeout) {
    size_t held = 0;
    {
      std::lock_guard lock(s_->mutex());
      for (auto& buf : s_->buffers()) held += buf.state == V4l2Stream::State::kHeld ? 1 : 0;
    }
    std::string msg = "v4l2:" + s_->dev() + ": no frame within " + std::to_string(timeout.count()) + " ms";
    if (held == s_->buffers().size()) {
      msg += " (all " + std::to_string(held) + " buffers are held by frames)";
    }
    if (bad_frames_ > 0) msg += "; " + std::to_string(bad_frames_) + " bad frames skipped, last: " + last_bad_;
    return fail(ETIMEDOUT, msg);
  }

  // Requires the stream mutex held.
  Result<FramePtr> make_frame(const v4l2_buffer& b) {
    auto& buf = s_->buffers()[b.index];
    if (b.flags & V4L2_BUF_FLAG_ERROR) {
      return fail(EIO, "buffer " + std::to_string(b.index) + " flagged V4L2_BUF_FLAG_ERROR");
    }
    size_t used = std::min<size_t>(b.bytesused, buf.length);
    std::span<const uint8_t> data(buf.map, used);
    const int w = n_.width, h = n_.height;
    auto made = frame_over_buffer(n_.format, data, w, h, n_.stride, {buf.luma.get(), size_t(w) * size_t(h), w}, jpeg_);
    if (!made) return unexpected<Error>(made.error());
    auto& f = *made;
    // The driver's 32-bit sequence, widened so that a wrap does not look like a huge gap.
    if (have_seq_ && b.sequence < last_seq32_) seq_high_ += uint64_t(1) << 32;
    have_seq_ = true;
    last_seq32_ = b.sequence;
    f->sequence = seq_high_ | b.sequence;
    const bool mono = (b.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC;
    if (mono && (b.timestamp.tv_sec != 0 || b.timestamp.tv_usec != 0)) {
      f->capture_ns = int64_t(b.timestamp.tv_sec) * 1000000000 + int64_t(b.timestamp.tv_usec) * 1000;
    } else {
      f->capture_ns = monotonic_ns();  // driver gives no monotonic stamp: the dequeue time is the best guess
    }
    f->storage = std::make_shared<V4l2Storage>(s_, b.index);
    return FramePtr(std::move(f));
  }

  std::shared_ptr<V4l2Stream> s_;
  Negotiated n_;
  CameraInfo info_;
  JpegDecoder jpeg_;
  bool have_seq_ = false;
  uint32_t last_seq32_ = 0;
  uint64_t seq_high_ = 0;
  int64_t bad_frames_ = 0;
  std::string last_bad_;
};

uint32_t device_caps(const v4l2_capability& cap) {
  return (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
}

std::vector<uint32_t> enum_formats(V4l2Io& io, int fd) {
  std::vector<uint32_t> out;
  for (uint32_t i = 0; i < 256; ++i) {
    v4l2_fmtdesc d{};
    d.index = i;
    d.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (io.ioctl(fd, VIDIOC_ENUM_FMT, &d) < 0) break;
    out.push_back(d.pixelformat);
  }
  return out;
}

std::string cstr(const uint8_t* s, size_t n) { return std::string(reinterpret_cast<const char*>(s), strnlen(reinterpret_cast<const char*>(s), n)); }

// What a v4l2: URI asks for: the node, the size, the rate (0: the driver's) and the format (0: choose).
struct V4l2Request {
  std::string dev, name;
  int width = 0, height = 0;
  double fps = 0;
  std::string format;
  uint32_t fourcc = 0;
};

Result<V4l2Request> read_request(const Uri& uri) {
  V4l2Request q;
  q.dev = uri.path;
  q.name = "v4l2:" + q.dev;
  if (auto r = uri.check_keys({"width", "height", "fps", "format"}); !r) return fail(r.error().code, q.name + ": " + r.error().message);
  if (q.dev.empty()) return fail(EINVAL, "v4l2: no device given (v4l2:/dev/videoN)");
  auto width = uri.get_int("width", kDefaultWidth, 1, 16384);
  auto height = uri.get_int("height", kDefaultHeight, 1, 16384);
  auto fps = uri.get_double("fps", 0, 0, 1000);
  for (auto* r : {&width, &height}) {
    if (!*r) return fail(r->error().code, q.name + ": " + r->error().message);
  }
  if (!fps) return fail(fps.error().code, q.name + ": " + fps.error().message);
  q.width = int(*width);
  q.height = int(*height);
  q.fps = *fps;
  q.format = uri.get("format", "");
  if (q.format == "yuyv") q.fourcc = V4L2_PIX_FMT_YUYV;
  else if (q.format == "nv12") q.fourcc = V4L2_PIX_FMT_NV12;
  else if (q.format == "grey") q.fourcc = V4L2_PIX_FMT_GREY;
  else if (q.format == "mjpeg") q.fourcc = V4L2_PIX_FMT_MJPEG;
  else if (!q.format.empty()) return fail(EINVAL, q.name + ": option 'format=" + q.format + "': expected yuyv, nv12, grey or mjpeg");
  return q;
}

// A single-planar streaming capture node; "card, driver" for the description.
Result<std::string> check_capture_node(V4l2Io& io, int fd, const std::string& name) {
  v4l2_capability cap{};
  if (io.ioctl(fd, VIDIOC_QUERYCAP, &cap) < 0) {
    return fail(errno == ENOTTY ? ENOTSUP : errno, name + ": VIDIOC_QUERYCAP: " + errstr(errno) + " (not a V4L2 device?)");
  }
  const uint32_t caps = device_caps(cap);
  const std::string card = cstr(cap.card, sizeof cap.card), driver = cstr(cap.driver, sizeof cap.driver);
  if (!(caps & V4L2_CAP_VIDEO_CAPTURE)) {
    return fail(ENOTSUP, name + " (" + driver + "): not a single-planar video capture node" +
                             ((caps & V4L2_CAP_VIDEO_CAPTURE_MPLANE) ? " (multi-planar only)" : ""));
  }
  if (!(caps & V4L2_CAP_STREAMING)) return fail(ENOTSUP, name + " (" + driver + "): no streaming I/O");
  return card + ", " + driver;
}

// The fourcc to ask for: the requested one (MJPEG also as JPEG), else the first of the preference
// list the driver offers.
Result<uint32_t> choose_fourcc(V4l2Io& io, int fd, const V4l2Request& q) {
  auto formats = enum_formats(io, fd);
  auto offered = [&](uint32_t f) { return std::find(formats.begin(), formats.end(), f) != formats.end(); };
  std::string have;
  for (uint32_t f : formats) have += (have.empty() ? "" : ",") + fourcc_text(f);
  if (q.fourcc != 0) {
    const bool as_jpeg = q.fourcc == V4L2_PIX_FMT_MJPEG && !offered(V4L2_PIX_FMT_MJPEG) && offered(V4L2_PIX_FMT_JPEG);
    if (!offered(q.fourcc) && !as_jpeg) return fail(ENOTSUP, q.name + ": format " + q.format + " not offered (driver has: " + have + ")");
    return as_jpeg ? uint32_t(V4L2_PIX_FMT_JPEG) : q.fourcc;
  }
  // Colour formats first (UVC pass-through needs them), cheapest luma first among them; grey
  // before MJPEG, whose decode costs the most.
  for (uint32_t pref : {V4L2_PIX_FMT_NV12, V4L2_PIX_FMT_YUYV, V4L2_PIX_FMT_GREY, V4L2_PIX_FMT_MJPEG, V4L2_PIX_FMT_JPEG}) {
    if (offered(pref)) return pref;
  }
  return fail(ENOTSUP, q.name + ": no usable format (driver has: " + have + "; facet reads GREY, NV12, YUYV, MJPG)");
}

// S_FMT with `fourcc` at the requested size; the driver's choice is what the camera runs with.
Result<Negotiated> set_format(V4l2Io& io, int fd, const V4l2Request& q, uint32_t fourcc) {
  v4l2_format fmt{};
  fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  fmt.fmt.pix.width = uint32_t(q.width);
  fmt.fmt.pix.height = uint32_t(q.height);
  fmt.fmt.pix.pixelformat = fourcc;
  fmt.fmt.pix.field = V4L2_FIELD_NONE;
  if (io.ioctl(fd, VIDIOC_S_FMT, &fmt) < 0) {
    return fail(errno, q.name + ": VIDIOC_S_FMT " + fourcc_text(fourcc) + " " + std::to_string(q.width) + "x" +
                           std::to_string(q.height) + ": " + errstr(errno));
  }
  Negotiated n;
  // A requested format must be kept (MJPEG may run as JPEG); a chosen one may be changed to another.
  if (!to_pixel_format(fmt.fmt.pix.pixelformat, n.format) || (q.fourcc != 0 && fmt.fmt.pix.pixelformat != fourcc)) {
    return fail(ENOTSUP, q.name + ": asked for " + fourcc_text(fourcc) + ", driver chose " + fourcc_text(fmt.fmt.pix.pixelformat));
  }
  n.fourcc = fmt.fmt.pix.pixelformat;
  n.width = int(fmt.fmt.pix.width);
  n.height = int(fmt.fmt.pix.height);
  n.size_image = fmt.fmt.pix.sizeimage;
  const int packed = n.format == PixelFormat::kYuyv ? 2 * n.width : n.width;
  n.stride = int(fmt.fmt.pix.bytesperline);
  if (n.format == PixelFormat::kMjpeg) n.stride = 0;
  else if (n.stride == 0) n.stride = packed;
  if (n.width <= 0 || n.height <= 0 || (n.format != PixelFormat::kMjpeg && n.stride < packed) ||
      (n.format == PixelFormat::kYuyv && n.width % 2 != 0)) {
    return fail(EPROTO, q.name + ": driver set an unusable format " + std::to_string(n.width) + "x" +
                            std::to_string(n.height) + " stride " + std::to_string(n.stride));
  }
  return n;
}

// The frame rate: S_PARM when asked (and supported); the driver's rate is reported either way (0: unknown).
Result<double> set_frame_rate(V4l2Io& io, int fd, const V4l2Request& q, const std::string& fps_text) {
  v4l2_streamparm parm{};
  parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  bool have_parm = io.ioctl(fd, VIDIOC_G_PARM, &parm) == 0;
  if (q.fps > 0) {
    if (!have_parm || !(parm.parm.capture.capability & V4L2_CAP_TIMEPERFRAME)) {
      return fail(ENOTSUP, q.name + ": the driver cannot set the frame rate (no V4L2_CAP_TIMEPERFRAME)");
    }
    parm.parm.capture.timeperframe.numerator = 1000;
    parm.parm.capture.timeperframe.denominator = uint32_t(std::lround(q.fps * 1000));
    if (io.ioctl(fd, VIDIOC_S_PARM, &parm) < 0) return fail(errno, q.name + ": VIDIOC_S_PARM fps=" + fps_text + ": " + errstr(errno));
    have_parm = true;
  }
  if (have_parm && parm.parm.capture.timeperframe.numerator > 0) {
    return double(parm.parm.capture.timeperframe.denominator) / parm.parm.capture.timeperframe.numerator;
  }
  return 0.0;
}

// REQBUFS and one mmap per buffer (owned by the stream from here); YUYV and MJPEG get a luma plane each.
Result<uint32_t> map_buffers(V4l2Io& io, V4l2Stream& s, int fd, const std::string& name, const Negotiated& n) {
  v4l2_requestbuffers req{};
  req.count = kBufferCount;
  req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  req.memory = V4L2_MEMORY_MMAP;
  if (io.ioctl(fd, VIDIOC_REQBUFS, &req) < 0) return fail(errno, name + ": VIDIOC_REQBUFS: " + errstr(errno));
  if (req.count < 2) return fail(ENOMEM, name + ": driver gave " + std::to_string(req.count) + " buffers (need 2+)");
  auto& bufs = s.buffers();
  bufs.resize(req.count);
  for (uint32_t i = 0; i < req.count; ++i) {
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = i;
    if (io.ioctl(fd, VIDIOC_QUERYBUF, &b) < 0) return fail(errno, name + ": VIDIOC_QUERYBUF " + std::to_string(i) + ": " + errstr(errno));
    void* m = io.mmap(b.length, PROT_READ | PROT_WRITE, MAP_SHARED, fd, off_t(b.m.offset));
    if (m == MAP_FAILED) return fail(errno, name + ": mmap of buffer " + std::to_string(i) + ": " + errstr(errno));
    bufs[i].map = static_cast<uint8_t*>(m);
    bufs[i].length = b.length;
    if (n.format == PixelFormat::kYuyv || n.format == PixelFormat::kMjpeg) {
      bufs[i].luma.reset(new uint8_t[size_t(n.width) * size_t(n.height)]);
    }
  }
  return req.count;
}

}  // namespace

std::shared_ptr<V4l2Io> system_v4l2_io() { return std::make_shared<SystemV4l2Io>(); }

Result<std::unique_ptr<Camera>> open_v4l2_camera(const Uri& uri) { return open_v4l2_camera(uri, system_v4l2_io()); }

Result<std::unique_ptr<Camera>> open_v4l2_camera(const Uri& uri, std::shared_ptr<V4l2Io> io) {
  auto q = read_request(uri);
  if (!q) return unexpected<Error>(q.error());
  const std::string& name = q->name;
  int fd = io->open(q->dev.c_str(), O_RDWR | O_NONBLOCK);
  if (fd < 0) return fail(errno, name + ": cannot open: " + errstr(errno));
  // From here the stream owns the fd (and every mapping made below).
  auto s = std::make_shared<V4l2Stream>(io, fd, q->dev);
  auto node = check_capture_node(*io, fd, name);
  if (!node) return unexpected<Error>(node.error());
  auto fourcc = choose_fourcc(*io, fd, *q);
  if (!fourcc) return unexpected<Error>(fourcc.error());
  auto n = set_format(*io, fd, *q, *fourcc);
  if (!n) return unexpected<Error>(n.error());
  auto fps = set_frame_rate(*io, fd, *q, uri.get("fps", ""));
  if (!fps) return unexpected<Error>(fps.error());
  n->fps = *fps;
  auto count = map_buffers(*io, *s, fd, name, *n);
  if (!count) return unexpected<Error>(count.error());

  CameraInfo info;
  info.uri = name;
  info.width = n->width;
  info.height = n->height;
  info.fps = n->fps;
  info.format = n->format;
  char fps_text[32];
  std::snprintf(fps_text, sizeof fps_text, "%.2f", n->fps);
  info.description = "v4l2 " + q->dev + " (" + *node + "): " + std::string(to_string(n->format)) + " " +
                     std::to_string(n->width) + "x" + std::to_string(n->height) + " @" + fps_text + " fps, " +
                     std::to_string(*count) + " buffers";
  if (n->width != q->width || n->height != q->height) {
    info.description += " (asked " + std::to_string(q->width) + "x" + std::to_string(q->height) + ")";
  }
  return std::unique_ptr<Camera>(std::make_unique<V4l2Camera>(std::move(s), *n, std::move(info)));
}

std::vector<CameraListing> list_v4l2_nodes(V4l2Io& io, const std::vector<std::string>& paths) {
  std::vector<CameraListing> out;
  for (const auto& path : paths) {
    int fd = io.open(path.c_str(), O_RDWR | O_NONBLOCK);
    if (fd < 0) {
      // A node we may not open is still worth naming (the usual fix: the 'video' group).
      if (errno == EACCES || errno == EPERM) out.push_back({"v4l2:" + path, "cannot open: " + errstr(errno)});
      continue;
    }
    v4l2_capability cap{};
    if (io.ioctl(fd, VIDIOC_QUERYCAP, &cap) == 0) {
      uint32_t caps = device_caps(cap);
      if ((caps & V4L2_CAP_VIDEO_CAPTURE) && (caps & V4L2_CAP_STREAMING)) {
        std::string fmts;
        for (uint32_t f : enum_formats(io, fd)) {
          PixelFormat pf;
          if (to_pixel_format(f, pf)) fmts += (fmts.empty() ? "" : ",") + std::string(to_string(pf));
        }
        out.push_back({"v4l2:" + path, cstr(cap.card, sizeof cap.card) + " (" + cstr(cap.driver, sizeof cap.driver) +
                                           ", " + cstr(cap.bus_info, sizeof cap.bus_info) + ") formats: " +
                                           (fmts.empty() ? "none usable" : fmts)});
      }
    }
    io.close(fd);
  }
  return out;
}

std::vector<CameraListing> list_v4l2_cameras() {
  std::vector<std::pair<int, std::string>> nodes;
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator("/dev", ec)) {
    std::string fname = e.path().filename().string();
    if (fname.rfind("video", 0) != 0 || fname.size() == 5) continue;
    if (!std::all_of(fname.begin() + 5, fname.end(), ::isdigit)) continue;
    nodes.emplace_back(std::atoi(fname.c_str() + 5), e.path().string());
  }
  std::sort(nodes.begin(), nodes.end());
  std::vector<std::string> paths;
  for (auto& n : nodes) paths.push_back(n.second);
  auto io = system_v4l2_io();
  return list_v4l2_nodes(*io, paths);
}

}  // namespace facet::hal
