// The V4L2 backend's state machine against a fake driver (FakeV4l2 below): format negotiation,
// the buffer cycle (QBUF on frame release), timeouts, unplug, frames outliving stop() and the
// camera, MJPEG decoding and corrupt frames (EBADMSG), sequence widening, and node listing.
// The fake behaves like vb2 where it matters: buffers move between "queued" (driver), "done"
// (filled, waiting for DQBUF) and "dequeued" (ours); REQBUFS(0) with buffers mapped is EBUSY.

#include <fcntl.h>
#include <gtest/gtest.h>
#include <linux/videodev2.h>
#include <sys/mman.h>

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <mutex>
#include <thread>
#include <vector>

#include "facet/hal/clock.h"
#include "facet/hal/uri.h"
#include "jpeg_fixtures.h"
#include "v4l2_io.h"

namespace facet::hal {
namespace {

using std::chrono::milliseconds;

constexpr int kFd = 42;
constexpr char kDev[] = "/dev/video7";

class FakeV4l2 final : public V4l2Io {
 public:
  // What the fake driver offers.
  std::vector<uint32_t> formats = {V4L2_PIX_FMT_YUYV, V4L2_PIX_FMT_MJPEG};
  uint32_t caps = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_STREAMING;
  uint32_t width_align = 16;  // S_FMT rounds the width up to this
  uint32_t max_width = 1280, max_height = 720;
  uint32_t row_pad = 0;  // extra bytes per row (bytesperline > packed width)
  unsigned max_buffers = 4;
  bool can_set_fps = true;
  int dqbuf_errno = 0;  // when set, DQBUF fails with it

  // Observed state (read by the tests; guarded by mu).
  std::mutex mu;
  bool open_ = false;
  int closes = 0;
  int qbufs = 0;
  int streamoffs = 0;
  int reqbufs_zero = 0;
  int mapped = 0;
  int last_poll_timeout = -2;
  bool streaming = false;
  bool waiting_for_buffers = false;  // vb2: STREAMON done, no QBUF since (poll says POLLERR)
  bool unplugged = false;
  v4l2_format fmt{};
  v4l2_fract timeperframe{1, 30};
  struct Buf {
    std::vector<uint8_t> mem;
    bool queued = false;  // with the driver
    bool mapped = false;
  };
  std::vector<Buf> bufs;
  std::deque<uint32_t> queue;  // queued, in order
  std::deque<v4l2_buffer> done;

  size_t queued_count() {
    std::lock_guard l(mu);
    return queue.size();
  }

  // The "sensor": fills the oldest queued buffer. False when the driver has none queued.
  bool produce(const std::vector<uint8_t>& data, uint32_t sequence, int64_t stamp_ns,
               uint32_t flags = V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC) {
    std::lock_guard l(mu);
    if (!streaming || queue.empty()) return false;
    uint32_t i = queue.front();
    queue.pop_front();
    Buf& b = bufs[i];
    b.queued = false;
    size_t n = std::min(data.size(), b.mem.size());
    std::memcpy(b.mem.data(), data.data(), n);
    v4l2_buffer vb{};
    vb.index = i;
    vb.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    vb.memory = V4L2_MEMORY_MMAP;
    vb.bytesused = uint32_t(n);
    vb.sequence = sequence;
    vb.flags = flags;
    vb.timestamp.tv_sec = stamp_ns / 1000000000;
    vb.timestamp.tv_usec = (stamp_ns % 1000000000) / 1000;
    done.push_back(vb);
    return true;
  }

  void unplug() {
    std::lock_guard l(mu);
    unplugged = true;
  }

