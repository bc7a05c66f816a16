// facet-hal-probe: opens a camera URI, reads frames and reports what came: count, size, sequence
// gaps, timestamp intervals and the achieved frame rate. `facet-hal-probe list` lists cameras.

#include <algorithm>
#include <climits>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "facet/hal/args.h"
#include "facet/hal/camera.h"
#include "facet/hal/clock.h"

namespace {

void usage(FILE* to) {
  std::fprintf(to,
               "usage: facet-hal-probe [--max N] [--timeout-ms T] [--save FILE.pgm] URI\n"
               "       facet-hal-probe list\n"
               "Reads frames from a camera and prints frame count, resolution, sequence gaps,\n"
               "capture-interval statistics and the achieved frame rate.\n"
               "--save writes the last frame's luma plane (what the tracker reads) as a binary PGM.\n"
               "URIs: replay:PATH[?fps=N&loop=1&pace=realtime|fast&drop=N&stall_ms=M&vanish_after=N]\n"
               "      v4l2:/dev/videoN[?width=&height=&fps=&format=yuyv|nv12|grey|mjpeg]\n"
               "      libcamera:[ID]\n"
               "Summary (last line): frames=N width=W height=H gaps=G fps_achieved=F interval_ms=I\n");
}

}  // namespace

int main(int argc, char** argv) {
  long max_frames = -1;
  long timeout_ms = 2000;
  std::string uri, save;
  try {
    const facet::hal::Args args(argc, argv, {"help", "h"}, {"max", "timeout-ms", "save"});
    if (args.has("help") || args.has("h")) {
      usage(stdout);
      return 0;
    }
    if (args.positional.size() > 1) throw std::runtime_error("unexpected argument '" + args.positional[1] + "'");
    if (!args.positional.empty()) uri = args.positional[0];
    max_frames = long(args.integer("max", -1, -1, LONG_MAX));
    timeout_ms = long(args.integer("timeout-ms", 2000, 1, 3600000));
    save = args.get("save");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "facet-hal-probe: %s\n", e.what());
    usage(stderr);
    return 2;
  }
  if (uri.empty()) {
    usage(stderr);
    return 2;
  }
  if (uri == "list") {
    auto cams = facet::hal::list_cameras();
    for (const auto& c : cams) std::printf("%s\t%s\n", c.uri.c_str(), c.description.c_str());
    std::printf("cameras=%zu\n", cams.size());
    return 0;
  }
  auto cam = facet::hal::open_camera(uri);
  if (!cam) {
    std::fprintf(stderr, "facet-hal-probe: %s\n", cam.error().to_string().c_str());
    return 1;
  }
  const auto& info = (*cam)->info();
  std::fprintf(stderr, "opened %s: %s\n", info.uri.c_str(), info.description.c_str());
  if (auto r = (*cam)->start(); !r) {
    std::fprintf(stderr, "facet-hal-probe: %s\n", r.error().to_string().c_str());
    return 1;
  }
  long frames = 0, gaps = 0, timeouts = 0;
  int w = 0, h = 0;
  uint64_t last_seq = 0;
  int64_t first_ns = 0, last_ns = 0;
  std::vector<double> intervals;
  int64_t t0 = facet::hal::monotonic_ns();
  int rc = 0;
  facet::hal::FramePtr last;  // kept for --save (one driver buffer held at a time)
  while (max_frames < 0 || frames < max_frames) {
    auto f = (*cam)->next(std::chrono::milliseconds(timeout_ms));
    if (!f) {
      if (f.error().code == ETIMEDOUT) {
        ++timeouts;
        continue;
      }
      if (f.error().code != ENODATA) {
        std::fprintf(stderr, "facet-hal-probe: %s\n", f.error().to_string().c_str());
        rc = 1;
      }
      break;
    }
    const auto& fr = **f;
    if (frames == 0) {
      w = fr.luma.width;
      h = fr.luma.height;
      first_ns = fr.capture_ns;
    } else {
      gaps += long(fr.sequence - last_seq - 1);
      intervals.push_back(double(fr.capture_ns - last_ns) / 1e6);
    }
    if (!save.empty()) last = *f;
    last_seq = fr.sequence;
    last_ns = fr.capture_ns;
    ++frames;
    if (frames % 500 == 0) std::fprintf(stderr, "\r%ld frames", frames);
  }
  if (!save.empty()) {
    if (!last) {
      std::fprintf(stderr, "facet-hal-probe: --save %s: no frame was read\n", save.c_str());
      return 1;
    }
    FILE* out = std::fopen(save.c_str(), "wb");
    const auto& l = last->luma;
    bool ok = out && std::fprintf(out, "P5\n%d %d\n255\n", l.width, l.height) > 0;
    for (int y = 0; ok && y < l.height; ++y) ok = std::fwrite(l.data + size_t(y) * size_t(l.stride), 1, size_t(l.width), out) == size_t(l.width);
    if (out && std::fclose(out) != 0) ok = false;
    if (!ok) {
      std::fprintf(stderr, "facet-hal-probe: --save %s: %s\n", save.c_str(), std::strerror(errno));
      return 1;
    }
    last.reset();
  }
  (*cam)->stop();
  double wall_s = double(facet::hal::monotonic_ns() - t0) / 1e9;
  std::sort(intervals.begin(), intervals.end());
  double median = intervals.empty() ? 0 : intervals[intervals.size() / 2];
  double span_s = double(last_ns - first_ns) / 1e9;
  std::fprintf(stderr, "\r");
  std::printf("frames: %ld, %dx%d, sequence gaps %ld, timeouts %ld\n", frames, w, h, gaps, timeouts);
  std::printf("capture interval median %.3f ms (timestamps span %.3f s); wall time %.3f s\n", median,
              span_s, wall_s);
  std::printf("frames=%ld width=%d height=%d gaps=%ld fps_achieved=%.1f interval_ms=%.3f\n", frames, w,
              h, gaps, wall_s > 0 ? double(frames) / wall_s : 0.0, median);
  return rc;
}
