// libcamera backend (Debian bookworm's libcamera 0.0.3).
//
//   libcamera:[camera-id][?width=W&height=H]      (no id: the first camera libcamera lists)
//
// open: the process-wide CameraManager, get + acquire the camera, generateConfiguration({Viewfinder}),
// a format facet can read (R8, NV12 read in place; YUYV, MJPEG, RGB888 converted), validate,
// configure, FrameBufferAllocator, mmap of each buffer's dmabuf planes, one Request per buffer.
// start: Camera::start + queueRequest of every idle request. libcamera completes requests on its own
// thread (requestCompleted): the handler only pushes the request's index on a queue and signals a
// condition variable; next() waits on it with the caller's timeout and builds the Frame on the
// caller's thread. A frame's release re-queues its Request (reuse(ReuseBuffers) + queueRequest).
// As in the V4L2 backend, the libcamera objects live in a Core shared by the camera and its frames.

#include <libcamera/libcamera.h>
#include <sys/mman.h>

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <map>
#include <mutex>

#include "backends.h"
#include "facet/hal/clock.h"
#include "driver_frame.h"
#include "facet/hal/convert.h"

namespace facet::hal {
namespace {

namespace lc = libcamera;

// libcamera allows one CameraManager per process (a second one aborts): share it.
Result<std::shared_ptr<lc::CameraManager>> camera_manager() {
  static std::mutex mu;
  static std::weak_ptr<lc::CameraManager> current;
  std::lock_guard lock(mu);
  if (auto m = current.lock()) return m;
  // libcamera logs INFO and WARN lines (e.g. "No IPA found") to stderr by default; keep errors
  // only, unless the user chose levels in LIBCAMERA_LOG_LEVELS.
  setenv("LIBCAMERA_LOG_LEVELS", "*:ERROR", 0);
  auto* raw = new lc::CameraManager();
  int r = raw->start();
  if (r < 0) {
    delete raw;
    return fail(-r, "libcamera: cannot start the camera manager: " + std::string(std::strerror(-r)));
  }
  std::shared_ptr<lc::CameraManager> m(raw, [](lc::CameraManager* c) {
    c->stop();
    delete c;
  });
  current = m;
  return m;
}

bool readable(const lc::PixelFormat& f, PixelFormat& out) {
  if (f == lc::formats::R8) out = PixelFormat::kGrey;
  else if (f == lc::formats::NV12) out = PixelFormat::kNv12;
  else if (f == lc::formats::YUYV) out = PixelFormat::kYuyv;
  else if (f == lc::formats::MJPEG) out = PixelFormat::kMjpeg;
  // libcamera's formats are DRM fourccs: RGB888 is [23:0] R:G:B little-endian, i.e. B, G, R in
  // memory (OpenCV's order); BGR888 would be R, G, B and is not read.
  else if (f == lc::formats::RGB888) out = PixelFormat::kBgr;
  else return false;
  return true;
}

// The libcamera objects of one opened camera, shared by the LibcameraCamera and its frames.
class Core {
 public:
  struct Slot {
    std::unique_ptr<lc::Request> request;
    lc::FrameBuffer* buffer = nullptr;
    uint8_t* plane0 = nullptr;  // first plane, mapped
    size_t plane0_size = 0;
    std::unique_ptr<uint8_t[]> luma;  // converted luma (YUYV, MJPEG, RGB888)
    bool queued = false;
  };

  Core(std::shared_ptr<lc::CameraManager> cm, std::shared_ptr<lc::Camera> cam, std::string name)
      : cm_(std::move(cm)), cam_(std::move(cam)), name_(std::move(name)) {}

  ~Core() {
    if (running_) cam_->stop();
    cam_->requestCompleted.disconnect(this);
    cam_->disconnected.disconnect(this);
    slots_.clear();  // requests refer to the buffers: they go first
    for (auto& [addr, len] : maps_) munmap(addr, len);
    if (alloc_ && stream_ != nullptr) alloc_->free(stream_);
    alloc_.reset();
    if (acquired_) cam_->release();
    cam_.reset();
  }