  int open(const char* path, int flags) override {
    std::lock_guard l(mu);
    if (std::strcmp(path, "/dev/video3") == 0) return errno = EACCES, -1;
    if (std::strcmp(path, kDev) != 0) return errno = ENOENT, -1;
    if (!(flags & O_NONBLOCK)) return errno = EINVAL, -1;  // the backend must not block in DQBUF
    open_ = true;
    return kFd;
  }
  int close(int fd) override {
    std::lock_guard l(mu);
    EXPECT_EQ(fd, kFd);
    open_ = false;
    ++closes;
    return 0;
  }
  void* mmap(size_t length, int, int flags, int fd, off_t offset) override {
    std::lock_guard l(mu);
    EXPECT_EQ(fd, kFd);
    EXPECT_TRUE(flags & MAP_SHARED);
    size_t i = size_t(offset) / 0x100000;
    if (i >= bufs.size() || length != bufs[i].mem.size()) return errno = EINVAL, MAP_FAILED;
    bufs[i].mapped = true;
    ++mapped;
    return bufs[i].mem.data();
  }
  int munmap(void* addr, size_t) override {
    std::lock_guard l(mu);
    for (auto& b : bufs) {
      if (b.mem.data() == addr && b.mapped) {
        b.mapped = false;
        --mapped;
        return 0;
      }
    }
    ADD_FAILURE() << "munmap of an address that is not mapped";
    return errno = EINVAL, -1;
  }
  int poll(pollfd* fds, nfds_t n, int timeout_ms) override {
    std::lock_guard l(mu);
    EXPECT_EQ(n, 1u);
    last_poll_timeout = timeout_ms;
    fds[0].revents = 0;
    if (unplugged) fds[0].revents = POLLERR | POLLHUP;
    else if (!streaming || waiting_for_buffers) fds[0].revents = POLLERR;
    else if (!done.empty()) fds[0].revents = POLLIN;
    return fds[0].revents ? 1 : 0;  // a fake: nothing will arrive while we "wait"
  }

