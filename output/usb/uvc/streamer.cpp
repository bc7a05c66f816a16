// UvcStreamer: the gadget side of the webcam (uvc.h). Two threads:
//   events   poll(node: POLLPRI, + POLLOUT while streaming; wake eventfd) → DQEVENT → probe/commit
//            answers (SEND_RESPONSE), STREAMON/OFF, CONNECT/DISCONNECT; DQBUF of sent buffers
//   encoder  the newest submitted frame → the committed mode's bytes → a free mmap buffer → QBUF
// Buffers: V4L2 MMAP. The payload is converted or encoded anyway (the host's mode rarely equals
// the camera's buffer), so importing the camera's buffer as DMABUF would only save one copy in the
// pass-through case, and the replay camera's frames are heap memory with no dmabuf to export.
#include <fcntl.h>
#include <linux/usb/g_uvc.h>
#include <linux/videodev2.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cerrno>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <chrono>
#include <filesystem>
#include <thread>
#include <fstream>

#include "facet/output/usb/uvc.h"

namespace facet::output::usb {

namespace {

int xioctl(int fd, unsigned long req, void* arg) {
  int r;
  do r = ::ioctl(fd, req, arg);
  while (r < 0 && errno == EINTR);
  return r;
}

std::string trim(std::string s) {
  while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
  return s;
}

}  // namespace

Result<std::string> UvcStreamer::find_node(const std::string& udc, const std::string& sysfs_v4l) {
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(sysfs_v4l, ec)) {
    std::ifstream in(e.path() / "name");
    std::string name;
    std::getline(in, name);
    name = trim(name);
    // f_uvc names the node after the gadget (its controller driver): "fe980000.usb" for dwc2,
    // "dummy_udc" for the UDC "dummy_udc.0".
    if (!name.empty() && (name == udc || udc.rfind(name + ".", 0) == 0))
      return "/dev/" + e.path().filename().string();
  }
  return fail(ENOENT, "uvc: no video node named after UDC '" + udc + "' in " + sysfs_v4l +
                          " (is usb_f_uvc loaded and the gadget bound?)");
}

Result<void> UvcStreamer::attach() {
  auto node = find_node(udc_, sysfs_v4l_);
  if (!node) return unexpected<Error>(node.error());
  int fd = ::open(node->c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) return fail(errno, "uvc: open '" + *node + "': " + std::strerror(errno));
  v4l2_capability cap{};
  if (xioctl(fd, VIDIOC_QUERYCAP, &cap) != 0 || std::strcmp(reinterpret_cast<char*>(cap.driver), "g_uvc") != 0) {
    ::close(fd);
    return fail(ENODEV, "uvc: '" + *node + "' is not the UVC gadget's node (driver '" +
                            reinterpret_cast<char*>(cap.driver) + "', not g_uvc)");
  }
  // SETUP last: subscribing to it is what connects the function (6.1 uvc_v4l2.c).
  for (uint32_t type : {UVC_EVENT_CONNECT, UVC_EVENT_DISCONNECT, UVC_EVENT_STREAMON, UVC_EVENT_STREAMOFF,
                        UVC_EVENT_DATA, UVC_EVENT_SETUP}) {
    v4l2_event_subscription sub{};
    sub.type = type;
    if (xioctl(fd, VIDIOC_SUBSCRIBE_EVENT, &sub) < 0) {
      int e = errno;
      ::close(fd);
      return fail(e, "uvc: subscribe to event " + std::to_string(type - V4L2_EVENT_PRIVATE_START) + " on '" +
                         *node + "': " + std::strerror(e));
    }
  }
  std::lock_guard lock(mu_);
  fd_ = fd;
  node_ = *node;
  neg_.reset();
  ++stats_.attaches;
  return {};
}

void UvcStreamer::detach(const char* why) {
  std::lock_guard lock(mu_);
  if (fd_ < 0) return;
  stream_off();  // unmaps: the kernel releases the node only when no mapping or fd is left
  ::close(fd_);
  fd_ = -1;
  say(1, "uvc: %s: %s closed; waiting for the gadget's node to come back", node_.c_str(), why);
}