  Result<void> setup(int width, int height) {
    if (cam_->acquire() < 0) return fail(EBUSY, name_ + ": camera is in use (acquire failed)");
    acquired_ = true;
    config_ = cam_->generateConfiguration({lc::StreamRole::Viewfinder});
    if (!config_ || config_->size() == 0) return fail(ENOTSUP, name_ + ": no viewfinder configuration");
    lc::StreamConfiguration& sc = config_->at(0);
    if (width > 0 && height > 0) sc.size = lc::Size(unsigned(width), unsigned(height));
    PixelFormat pf;
    if (!readable(sc.pixelFormat, pf)) {
      for (const auto& f : {lc::formats::R8, lc::formats::NV12, lc::formats::YUYV, lc::formats::MJPEG, lc::formats::RGB888}) {
        const auto offered = sc.formats().pixelformats();
        if (std::find(offered.begin(), offered.end(), f) != offered.end()) {
          sc.pixelFormat = f;
          break;
        }
      }
    }
    const std::string asked = sc.toString();
    auto status = config_->validate();
    if (status == lc::CameraConfiguration::Invalid) return fail(EINVAL, name_ + ": configuration " + asked + " is invalid");
    if (!readable(sc.pixelFormat, format_)) {
      return fail(ENOTSUP, name_ + ": camera offers " + sc.pixelFormat.toString() + " (facet reads R8, NV12, YUYV, MJPEG, RGB888)");
    }
    if (int r = cam_->configure(config_.get()); r < 0) return fail(-r, name_ + ": configure " + sc.toString() + " failed");
    adjusted_ = status == lc::CameraConfiguration::Adjusted ? " (adjusted from " + asked + ")" : "";
    width_ = int(sc.size.width);
    height_ = int(sc.size.height);
    stride_ = int(sc.stride);
    if (stride_ == 0) stride_ = format_ == PixelFormat::kYuyv ? 2 * width_ : format_ == PixelFormat::kBgr ? 3 * width_ : width_;
    stream_ = sc.stream();

    alloc_ = std::make_unique<lc::FrameBufferAllocator>(cam_);
    if (int r = alloc_->allocate(stream_); r < 0) return fail(-r, name_ + ": cannot allocate buffers");
    for (const auto& buf : alloc_->buffers(stream_)) {
      // Planes may share one dmabuf at different offsets: map each fd once, over all its planes.
      std::map<int, size_t> extent;
      for (const auto& p : buf->planes()) {
        size_t end = size_t(p.offset == lc::FrameBuffer::Plane::kInvalidOffset ? 0 : p.offset) + p.length;
        extent[p.fd.get()] = std::max(extent[p.fd.get()], end);
      }
      std::map<int, uint8_t*> base;
      for (auto [fd, len] : extent) {
        void* m = mmap(nullptr, len, PROT_READ, MAP_SHARED, fd, 0);
        if (m == MAP_FAILED) return fail(errno, name_ + ": mmap of a frame buffer failed: " + std::strerror(errno));
        maps_.emplace_back(m, len);
        base[fd] = static_cast<uint8_t*>(m);
      }
      Slot s;
      const auto& p0 = buf->planes()[0];
      size_t off = p0.offset == lc::FrameBuffer::Plane::kInvalidOffset ? 0 : p0.offset;
      s.plane0 = base[p0.fd.get()] + off;
      s.plane0_size = p0.length;
      s.buffer = buf.get();
      s.request = cam_->createRequest(slots_.size());
      if (!s.request) return fail(ENOMEM, name_ + ": createRequest failed");
      if (int r = s.request->addBuffer(stream_, s.buffer); r < 0) return fail(-r, name_ + ": Request::addBuffer failed");
      if (format_ == PixelFormat::kYuyv || format_ == PixelFormat::kMjpeg || format_ == PixelFormat::kBgr) {
        s.luma.reset(new uint8_t[size_t(width_) * size_t(height_)]);
      }
      slots_.push_back(std::move(s));
    }
    if (slots_.empty()) return fail(ENOMEM, name_ + ": the allocator gave no buffers");
    cam_->requestCompleted.connect(this, &Core::on_request_completed);
    cam_->disconnected.connect(this, &Core::on_disconnected);
    return {};
  }

