// facetd-bench: frame → publish latency of facetd's loop on the replay camera, at the clip's real-time
// rate (30 fps) and at full speed, with the loop's own overhead (capture → published minus the
// tracker's time) reported separately.
//
// The tracker is the real one when the build has it (--tracker real, the default then). Without it,
// or on request, `--tracker load:MS` puts a fixed CPU load of MS per frame in the tracker's place: it
// is NOT a tracker (every result says "searching") and exists only so the loop's overhead can be
// measured independently of the tracker; the summary names which one ran. The sink is a discarding
// sink (publish = hand-off only), so the figures are the loop's, not a sink's I/O.

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "facet/facet_version.h"
#include "facet/firmware/log.h"
#include "facet/firmware/loop.h"
#include "facet/hal/clock.h"
#include "facet/hal/args.h"
#include "facet/hal/data.h"
#include "wiring.h"

using namespace facet;
using namespace facet::firmware;

namespace {

class FixedLoad final : public tracker::Tracker {
 public:
  explicit FixedLoad(double ms) : ns_(int64_t(ms * 1e6)) {}
  Result<tracker::TrackResult> track(const hal::Frame& frame) override {
    const int64_t until = hal::monotonic_ns() + ns_;
    volatile uint64_t acc = 0;
    while (hal::monotonic_ns() < until) {
      for (int i = 0; i < 64; ++i) acc = acc + frame.luma.data[size_t(i) % size_t(frame.luma.width)];
    }
    tracker::TrackResult r;
    r.state = tracker::TrackState::kSearching;
    r.frame_width = frame.luma.width;
    r.frame_height = frame.luma.height;
    return r;
  }
  void reset() override {}

 private:
  int64_t ns_;
};

class DiscardSink final : public output::Sink {
 public:
  std::string_view name() const override { return "discard"; }
  Result<void> open() override { return {}; }
  Result<void> publish(const tracker::TrackResult&, const hal::FramePtr&) override {
    ++c_.published;
    return {};
  }
  void close() override {}
  output::SinkCounters counters() const override { return c_; }

 private:
  output::SinkCounters c_;
};

void usage(FILE* to) {
  std::fprintf(to,
               "usage: facetd-bench [--clip FILE] [--frames N] [--tracker real|load:MS] [--mode realtime|fast|both]\n"
               "Measures facetd's loop latency (capture timestamp → sink publish) on the replay camera:\n"
               "realtime = paced at 30 fps, fast = as fast as it decodes.\n"
               "  --clip FILE   default build/samples/franck.mp4, else $FACET_DATA/video/franck.mp4\n"
               "  --frames N    frames per mode (default 300)\n"
               "  --tracker     real (default when built in) or load:MS (a fixed CPU load, not a tracker)\n"
               "Summary (last line): tracker=... <mode>_publish_p50_ms=... <mode>_publish_p99_ms=...\n"
               "                     <mode>_overhead_p50_ms=... <mode>_overhead_p99_ms=... per mode\n");
}

}  // namespace

