// facet-v4l2-feed: plays a facet camera source (normally replay: of the sample clip) into a V4L2
// *output* node, so that a V4L2 capture device shows a face: the emulated board's v4l2loopback
// check feeds /dev/videoN with it and facetd captures the other end through hal's v4l2 backend.
//   facet-v4l2-feed [--fps F] [--frames N] SOURCE-URI /dev/videoN
// Each frame's luma becomes YUYV (Y = luma, U = V = 128: grey, which is all the tracker reads),
// written with write() in the source's size (its width rounded down to even) at F frames per
// second (default 10; the source is read as fast as needed). Runs until N frames are written
// (0 = until SIGTERM/SIGINT or the end of a non-looping source). Prints one line when the format
// is set and `frames=N` at the end. Exit status 0, 1 on a device or source error, 2 on usage.
// With a path ending in .y4m instead of a node, the luma planes go into that file as a mono
// YUV4MPEG2 stream at the source's rate, as fast as they decode (run-tests.sh makes the guests'
// clip.y4m so: a .y4m replays without hal's video module, facet/hal/module.h).
#include <fcntl.h>
#include <linux/videodev2.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "facet/hal/args.h"
#include "facet/hal/camera.h"

namespace {

volatile std::sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

int usage(FILE* to, int rc) {
  std::fprintf(to,
               "usage: facet-v4l2-feed [--fps F] [--frames N] SOURCE-URI /dev/videoN\n"
               "Writes the frames of a facet camera source (e.g. replay:clip.mp4?loop=1) as grey YUYV\n"
               "to a V4L2 output node (v4l2loopback), F frames per second (default 10, 0.1..120),\n"
               "N frames (default 0 = until SIGTERM or the source ends).\n"
               "       facet-v4l2-feed [--frames N] SOURCE-URI OUT.y4m\n"
               "Writes the frames' luma to OUT.y4m (mono YUV4MPEG2 at the source's rate), unpaced.\n");
  return rc;
}

// The y4m mode: the source's luma planes into `path`, `frames` of them (0 = to the source's end).
int write_y4m(facet::hal::Camera& cam, const std::string& source, const std::string& path, long frames) {
  const int w = cam.info().width, h = cam.info().height;
  FILE* out = std::fopen(path.c_str(), "wb");
  if (out == nullptr) {
    std::fprintf(stderr, "facet-v4l2-feed: %s: %s\n", path.c_str(), std::strerror(errno));
    return 1;
  }
  std::fprintf(out, "YUV4MPEG2 W%d H%d F%ld:1000 Ip A1:1 Cmono\n", w, h, std::lround(cam.info().fps * 1000));
  long written = 0;
  int rc = 0;
  while (!g_stop && (frames == 0 || written < frames)) {
    auto fr = cam.next(std::chrono::milliseconds(2000));
    if (!fr) {
      if (fr.error().code == ENODATA) break;
      std::fprintf(stderr, "facet-v4l2-feed: %s: %s\n", source.c_str(), fr.error().message.c_str());
      rc = 1;
      break;
    }
    const facet::hal::LumaView& y = (*fr)->luma;
    if (y.width != w || y.height != h) {
      std::fprintf(stderr, "facet-v4l2-feed: %s: frame %ld is %dx%d, not %dx%d\n", source.c_str(), written, y.width,
                   y.height, w, h);
      rc = 1;
      break;
    }
    std::fputs("FRAME\n", out);
    for (int r = 0; r < h; ++r) std::fwrite(y.data + size_t(r) * size_t(y.stride), 1, size_t(w), out);
    ++written;
  }
  const bool failed_write = std::ferror(out) != 0;
  if (std::fclose(out) != 0 || failed_write) {
    std::fprintf(stderr, "facet-v4l2-feed: %s: write: %s\n", path.c_str(), std::strerror(errno));
    rc = 1;
  }
  std::printf("frames=%ld\n", written);
  return rc;
}

}  // namespace