  int ioctl(int fd, unsigned long req, void* arg) override {
    std::lock_guard l(mu);
    EXPECT_EQ(fd, kFd);
    if (unplugged) return errno = ENODEV, -1;
    switch (req) {
      case VIDIOC_QUERYCAP: {
        auto* c = static_cast<v4l2_capability*>(arg);
        std::memset(c, 0, sizeof *c);
        std::strcpy(reinterpret_cast<char*>(c->driver), "fake");
        std::strcpy(reinterpret_cast<char*>(c->card), "Fake Cam");
        std::strcpy(reinterpret_cast<char*>(c->bus_info), "platform:fake");
        c->capabilities = caps | V4L2_CAP_DEVICE_CAPS;
        c->device_caps = caps;
        return 0;
      }
      case VIDIOC_ENUM_FMT: {
        auto* d = static_cast<v4l2_fmtdesc*>(arg);
        if (d->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || d->index >= formats.size()) return errno = EINVAL, -1;
        d->pixelformat = formats[d->index];
        return 0;
      }
      case VIDIOC_S_FMT: {
        if (!bufs.empty()) return errno = EBUSY, -1;
        auto* f = static_cast<v4l2_format*>(arg);
        auto& p = f->fmt.pix;
        if (std::find(formats.begin(), formats.end(), p.pixelformat) == formats.end()) p.pixelformat = formats[0];
        p.width = std::min(max_width, (p.width + width_align - 1) / width_align * width_align);
        p.height = std::min(max_height, p.height);
        p.field = V4L2_FIELD_NONE;
        if (p.pixelformat == V4L2_PIX_FMT_MJPEG) {
          p.bytesperline = 0;
          p.sizeimage = p.width * p.height * 2 + 4096;  // room for a poorly compressed frame
        } else {
          p.bytesperline = (p.pixelformat == V4L2_PIX_FMT_YUYV ? 2 * p.width : p.width) + row_pad;
          p.sizeimage = p.bytesperline * p.height;
          if (p.pixelformat == V4L2_PIX_FMT_NV12) p.sizeimage = p.sizeimage * 3 / 2;
        }
        fmt = *f;
        return 0;
      }
      case VIDIOC_G_PARM:
      case VIDIOC_S_PARM: {
        auto* s = static_cast<v4l2_streamparm*>(arg);
        if (req == VIDIOC_S_PARM) {
          if (!can_set_fps) return errno = ENOTTY, -1;
          timeperframe = s->parm.capture.timeperframe;
        }
        std::memset(&s->parm, 0, sizeof s->parm);
        s->parm.capture.capability = can_set_fps ? V4L2_CAP_TIMEPERFRAME : 0;
        s->parm.capture.timeperframe = timeperframe;
        return 0;
      }
      case VIDIOC_REQBUFS: {
        auto* r = static_cast<v4l2_requestbuffers*>(arg);
        EXPECT_EQ(r->memory, uint32_t(V4L2_MEMORY_MMAP));
        if (streaming) return errno = EBUSY, -1;
        if (r->count == 0) {
          for (auto& b : bufs) {
            if (b.mapped) return errno = EBUSY, -1;
          }
          bufs.clear();
          ++reqbufs_zero;
          return 0;
        }
        r->count = std::min(r->count, max_buffers);
        bufs.assign(r->count, Buf{});
        for (auto& b : bufs) b.mem.assign(fmt.fmt.pix.sizeimage, 0);
        return 0;
      }
      case VIDIOC_QUERYBUF: {
        auto* b = static_cast<v4l2_buffer*>(arg);
        if (b->index >= bufs.size()) return errno = EINVAL, -1;
        b->length = uint32_t(bufs[b->index].mem.size());
        b->m.offset = b->index * 0x100000;
        return 0;
      }
      case VIDIOC_QBUF: {
        auto* b = static_cast<v4l2_buffer*>(arg);
        if (b->index >= bufs.size() || bufs[b->index].queued) return errno = EINVAL, -1;
        for (auto& d : done) {
          if (d.index == b->index) return errno = EINVAL, -1;  // still waiting for DQBUF
        }
        bufs[b->index].queued = true;
        waiting_for_buffers = false;
        queue.push_back(b->index);
        ++qbufs;
        return 0;
      }
      case VIDIOC_DQBUF: {
        if (!streaming) return errno = EINVAL, -1;
        if (dqbuf_errno != 0) return errno = dqbuf_errno, -1;
        if (done.empty()) return errno = EAGAIN, -1;
        *static_cast<v4l2_buffer*>(arg) = done.front();
        done.pop_front();
        return 0;
      }
      case VIDIOC_STREAMON:
        streaming = true;
        waiting_for_buffers = queue.empty();
        return 0;
      case VIDIOC_STREAMOFF:
        streaming = false;
        ++streamoffs;
        for (auto& b : bufs) b.queued = false;  // every buffer back to the application
        queue.clear();
        done.clear();
        return 0;
      default:
        return errno = ENOTTY, -1;
    }
  }
};

Result<std::unique_ptr<Camera>> open_fake(const std::shared_ptr<FakeV4l2>& fake, const std::string& query = "") {
  auto uri = parse_uri(std::string("v4l2:") + kDev + query);
  EXPECT_TRUE(uri);
  return open_v4l2_camera(*uri, fake);
}

// A YUYV image whose luma at (x, y) is (x + 3y + k) & 255 and chroma 0x80, rows `stride` apart.
std::vector<uint8_t> yuyv_image(int w, int h, int stride, int k) {
  std::vector<uint8_t> v(size_t(stride) * size_t(h), 0xEE);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      v[size_t(y) * size_t(stride) + size_t(2 * x)] = uint8_t((x + 3 * y + k) & 255);
      v[size_t(y) * size_t(stride) + size_t(2 * x) + 1] = 0x80;
    }
  }
  return v;
}

TEST(V4l2, NegotiationReportsWhatTheDriverChose) {
  auto fake = std::make_shared<FakeV4l2>();
  auto cam = open_fake(fake, "?width=641&height=480&fps=15");
  ASSERT_TRUE(cam) << cam.error().to_string();
  const auto& info = (*cam)->info();
  EXPECT_EQ(info.width, 656);  // the fake aligns widths to 16
  EXPECT_EQ(info.height, 480);
  EXPECT_EQ(info.format, PixelFormat::kYuyv);  // preferred over MJPEG: no decode needed
  EXPECT_DOUBLE_EQ(info.fps, 15.0);
  EXPECT_EQ(fake->timeperframe.denominator, 15000u);
  EXPECT_EQ(fake->timeperframe.numerator, 1000u);
  EXPECT_NE(info.description.find("asked 641x480"), std::string::npos) << info.description;
  EXPECT_NE(info.description.find("Fake Cam"), std::string::npos) << info.description;
  EXPECT_EQ(fake->bufs.size(), 4u);
  EXPECT_EQ(fake->mapped, 4);
}