Result<std::unique_ptr<UvcStreamer>> UvcStreamer::start(const std::string& udc, const UvcFunctionSpec& spec,
                                                        const UvcOptions& opt, uint8_t streaming_interface,
                                                        UvcLog log, const std::string& sysfs_v4l) {
  auto neg = UvcNegotiator::make(spec.formats, streaming_interface, uint32_t(spec.maxpacket));
  if (!neg) return unexpected<Error>(neg.error());
  std::unique_ptr<UvcStreamer> s(new UvcStreamer(std::move(*neg), opt));
  s->log_ = std::move(log);
  s->udc_ = udc;
  s->sysfs_v4l_ = sysfs_v4l;
  // The node appears shortly after the UDC is bound (devtmpfs, udev permissions).
  Result<void> a = fail(ENOENT, "");
  for (int i = 0; i < 60; ++i) {
    a = s->attach();
    if (a || (a.error().code != ENOENT && a.error().code != EACCES)) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  if (!a) return unexpected<Error>(a.error());
  s->wake_fd_ = ::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
  if (s->wake_fd_ < 0) return fail(errno, std::string("uvc: eventfd: ") + std::strerror(errno));
  s->events_ = std::thread([p = s.get()] { p->event_loop(); });
  s->encoder_ = std::thread([p = s.get()] { p->encode_loop(); });
  s->say(0, "uvc: serving on %s (streaming interface %u, %zu format(s))", s->node_.c_str(), streaming_interface,
         spec.formats.size());
  return s;
}

UvcStreamer::~UvcStreamer() { stop(); }

void UvcStreamer::say(int level, const char* fmt, ...) const {
  char buf[512];
  va_list ap;
  va_start(ap, fmt);
  std::vsnprintf(buf, sizeof buf, fmt, ap);
  va_end(ap);
  if (log_) log_(level, buf);
  else std::fprintf(stderr, "%s\n", buf);
}

void UvcStreamer::stop() {
  if (quit_.exchange(true)) return;
  {
    std::lock_guard lock(mu_);
    cv_.notify_all();
  }
  if (wake_fd_ >= 0) {
    uint64_t one = 1;
    (void)!::write(wake_fd_, &one, sizeof one);
  }
  if (events_.joinable()) events_.join();
  if (encoder_.joinable()) encoder_.join();
  {
    std::lock_guard lock(mu_);
    stream_off();
    pending_.reset();
    const UvcStats& s = stats_;
    say(0, "uvc: stopped: attaches=%llu connects=%llu disconnects=%llu streamons=%llu streamoffs=%llu frames=%llu dropped=%llu "
        "encode_errors=%llu setups=%llu stalls=%llu bad_data=%llu buffers_mapped=%llu",
        (unsigned long long)s.attaches, (unsigned long long)s.connects, (unsigned long long)s.disconnects,
        (unsigned long long)s.streamons,
        (unsigned long long)s.streamoffs, (unsigned long long)s.frames_queued, (unsigned long long)s.dropped,
        (unsigned long long)s.encode_errors, (unsigned long long)s.setups, (unsigned long long)neg_.stalls(),
        (unsigned long long)s.bad_data, (unsigned long long)buffers_.size());
  }
  if (fd_ >= 0) ::close(fd_);
  if (wake_fd_ >= 0) ::close(wake_fd_);
  fd_ = wake_fd_ = -1;
}

std::string UvcStreamer::mode_text(const StreamingControl& c) const {
  const UvcFrameDesc& fr = neg_.frame_of(c);
  return std::string(neg_.format_of(c).mjpeg ? "mjpeg " : "yuyv ") + std::to_string(fr.width) + "x" +
         std::to_string(fr.height) + " @" + std::to_string(c.dwFrameInterval ? 1e7 / c.dwFrameInterval : 0).substr(0, 5);
}

void UvcStreamer::event_loop() {
  while (!quit_) {
    bool streaming;
    int fd;
    {
      std::lock_guard lock(mu_);
      streaming = streaming_;
      fd = fd_;
    }
    if (fd < 0) {
      // Detached (the UDC was unbound): the node comes back when the gadget is bound again.
      pollfd w{wake_fd_, POLLIN, 0};
      ::poll(&w, 1, 200);
      if (!quit_ && attach()) say(0, "uvc: reattached to %s", node_.c_str());
      continue;
    }
    pollfd p[2] = {{fd, short(POLLPRI | (streaming ? POLLOUT : 0)), 0}, {wake_fd_, POLLIN, 0}};
    int n = ::poll(p, 2, 500);
    if (n < 0) {
      if (errno == EINTR) continue;
      say(2, "uvc: poll: %s", std::strerror(errno));
      return;
    }
    if (quit_) return;
    if (p[0].revents & POLLPRI) {
      v4l2_event ev{};
      while (xioctl(fd, VIDIOC_DQEVENT, &ev) == 0) handle_event(&ev);
      if (errno == ENODEV) {
        detach("the node was unregistered (UDC unbound)");
        continue;
      }
    }
    if (p[0].revents & (POLLOUT | POLLERR)) {
      std::lock_guard lock(mu_);
      if (streaming_) reap_buffers();
    }
    if (p[0].revents & (POLLERR | POLLHUP | POLLNVAL)) {
      v4l2_capability cap{};
      if (xioctl(fd, VIDIOC_QUERYCAP, &cap) < 0 && errno == ENODEV) {
        detach("the node was unregistered (UDC unbound)");
        continue;
      }
      // A vb2 queue reports POLLERR when it stops streaming under us; avoid spinning on it.
      if (!(p[0].revents & POLLPRI)) ::usleep(10000);
    }
  }
}

void UvcStreamer::handle_event(const void* raw) {
  const auto& ev = *static_cast<const v4l2_event*>(raw);
  const auto& uev = *reinterpret_cast<const uvc_event*>(ev.u.data);
  std::lock_guard lock(mu_);
  switch (ev.type) {
    case UVC_EVENT_CONNECT:
      ++stats_.connects;
      neg_.reset();
      say(0, "uvc: host connected");
      break;
    case UVC_EVENT_DISCONNECT:
      ++stats_.disconnects;
      stream_off();
      say(0, "uvc: host disconnected");
      break;
    case UVC_EVENT_SETUP: {
      ++stats_.setups;
      UsbSetup s{uev.req.bRequestType, uev.req.bRequest, le16toh(uev.req.wValue), le16toh(uev.req.wIndex),
                 le16toh(uev.req.wLength)};
      UvcReply r = neg_.setup(s);
      uvc_request_data resp{};
      if (r.stall()) {
        ++stats_.stalls;
        resp.length = -EL2HLT;
      } else {
        resp.length = r.length;
        std::memcpy(resp.data, r.data.data(), size_t(r.length));
      }
      if (xioctl(fd_, UVCIOC_SEND_RESPONSE, &resp) < 0)
        say(1, "uvc: UVCIOC_SEND_RESPONSE: %s", std::strerror(errno));
      break;
    }
    case UVC_EVENT_DATA: {
      const int len = std::clamp(uev.data.length, 0, int(sizeof uev.data.data));
      auto r = neg_.data({uev.data.data, size_t(len)});
      if (!r) {
        ++stats_.bad_data;
        say(1, "%s", r.error().message.c_str());
      } else if (*r) {
        stats_.mode = mode_text(neg_.committed());
        say(0, "uvc: host committed %s", stats_.mode.c_str());
      }
      break;
    }
    case UVC_EVENT_STREAMON:
      if (auto r = stream_on(); !r) {
        say(2, "%s", r.error().message.c_str());
        stream_off();
      }
      break;
    case UVC_EVENT_STREAMOFF:
      stream_off();
      say(0, "uvc: host stopped streaming");
      break;
    default:
      break;
  }
}

Result<void> UvcStreamer::stream_on() {
  stream_off();  // a STREAMON without a STREAMOFF before it (host reset): start clean
  const StreamingControl c = neg_.has_commit() ? neg_.committed() : neg_.probe();
  const UvcFormatDesc& fmt = neg_.format_of(c);
  const UvcFrameDesc& fr = neg_.frame_of(c);
  v4l2_format f{};
  f.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
  f.fmt.pix.width = uint32_t(fr.width);
  f.fmt.pix.height = uint32_t(fr.height);
  f.fmt.pix.pixelformat = fmt.mjpeg ? V4L2_PIX_FMT_MJPEG : V4L2_PIX_FMT_YUYV;
  f.fmt.pix.field = V4L2_FIELD_NONE;
  f.fmt.pix.sizeimage = fr.max_frame_size;
  if (xioctl(fd_, VIDIOC_S_FMT, &f) < 0) return fail(errno, std::string("uvc: VIDIOC_S_FMT: ") + std::strerror(errno));
  v4l2_requestbuffers rb{};
  rb.count = uint32_t(opt_.buffers);
  rb.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
  rb.memory = V4L2_MEMORY_MMAP;
  // f_uvc answers REQBUFS with the buffer count, not 0 (uvc_queue.c uvcg_alloc_buffers).
  if (xioctl(fd_, VIDIOC_REQBUFS, &rb) < 0) return fail(errno, std::string("uvc: VIDIOC_REQBUFS: ") + std::strerror(errno));
  for (uint32_t i = 0; i < rb.count; ++i) {
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = i;
    if (xioctl(fd_, VIDIOC_QUERYBUF, &b) < 0) return fail(errno, std::string("uvc: VIDIOC_QUERYBUF: ") + std::strerror(errno));
    void* m = ::mmap(nullptr, b.length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_, b.m.offset);
    if (m == MAP_FAILED) return fail(errno, std::string("uvc: mmap of an OUTPUT buffer: ") + std::strerror(errno));
    buffers_.push_back({m, b.length, false});
  }
  stats_.buffers_mapped = buffers_.size();
  int type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
  if (xioctl(fd_, VIDIOC_STREAMON, &type) < 0) return fail(errno, std::string("uvc: VIDIOC_STREAMON: ") + std::strerror(errno));
  streaming_ = true;
  ++stream_id_;
  target_ = {fmt.mjpeg, fr.width, fr.height, opt_.mjpeg_quality};
  ++stats_.streamons;
  stats_.streaming = true;
  stats_.mode = mode_text(c);
  say(0, "uvc: streaming %s (%zu buffers)", stats_.mode.c_str(), buffers_.size());
  return {};
}

void UvcStreamer::stream_off() {
  if (fd_ < 0 || (!streaming_ && buffers_.empty())) return;
  if (streaming_) ++stats_.streamoffs;
  int type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
  xioctl(fd_, VIDIOC_STREAMOFF, &type);
  for (Buffer& b : buffers_) ::munmap(b.mem, b.length);
  buffers_.clear();
  v4l2_requestbuffers rb{};
  rb.count = 0;
  rb.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
  rb.memory = V4L2_MEMORY_MMAP;
  xioctl(fd_, VIDIOC_REQBUFS, &rb);
  streaming_ = false;
  ++stream_id_;
  pending_.reset();
  stats_.streaming = false;
  stats_.buffers_mapped = 0;
}

void UvcStreamer::reap_buffers() {
  for (;;) {
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
    b.memory = V4L2_MEMORY_MMAP;
    if (xioctl(fd_, VIDIOC_DQBUF, &b) < 0) return;
    if (b.index < buffers_.size()) buffers_[b.index].queued = false;
  }
}

void UvcStreamer::submit(const hal::FramePtr& frame, std::span<const float> landmarks_xy) {
  if (!frame) return;
  std::lock_guard lock(mu_);
  if (!streaming_) return;
  if (pending_) ++stats_.dropped;  // the encoder has not taken the previous one
  pending_ = frame;
  pending_landmarks_.assign(landmarks_xy.begin(), landmarks_xy.end());
  cv_.notify_one();
}

void UvcStreamer::encode_loop() {
  UvcFrameEncoder enc;
  std::vector<uint8_t> out;
  std::vector<float> lm;
  while (true) {
    hal::FramePtr frame;
    UvcFrameEncoder::Target target;
    uint64_t id;
    {
      std::unique_lock lock(mu_);
      cv_.wait(lock, [&] { return quit_ || pending_ != nullptr; });
      if (quit_) return;
      frame = std::move(pending_);
      pending_.reset();
      lm.swap(pending_landmarks_);
      target = target_;
      id = stream_id_;
    }
    auto r = enc.encode(*frame, target, lm, out);
    frame.reset();  // the camera's buffer goes back before we wait on USB
    std::lock_guard lock(mu_);
    if (!r) {
      ++stats_.encode_errors;
      say(1, "%s", r.error().message.c_str());
      continue;
    }
    if (id != stream_id_ || !streaming_) continue;  // the stream ended or changed meanwhile
    reap_buffers();
    Buffer* free = nullptr;
    uint32_t index = 0;
    for (uint32_t i = 0; i < buffers_.size(); ++i) {
      if (!buffers_[i].queued) {
        free = &buffers_[i];
        index = i;
        break;
      }
    }
    if (!free) {
      ++stats_.dropped;  // every buffer is still on its way to the host
      continue;
    }
    if (out.size() > free->length) {
      ++stats_.encode_errors;
      say(1, "uvc: a %zu-byte frame exceeds the %zu-byte buffer", out.size(), free->length);
      continue;
    }
    std::memcpy(free->mem, out.data(), out.size());
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = index;
    b.bytesused = uint32_t(out.size());
    b.field = V4L2_FIELD_NONE;
    if (xioctl(fd_, VIDIOC_QBUF, &b) < 0) {
      ++stats_.encode_errors;
      say(1, "uvc: VIDIOC_QBUF: %s", std::strerror(errno));
      continue;
    }
    free->queued = true;
    ++stats_.frames_queued;
  }
}

UvcStats UvcStreamer::stats() const {
  std::lock_guard lock(mu_);
  UvcStats s = stats_;
  s.stalls = neg_.stalls();
  return s;
}

}  // namespace facet::output::usb