  Result<void> start() {
    if (gone_) return fail(ENODEV, name_ + ": camera disconnected");
    if (running_) return {};
    if (int r = cam_->start(); r < 0) return fail(-r, name_ + ": Camera::start failed: " + std::strerror(-r));
    std::lock_guard lock(mu_);
    running_ = true;
    for (size_t i = 0; i < slots_.size(); ++i) {
      if (!slots_[i].queued && !held_[i]) {
        if (auto r = queue_locked(i); !r) return r;
      }
    }
    return {};
  }

  void stop() {
    {
      std::lock_guard lock(mu_);
      if (!running_) return;
      running_ = false;
    }
    // Not under mu_: Camera::stop cancels pending requests, whose completion handler takes mu_.
    cam_->stop();
    std::lock_guard lock(mu_);
    done_.clear();
    for (auto& s : slots_) s.queued = false;
  }

  // The index of the next completed request (now held by the caller); ETIMEDOUT or ENODEV.
  Result<size_t> wait(std::chrono::steady_clock::time_point deadline) {
    std::unique_lock lock(mu_);
    cv_.wait_until(lock, deadline, [&] { return !done_.empty() || gone_; });
    if (gone_) return fail(ENODEV, name_ + ": camera disconnected");
    if (done_.empty()) return fail(ETIMEDOUT, name_ + ": no frame in time");
    size_t i = done_.front();
    done_.pop_front();
    slots_[i].queued = false;
    held_[i] = true;
    return i;
  }

  // A frame let go of slot i (any thread), or next() rejected it.
  void release(size_t i) {
    std::lock_guard lock(mu_);
    held_[i] = false;
    if (running_ && !gone_) (void)queue_locked(i);
  }

  Slot& slot(size_t i) { return slots_[i]; }
  bool running() const { return running_; }
  int width() const { return width_; }
  int height() const { return height_; }
  int stride() const { return stride_; }
  PixelFormat format() const { return format_; }
  const std::string& adjusted() const { return adjusted_; }
  size_t buffer_count() const { return slots_.size(); }
  void init_held() { held_.assign(slots_.size(), false); }

 private:
  Result<void> queue_locked(size_t i) {
    Slot& s = slots_[i];
    s.request->reuse(lc::Request::ReuseBuffers);
    if (int r = cam_->queueRequest(s.request.get()); r < 0) {
      return fail(-r, name_ + ": queueRequest failed: " + std::strerror(-r));
    }
    s.queued = true;
    return {};
  }

  // libcamera's thread: hand the request to next() and nothing else.
  void on_request_completed(lc::Request* r) {
    std::lock_guard lock(mu_);
    if (r->status() == lc::Request::RequestCancelled) return;  // stop(): stays ours, idle
    done_.push_back(size_t(r->cookie()));
    cv_.notify_one();
  }
  void on_disconnected() {
    std::lock_guard lock(mu_);
    gone_ = true;
    cv_.notify_all();
  }

  std::shared_ptr<lc::CameraManager> cm_;  // outlives cam_ (declared first, destroyed last)
  std::shared_ptr<lc::Camera> cam_;
  std::string name_;
  std::unique_ptr<lc::CameraConfiguration> config_;
  std::unique_ptr<lc::FrameBufferAllocator> alloc_;
  lc::Stream* stream_ = nullptr;
  std::vector<std::pair<void*, size_t>> maps_;
  std::vector<Slot> slots_;
  std::vector<bool> held_;
  bool acquired_ = false;
  PixelFormat format_ = PixelFormat::kGrey;
  int width_ = 0, height_ = 0, stride_ = 0;
  std::string adjusted_;

  std::mutex mu_;
  std::condition_variable cv_;
  std::deque<size_t> done_;
  std::atomic<bool> running_ = false;
  std::atomic<bool> gone_ = false;
};

using LibcameraStorage = BufferLease<Core, size_t>;

class LibcameraCamera final : public Camera {
 public:
  LibcameraCamera(std::shared_ptr<Core> core, CameraInfo info) : core_(std::move(core)), info_(std::move(info)) {}
  ~LibcameraCamera() override { stop(); }

  Result<void> start() override { return core_->start(); }
  void stop() override { core_->stop(); }
  const CameraInfo& info() const override { return info_; }