TEST(V4l2, FormatOptionAndRefusals) {
  {
    auto fake = std::make_shared<FakeV4l2>();
    auto cam = open_fake(fake, "?format=mjpeg&width=320&height=240");
    ASSERT_TRUE(cam) << cam.error().to_string();
    EXPECT_EQ((*cam)->info().format, PixelFormat::kMjpeg);
    EXPECT_EQ(fake->fmt.fmt.pix.pixelformat, uint32_t(V4L2_PIX_FMT_MJPEG));
  }
  {
    auto fake = std::make_shared<FakeV4l2>();
    auto cam = open_fake(fake, "?format=nv12");
    ASSERT_FALSE(cam);
    EXPECT_EQ(cam.error().code, ENOTSUP);
    EXPECT_NE(cam.error().message.find("driver has: YUYV,MJPG"), std::string::npos) << cam.error().message;
    EXPECT_FALSE(fake->open_) << "the fd must be closed on a failed open";
  }
  {
    auto fake = std::make_shared<FakeV4l2>();
    auto cam = open_fake(fake, "?format=rgb");
    ASSERT_FALSE(cam);
    EXPECT_EQ(cam.error().code, EINVAL);
  }
  {
    auto fake = std::make_shared<FakeV4l2>();
    auto cam = open_fake(fake, "?colour=1");
    ASSERT_FALSE(cam);
    EXPECT_NE(cam.error().message.find("colour"), std::string::npos) << cam.error().message;
  }
  {
    auto fake = std::make_shared<FakeV4l2>();
    fake->caps = V4L2_CAP_VIDEO_OUTPUT | V4L2_CAP_STREAMING;
    auto cam = open_fake(fake);
    ASSERT_FALSE(cam);
    EXPECT_EQ(cam.error().code, ENOTSUP);
    EXPECT_NE(cam.error().message.find("not a single-planar video capture node"), std::string::npos);
    EXPECT_EQ(fake->closes, 1);
  }
  {
    auto fake = std::make_shared<FakeV4l2>();
    fake->can_set_fps = false;
    auto cam = open_fake(fake, "?fps=60");
    ASSERT_FALSE(cam);
    EXPECT_NE(cam.error().message.find("frame rate"), std::string::npos) << cam.error().message;
  }
  {
    auto fake = std::make_shared<FakeV4l2>();
    auto uri = parse_uri("v4l2:/dev/video99");
    auto cam = open_v4l2_camera(*uri, fake);
    ASSERT_FALSE(cam);
    EXPECT_EQ(cam.error().code, ENOENT);
    EXPECT_NE(cam.error().message.find("/dev/video99"), std::string::npos) << cam.error().message;
  }
  {
    auto fake = std::make_shared<FakeV4l2>();
    fake->max_buffers = 1;
    auto cam = open_fake(fake);
    ASSERT_FALSE(cam);
    EXPECT_EQ(cam.error().code, ENOMEM);
    EXPECT_EQ(fake->mapped, 0);
  }
}