int main(int argc, char** argv) {
  double fps = 10;
  long frames = 0;
  std::string source, node;
  try {
    const facet::hal::Args args(argc, argv, {"help", "h"}, {"fps", "frames"});
    if (args.has("help") || args.has("h")) return usage(stdout, 0);
    fps = args.number("fps", 10, 0.1, 120);
    frames = long(args.number("frames", 0, 0, 1e9));
    if (args.positional.size() != 2) return usage(stderr, 2);
    source = args.positional[0];
    node = args.positional[1];
  } catch (const std::exception& e) {
    std::fprintf(stderr, "facet-v4l2-feed: %s\n", e.what());
    return 2;
  }
  std::signal(SIGTERM, on_signal);
  std::signal(SIGINT, on_signal);

  auto cam = facet::hal::open_camera(source);
  if (!cam) {
    std::fprintf(stderr, "facet-v4l2-feed: %s: %s\n", source.c_str(), cam.error().message.c_str());
    return 1;
  }
  if (auto s = (*cam)->start(); !s) {
    std::fprintf(stderr, "facet-v4l2-feed: %s: start: %s\n", source.c_str(), s.error().message.c_str());
    return 1;
  }
  const int w = (*cam)->info().width & ~1, h = (*cam)->info().height;
  if (w <= 0 || h <= 0) {
    std::fprintf(stderr, "facet-v4l2-feed: %s: no frame size\n", source.c_str());
    return 1;
  }

  if (node.size() > 4 && node.compare(node.size() - 4, 4, ".y4m") == 0) return write_y4m(**cam, source, node, frames);

  const int fd = ::open(node.c_str(), O_RDWR);
  if (fd < 0) {
    std::fprintf(stderr, "facet-v4l2-feed: %s: %s\n", node.c_str(), std::strerror(errno));
    return 1;
  }
  v4l2_format f{};
  f.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
  f.fmt.pix.width = uint32_t(w);
  f.fmt.pix.height = uint32_t(h);
  f.fmt.pix.pixelformat = V4L2_PIX_FMT_YUYV;
  f.fmt.pix.field = V4L2_FIELD_NONE;
  f.fmt.pix.bytesperline = uint32_t(2 * w);
  f.fmt.pix.sizeimage = uint32_t(2 * w * h);
  f.fmt.pix.colorspace = V4L2_COLORSPACE_SRGB;
  if (::ioctl(fd, VIDIOC_S_FMT, &f) != 0) {
    std::fprintf(stderr, "facet-v4l2-feed: %s: VIDIOC_S_FMT (output, YUYV %dx%d): %s\n", node.c_str(), w, h,
                 std::strerror(errno));
    return 1;
  }
  if (f.fmt.pix.width != uint32_t(w) || f.fmt.pix.height != uint32_t(h) || f.fmt.pix.pixelformat != V4L2_PIX_FMT_YUYV) {
    std::fprintf(stderr, "facet-v4l2-feed: %s: the driver set %ux%u, not YUYV %dx%d\n", node.c_str(), f.fmt.pix.width,
                 f.fmt.pix.height, w, h);
    return 1;
  }
  std::printf("feeding %s to %s: YUYV %dx%d at %.1f fps\n", source.c_str(), node.c_str(), w, h, fps);
  std::fflush(stdout);

  std::vector<uint8_t> out(size_t(2) * size_t(w) * size_t(h));
  const auto period = std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(1.0 / fps));
  auto due = std::chrono::steady_clock::now();
  long written = 0;
  int rc = 0;
  while (!g_stop && (frames == 0 || written < frames)) {
    auto fr = (*cam)->next(std::chrono::milliseconds(2000));
    if (!fr) {
      if (fr.error().code == ENODATA) break;  // a finite source ended
      if (fr.error().code == ETIMEDOUT || fr.error().code == EBADMSG) continue;
      std::fprintf(stderr, "facet-v4l2-feed: %s: %s\n", source.c_str(), fr.error().message.c_str());
      rc = 1;
      break;
    }
    const facet::hal::LumaView& y = (*fr)->luma;
    for (int r = 0; r < h; ++r) {
      uint8_t* o = &out[size_t(r) * size_t(2 * w)];
      for (int c = 0; c < w; ++c) {
        o[2 * c] = r < y.height && c < y.width ? y.at(c, r) : 0;
        o[2 * c + 1] = 128;  // U or V
      }
    }
    std::this_thread::sleep_until(due);
    due += period;
    const ssize_t n = ::write(fd, out.data(), out.size());
    if (n != ssize_t(out.size())) {
      if (n < 0 && errno == EINTR) continue;
      std::fprintf(stderr, "facet-v4l2-feed: %s: write: %s\n", node.c_str(),
                   n < 0 ? std::strerror(errno) : "short write");
      rc = 1;
      break;
    }
    ++written;
  }
  ::close(fd);
  std::printf("frames=%ld\n", written);
  return rc;
}