  Result<FramePtr> next(std::chrono::milliseconds timeout) override {
    if (!core_->running()) return fail(EINVAL, info_.uri + ": next() before start()");
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    for (;;) {
      auto got = core_->wait(deadline);
      if (!got) {
        Error e = got.error();
        if (e.code == ETIMEDOUT) e.message = info_.uri + ": no frame within " + std::to_string(timeout.count()) + " ms";
        return unexpected<Error>(std::move(e));
      }
      const size_t i = *got;
      auto frame = make_frame(i);
      if (frame) return frame;
      core_->release(i);  // a failed or corrupt frame: skip it, keep the request cycling
    }
  }

 private:
  Result<FramePtr> make_frame(size_t i) {
    Core::Slot& s = core_->slot(i);
    const lc::FrameMetadata& md = s.buffer->metadata();
    if (md.status != lc::FrameMetadata::FrameSuccess) return fail(EIO, "frame not captured");
    size_t used = md.planes().size() > 0 ? std::min<size_t>(md.planes()[0].bytesused, s.plane0_size) : s.plane0_size;
    std::span<const uint8_t> data(s.plane0, used);
    const int w = core_->width(), h = core_->height(), stride = core_->stride();
    auto made = frame_over_buffer(core_->format(), data, w, h, stride, {s.luma.get(), size_t(w) * size_t(h), w}, jpeg_);
    if (!made) return unexpected<Error>(made.error());
    auto& f = *made;
    f->sequence = md.sequence;
    // libcamera's timestamps are the V4L2 buffers' (CLOCK_MONOTONIC ns).
    f->capture_ns = md.timestamp != 0 ? int64_t(md.timestamp) : monotonic_ns();
    f->storage = std::make_shared<LibcameraStorage>(core_, i);
    return FramePtr(std::move(f));
  }

  std::shared_ptr<Core> core_;
  CameraInfo info_;
  JpegDecoder jpeg_;
};

std::string model_of(const lc::Camera& cam) {
  auto model = cam.properties().get(lc::properties::Model);
  return model ? *model : std::string("camera");
}

}  // namespace

Result<std::unique_ptr<Camera>> open_libcamera_camera(const Uri& uri) {
  const std::string name = "libcamera:" + uri.path;
  if (auto r = uri.check_keys({"width", "height"}); !r) return fail(r.error().code, name + ": " + r.error().message);
  auto width = uri.get_int("width", 0, 16, 16384);
  auto height = uri.get_int("height", 0, 16, 16384);
  for (auto* r : {&width, &height}) {
    if (!*r) return fail(r->error().code, name + ": " + r->error().message);
  }
  if ((*width == 0) != (*height == 0)) return fail(EINVAL, name + ": give both width and height, or neither");
  auto cm = camera_manager();
  if (!cm) return unexpected<Error>(cm.error());
  auto cams = (*cm)->cameras();
  if (cams.empty()) return fail(ENODEV, "libcamera: no cameras found");
  std::shared_ptr<lc::Camera> cam;
  if (uri.path.empty()) {
    cam = cams.front();
  } else {
    cam = (*cm)->get(uri.path);
    if (!cam) {
      std::string known;
      for (const auto& c : cams) known += (known.empty() ? "" : ", ") + c->id();
      return fail(ENODEV, "libcamera: no camera '" + uri.path + "' (cameras: " + known + ")");
    }
  }
  const std::string id = cam->id();
  const std::string model = model_of(*cam);
  auto core = std::make_shared<Core>(*cm, std::move(cam), "libcamera:" + id);
  if (auto r = core->setup(int(*width), int(*height)); !r) return unexpected<Error>(r.error());
  core->init_held();
  CameraInfo info;
  info.uri = "libcamera:" + id;
  info.width = core->width();
  info.height = core->height();
  info.format = core->format();
  info.description = "libcamera " + model + " [" + id + "]: " + std::string(to_string(core->format())) + " " +
                     std::to_string(core->width()) + "x" + std::to_string(core->height()) + ", " +
                     std::to_string(core->buffer_count()) + " buffers" + core->adjusted();
  return std::unique_ptr<Camera>(std::make_unique<LibcameraCamera>(std::move(core), std::move(info)));
}

std::vector<CameraListing> list_libcamera_cameras() {
  std::vector<CameraListing> out;
  auto cm = camera_manager();
  if (!cm) return out;
  for (const auto& c : (*cm)->cameras()) out.push_back({"libcamera:" + c->id(), "libcamera " + model_of(*c)});
  return out;
}

}  // namespace facet::hal