TEST(V4l2, YuyvBufferCycleAndRequeueOnRelease) {
  auto fake = std::make_shared<FakeV4l2>();
  fake->row_pad = 8;
  auto cam = open_fake(fake, "?width=32&height=4");
  ASSERT_TRUE(cam) << cam.error().to_string();
  const int stride = int(fake->fmt.fmt.pix.bytesperline);
  ASSERT_EQ(stride, 72);
  ASSERT_TRUE((*cam)->start());
  EXPECT_TRUE(fake->streaming);
  EXPECT_EQ(fake->queued_count(), 4u);

  ASSERT_TRUE(fake->produce(yuyv_image(32, 4, stride, 5), 0, 1234567890123));
  auto f = (*cam)->next(milliseconds(100));
  ASSERT_TRUE(f) << f.error().to_string();
  const Frame& fr = **f;
  EXPECT_EQ(fr.luma.width, 32);
  EXPECT_EQ(fr.luma.height, 4);
  EXPECT_EQ(fr.luma.at(0, 0), 5);
  EXPECT_EQ(fr.luma.at(31, 0), 36);
  EXPECT_EQ(fr.luma.at(2, 3), 16);
  EXPECT_EQ(fr.native_format, PixelFormat::kYuyv);
  EXPECT_EQ(fr.native.size(), size_t(stride) * 4);
  EXPECT_EQ(fr.native[1], 0x80);
  EXPECT_EQ(fr.sequence, 0u);
  EXPECT_EQ(fr.capture_ns, 1234567890123 / 1000 * 1000);  // microsecond timestamps
  EXPECT_EQ(fake->queued_count(), 3u) << "the frame holds its buffer";

  int qbufs = fake->qbufs;
  f = fail(EINVAL, "dropped");  // last reference gone
  EXPECT_EQ(fake->queued_count(), 4u) << "releasing the frame re-queues its buffer";
  EXPECT_EQ(fake->qbufs, qbufs + 1);

  // Cycle far more frames than buffers, holding two at a time.
  std::deque<FramePtr> held;
  for (uint32_t i = 1; i < 40; ++i) {
    ASSERT_TRUE(fake->produce(yuyv_image(32, 4, stride, int(i)), i, 1000000000 + int64_t(i) * 33000000)) << i;
    auto g = (*cam)->next(milliseconds(100));
    ASSERT_TRUE(g) << g.error().to_string();
    EXPECT_EQ((*g)->sequence, i);
    EXPECT_EQ((*g)->luma.at(1, 1), uint8_t(4 + i));
    held.push_back(*g);
    if (held.size() > 2) held.pop_front();
  }
  EXPECT_EQ(fake->queued_count(), 2u);
  held.clear();
  EXPECT_EQ(fake->queued_count(), 4u);
  (*cam)->stop();
  EXPECT_EQ(fake->streamoffs, 1);
  cam->reset();
  EXPECT_EQ(fake->mapped, 0);
  EXPECT_EQ(fake->reqbufs_zero, 1);
  EXPECT_EQ(fake->closes, 1);
}

TEST(V4l2, GreyIsZeroCopyAndTimestampFallback) {
  auto fake = std::make_shared<FakeV4l2>();
  fake->formats = {V4L2_PIX_FMT_MJPEG, V4L2_PIX_FMT_GREY};
  fake->row_pad = 16;
  auto cam = open_fake(fake, "?width=16&height=2");
  ASSERT_TRUE(cam) << cam.error().to_string();
  EXPECT_EQ((*cam)->info().format, PixelFormat::kGrey);
  ASSERT_TRUE((*cam)->start());
  std::vector<uint8_t> img(32 * 2);
  for (size_t i = 0; i < img.size(); ++i) img[i] = uint8_t(i);
  // No monotonic flag: the backend must stamp the frame itself.
  ASSERT_TRUE(fake->produce(img, 9, 5, V4L2_BUF_FLAG_TIMESTAMP_COPY));
  int64_t before = monotonic_ns();
  auto f = (*cam)->next(milliseconds(100));
  int64_t after = monotonic_ns();
  ASSERT_TRUE(f) << f.error().to_string();
  EXPECT_GE((*f)->capture_ns, before);
  EXPECT_LE((*f)->capture_ns, after);
  const uint8_t* buffer0 = fake->bufs[0].mem.data();
  EXPECT_EQ((*f)->luma.data, buffer0) << "grey luma must be read in place";
  EXPECT_EQ((*f)->luma.stride, 32);
  EXPECT_EQ((*f)->luma.at(3, 1), 35);
}

TEST(V4l2, TimeoutUsesCallersBudget) {
  auto fake = std::make_shared<FakeV4l2>();
  auto cam = open_fake(fake, "?width=32&height=4");
  ASSERT_TRUE(cam);
  auto early = (*cam)->next(milliseconds(10));
  ASSERT_FALSE(early);
  EXPECT_EQ(early.error().code, EINVAL) << "next() before start()";
  ASSERT_TRUE((*cam)->start());
  auto f = (*cam)->next(milliseconds(37));
  ASSERT_FALSE(f);
  EXPECT_EQ(f.error().code, ETIMEDOUT);
  EXPECT_GT(fake->last_poll_timeout, 0);
  EXPECT_LE(fake->last_poll_timeout, 37);
  EXPECT_EQ(f.error().message.find("held by frames"), std::string::npos);
}