int main(int argc, char** argv) {
  init_logging("facetd-bench");
  set_log_level(LogLevel::kWarn);
  std::string clip, tracker_spec, mode;
  int64_t frames = 300;
  try {
    const hal::Args args(argc, argv, {"help", "h"}, {"clip", "frames", "tracker", "mode"});
    if (args.has("help") || args.has("h")) {
      usage(stdout);
      return 0;
    }
    if (!args.positional.empty()) throw std::runtime_error("unexpected argument '" + args.positional[0] + "'");
    clip = args.get("clip");
    frames = args.integer("frames", 300, 1, 100000000);
    tracker_spec = args.get("tracker", "real");
    mode = args.get("mode", "both");
    if (mode != "both" && mode != "realtime" && mode != "fast")
      throw std::runtime_error("--mode '" + mode + "': expected realtime, fast or both");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "facetd-bench: %s\n", e.what());
    usage(stderr);
    return 2;
  }
  if (clip.empty()) {
    std::string a = std::string(FACET_SOURCE_DIR) + "/build/samples/franck.mp4";
    std::string b = hal::data_dir() + "/video/franck.mp4";
    clip = std::filesystem::exists(a) ? a : b;
  }
  if (!std::filesystem::exists(clip)) {
    std::fprintf(stderr, "facetd-bench: clip '%s' not found (run board/host/setup.sh or pass --clip)\n", clip.c_str());
    return 1;
  }
  double load_ms = -1;
  if (tracker_spec.rfind("load:", 0) == 0) {
    char* end = nullptr;
    load_ms = std::strtod(tracker_spec.c_str() + 5, &end);
    if (end == tracker_spec.c_str() + 5 || *end || !(load_ms >= 0 && load_ms <= 10000)) {
      std::fprintf(stderr, "facetd-bench: --tracker '%s': MS must be a number in [0, 10000]\n", tracker_spec.c_str());
      return 2;
    }
  } else if (tracker_spec != "real") {
    std::fprintf(stderr, "facetd-bench: --tracker '%s': expected real or load:MS\n", tracker_spec.c_str());
    return 2;
  }
  std::string summary = "tracker=" + tracker_spec + " frames=" + std::to_string(frames);
  std::printf("facetd-bench %s (git %s): clip %s, tracker %s, discarding sink\n", FACET_VERSION, FACET_GIT_HASH,
              clip.c_str(), load_ms >= 0 ? ("fixed CPU load " + tracker_spec.substr(5) + " ms (not a tracker)").c_str()
                                         : "real");
  for (std::string m : {"realtime", "fast"}) {
    if (mode != "both" && mode != m) continue;
    std::unique_ptr<tracker::Tracker> trk;
    if (load_ms >= 0) {
      trk = std::make_unique<FixedLoad>(load_ms);
    } else {
      auto t = make_tracker(TrackerConfig());
      if (!t) {
        std::fprintf(stderr, "facetd-bench: %s\n", t.error().message.c_str());
        return 1;
      }
      trk = std::move(*t);
    }
    LoopOptions o;
    // realtime = 30 fps whatever the clip says (franck.mp4 is 24 fps); fast = as fast as it decodes.
    o.camera_uri = "replay:" + clip + (m == "realtime" ? "?loop=1&fps=30&pace=realtime" : "?loop=1&pace=fast");
    o.max_frames = frames;
    o.controls.smoothing.enabled = true;
    std::vector<SinkSlot> sinks;
    sinks.push_back({std::make_unique<DiscardSink>(), 2});
    Loop loop(o, std::move(trk), std::move(sinks));
    std::fprintf(stderr, "facetd-bench: %s: %lld frames...\n", m.c_str(), (long long)frames);
    const int64_t t0 = hal::monotonic_ns();
    auto r = loop.run();
    const double secs = double(hal::monotonic_ns() - t0) / 1e9;
    if (!r) {
      std::fprintf(stderr, "facetd-bench: %s\n", r.error().message.c_str());
      return 1;
    }
    auto st = loop.stats();
    std::printf("%s: %.1f fps tracked, stale_drops=%llu sink_drops=%llu\n", m.c_str(), double(st.frames_tracked) / secs,
                (unsigned long long)st.stale_drops, (unsigned long long)st.sink_drops);
    auto line = [](const char* what, const LatencyHistogram::Summary& s) {
      std::printf("  %-20s p50=%8.3f ms  p99=%8.3f ms  max=%8.3f ms\n", what, s.p50_ms, s.p99_ms, s.max_ms);
    };
    line("capture→tracked", st.capture_to_tracked);
    line("tracker time", st.tracker_time);
    line("capture→published", st.capture_to_published);
    line("loop overhead", st.loop_overhead);
    char buf[512];
    std::snprintf(buf, sizeof buf,
                  " %s_fps=%.1f %s_publish_p50_ms=%.3f %s_publish_p99_ms=%.3f %s_tracker_p50_ms=%.3f "
                  "%s_overhead_p50_ms=%.3f %s_overhead_p99_ms=%.3f %s_stale_drops=%llu",
                  m.c_str(), double(st.frames_tracked) / secs, m.c_str(), st.capture_to_published.p50_ms, m.c_str(),
                  st.capture_to_published.p99_ms, m.c_str(), st.tracker_time.p50_ms, m.c_str(),
                  st.loop_overhead.p50_ms, m.c_str(), st.loop_overhead.p99_ms, m.c_str(),
                  (unsigned long long)st.stale_drops);
    summary += buf;
  }
  std::printf("%s\n", summary.c_str());
  return 0;
}