// A started 32x4 YUYV camera on a fresh fake driver.
class V4l2Started : public ::testing::Test {
 protected:
  void SetUp() override {
    auto c = open_fake(fake, "?width=32&height=4");
    ASSERT_TRUE(c) << c.error().to_string();
    cam = std::move(*c);
    ASSERT_TRUE(cam->start());
    stride = int(fake->fmt.fmt.pix.bytesperline);
  }
  // Takes every buffer out of the driver's hands (one frame each).
  std::vector<FramePtr> hold_all() {
    std::vector<FramePtr> held;
    for (uint32_t i = 0; i < fake->bufs.size(); ++i) {
      EXPECT_TRUE(fake->produce(yuyv_image(32, 4, stride, 0), i, 1000));
      auto g = cam->next(milliseconds(10));
      EXPECT_TRUE(g);
      if (g) held.push_back(*g);
    }
    return held;
  }
  std::shared_ptr<FakeV4l2> fake = std::make_shared<FakeV4l2>();
  std::unique_ptr<Camera> cam;
  int stride = 0;
};

// Every buffer held by the caller: the timeout says why nothing can come.
TEST_F(V4l2Started, TimeoutSaysWhenAllBuffersAreHeld) {
  auto held = hold_all();
  ASSERT_EQ(held.size(), 4u);
  EXPECT_FALSE(fake->produce(yuyv_image(32, 4, stride, 0), 4, 1000));
  auto t = cam->next(milliseconds(5));
  ASSERT_FALSE(t);
  EXPECT_EQ(t.error().code, ETIMEDOUT);
  EXPECT_NE(t.error().message.find("all 4 buffers are held by frames"), std::string::npos) << t.error().message;
}

TEST_F(V4l2Started, UnplugGivesEnodevAndFramesSurvive) {
  ASSERT_TRUE(fake->produce(yuyv_image(32, 4, stride, 7), 0, 1000));
  auto held = cam->next(milliseconds(10));
  ASSERT_TRUE(held);
  fake->unplug();
  auto f = cam->next(milliseconds(10));
  ASSERT_FALSE(f);
  EXPECT_EQ(f.error().code, ENODEV);
  EXPECT_NE(f.error().message.find(kDev), std::string::npos) << f.error().message;
  auto again = cam->next(milliseconds(10));
  ASSERT_FALSE(again);
  EXPECT_EQ(again.error().code, ENODEV);
  EXPECT_EQ((*held)->luma.at(0, 0), 7) << "a held frame stays readable after unplug";
  int qbufs = fake->qbufs;
  held = fail(EINVAL, "dropped");  // release after unplug: no QBUF attempted on a dead device
  EXPECT_EQ(fake->qbufs, qbufs);
  cam->stop();
  EXPECT_FALSE(cam->start());
  cam.reset();
  EXPECT_EQ(fake->closes, 1);
  EXPECT_EQ(fake->mapped, 0);
}

// Restarting while the caller holds every buffer: vb2 polls POLLERR until the first QBUF. That
// is a timeout, not an unplug, and capture resumes once a frame is released.
TEST_F(V4l2Started, RestartWithAllBuffersHeldIsNotAnUnplug) {
  auto held = hold_all();
  ASSERT_EQ(held.size(), 4u);
  cam->stop();
  ASSERT_TRUE(cam->start());
  EXPECT_TRUE(fake->waiting_for_buffers);
  auto t = cam->next(milliseconds(5));
  ASSERT_FALSE(t);
  EXPECT_EQ(t.error().code, ETIMEDOUT) << t.error().to_string();
  EXPECT_NE(t.error().message.find("all 4 buffers are held"), std::string::npos) << t.error().message;
  held.pop_back();  // QBUF: the driver has a buffer again
  EXPECT_FALSE(fake->waiting_for_buffers);
  ASSERT_TRUE(fake->produce(yuyv_image(32, 4, stride, 9), 4, 2000));
  auto f = cam->next(milliseconds(10));
  ASSERT_TRUE(f) << f.error().to_string();
  EXPECT_EQ((*f)->luma.at(0, 0), 9);
}

TEST_F(V4l2Started, DqbufEpipeIsEnodev) {
  fake->dqbuf_errno = EPIPE;  // what some drivers return when the stream broke (unplug mid-frame)
  ASSERT_TRUE(fake->produce(yuyv_image(32, 4, stride, 0), 0, 1000));
  auto f = cam->next(milliseconds(10));
  ASSERT_FALSE(f);
  EXPECT_EQ(f.error().code, ENODEV);
  EXPECT_NE(f.error().message.find("EPIPE"), std::string::npos) << f.error().message;
}

TEST_F(V4l2Started, FramesOutliveStopAndCamera) {
  ASSERT_TRUE(fake->produce(yuyv_image(32, 4, stride, 1), 0, 1000));
  ASSERT_TRUE(fake->produce(yuyv_image(32, 4, stride, 2), 1, 2000));
  auto a = cam->next(milliseconds(10));
  ASSERT_TRUE(a);
  cam->stop();
  EXPECT_FALSE(fake->streaming);
  int qbufs = fake->qbufs;
  // Restart while `a` is held: the other three buffers go back, `a`'s waits for its release.
  ASSERT_TRUE(cam->start());
  EXPECT_EQ(fake->qbufs, qbufs + 3);
  EXPECT_EQ(fake->queued_count(), 3u);
  a = fail(EINVAL, "dropped");
  EXPECT_EQ(fake->queued_count(), 4u);

  ASSERT_TRUE(fake->produce(yuyv_image(32, 4, stride, 3), 2, 3000));
  auto b = cam->next(milliseconds(10));
  ASSERT_TRUE(b);
  cam.reset();  // the camera goes; the frame stays valid and keeps the device open
  EXPECT_EQ(fake->closes, 0);
  EXPECT_EQ(fake->mapped, 4);
  EXPECT_EQ((*b)->luma.at(0, 0), 3);
  qbufs = fake->qbufs;
  b = fail(EINVAL, "dropped");
  EXPECT_EQ(fake->qbufs, qbufs) << "not streaming: nothing re-queued";
  EXPECT_EQ(fake->mapped, 0);
  EXPECT_EQ(fake->reqbufs_zero, 1);
  EXPECT_EQ(fake->closes, 1);
}

TEST(V4l2, MjpegDecodedCorruptAndErrorFramesAreBadData) {
  auto fake = std::make_shared<FakeV4l2>();
  fake->formats = {V4L2_PIX_FMT_MJPEG};
  fake->width_align = 8;
  auto cam = open_fake(fake, "?width=16&height=8");
  ASSERT_TRUE(cam) << cam.error().to_string();
  ASSERT_EQ((*cam)->info().format, PixelFormat::kMjpeg);
  ASSERT_TRUE((*cam)->start());
  const std::vector<uint8_t> good(test_jpeg::kGreyJpeg, test_jpeg::kGreyJpeg + sizeof test_jpeg::kGreyJpeg);
  const std::vector<uint8_t> truncated(good.begin(), good.begin() + long(good.size() / 2 + 40));
  ASSERT_TRUE(fake->produce(truncated, 0, 1000));
  ASSERT_TRUE(fake->produce(good, 1, 2000, V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC | V4L2_BUF_FLAG_ERROR));
  ASSERT_TRUE(fake->produce(good, 2, 3000));
  // The corrupt and the error-flagged frame are bad data (EBADMSG naming the frame), then frame 2.
  for (const char* what : {"frame 0", "frame 1: buffer"}) {
    auto bad = (*cam)->next(milliseconds(100));
    ASSERT_FALSE(bad);
    EXPECT_EQ(bad.error().code, EBADMSG) << bad.error().to_string();
    EXPECT_NE(bad.error().message.find(what), std::string::npos) << bad.error().message;
  }
  auto f = (*cam)->next(milliseconds(100));
  ASSERT_TRUE(f) << f.error().to_string();
  EXPECT_EQ((*f)->sequence, 2u);
  EXPECT_EQ((*f)->luma.at(0, 0), 40);
  EXPECT_EQ((*f)->luma.at(15, 7), 200);
  EXPECT_EQ((*f)->native.size(), good.size());
  EXPECT_EQ((*f)->native[0], 0xFF);
  EXPECT_EQ(fake->queued_count(), 3u) << "skipped frames' buffers went back to the driver";
  // A corrupt frame and then nothing: the timeout names what was skipped.
  ASSERT_TRUE(fake->produce(std::vector<uint8_t>(100, 0), 3, 4000));
  EXPECT_EQ((*cam)->next(milliseconds(5)).error().code, EBADMSG);
  auto t = (*cam)->next(milliseconds(5));
  ASSERT_FALSE(t);
  EXPECT_EQ(t.error().code, ETIMEDOUT);
  EXPECT_NE(t.error().message.find("bad frames skipped"), std::string::npos) << t.error().message;
}

TEST_F(V4l2Started, SequenceWrapIsWidened) {
  std::vector<uint64_t> seqs;
  for (uint32_t s : {0xFFFFFFFEu, 0xFFFFFFFFu, 0u, 1u}) {
    ASSERT_TRUE(fake->produce(yuyv_image(32, 4, stride, 0), s, 1000));
    auto f = cam->next(milliseconds(10));
    ASSERT_TRUE(f);
    seqs.push_back((*f)->sequence);
  }
  EXPECT_EQ(seqs, (std::vector<uint64_t>{0xFFFFFFFEull, 0xFFFFFFFFull, 0x100000000ull, 0x100000001ull}));
}

// Frames released on another thread while the capture thread dequeues (the facetd pattern).
TEST_F(V4l2Started, ReleaseFromAnotherThread) {
  const auto img = yuyv_image(32, 4, stride, 0);
  std::mutex mu;
  std::condition_variable cv;
  std::deque<FramePtr> q;
  bool done = false;
  std::atomic<int> consumed = 0;
  std::thread consumer([&] {
    for (;;) {
      std::unique_lock l(mu);
      cv.wait(l, [&] { return !q.empty() || done; });
      if (q.empty()) return;
      FramePtr f = std::move(q.front());
      q.pop_front();
      l.unlock();
      EXPECT_EQ(f->luma.at(0, 0), 0);
      f.reset();  // the QBUF happens here, on this thread
      ++consumed;
    }
  });
  uint32_t seq = 0;
  int delivered = 0;
  for (int spins = 0; delivered < 500 && spins < 1000000; ++spins) {
    if (fake->produce(img, seq, 1000 + seq)) ++seq;
    auto f = cam->next(milliseconds(1));
    if (!f) {
      ASSERT_EQ(f.error().code, ETIMEDOUT) << f.error().to_string();
      std::this_thread::yield();
      continue;
    }
    ASSERT_EQ((*f)->sequence, uint64_t(delivered));
    ++delivered;
    std::lock_guard l(mu);
    q.push_back(std::move(*f));
    cv.notify_one();
  }
  {
    std::lock_guard l(mu);
    done = true;
    cv.notify_one();
  }
  consumer.join();
  EXPECT_EQ(delivered, 500);
  EXPECT_EQ(consumed.load(), 500);
  EXPECT_EQ(fake->queued_count() + fake->done.size(), 4u);
}

TEST(V4l2, ListsOnlyCaptureNodes) {
  FakeV4l2 capture;
  auto l = list_v4l2_nodes(capture, {kDev, "/dev/video99", "/dev/video3"});
  ASSERT_EQ(l.size(), 2u);
  EXPECT_EQ(l[1].uri, "v4l2:/dev/video3");
  EXPECT_NE(l[1].description.find("EACCES"), std::string::npos) << l[1].description;
  EXPECT_EQ(l[0].uri, std::string("v4l2:") + kDev);
  EXPECT_NE(l[0].description.find("Fake Cam"), std::string::npos) << l[0].description;
  EXPECT_NE(l[0].description.find("yuyv,mjpeg"), std::string::npos) << l[0].description;
  EXPECT_EQ(capture.closes, 1);
  FakeV4l2 output;
  output.caps = V4L2_CAP_VIDEO_OUTPUT | V4L2_CAP_STREAMING;
  EXPECT_TRUE(list_v4l2_nodes(output, {kDev}).empty());
  EXPECT_EQ(output.closes, 1);
}

}  // namespace
}  // namespace facet::hal
