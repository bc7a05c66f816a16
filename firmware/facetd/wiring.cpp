#include "wiring.h"

#include <sodium.h>

#include <algorithm>
#include <filesystem>
#include <fstream>

#include "facet/facet_version.h"
#include "facet/output/sink.h"
#include "facet/output/usb/uvc.h"
#include "facet/tracker/tracker.h"

namespace facet::firmware {

namespace fs = std::filesystem;

namespace {
void ensure_registry() {
  static const bool once = [] {
    output::register_builtin_sinks();
    output::usb::register_uvc_sink();  // sinks.uvc (served by the USB peripheral, usb_peripheral.h)
    return true;
  }();
  (void)once;
}
}  // namespace

SinkValidator sink_validator() {
  ensure_registry();
  return [](const std::string& name, const nlohmann::json& options) -> Result<void> {
    auto s = output::create_sink(name, options);
    if (!s) return unexpected<Error>(s.error());
    return {};
  };
}

Result<std::vector<SinkSlot>> make_sinks(const std::vector<SinkConfig>& sinks) {
  std::vector<SinkSlot> out;
  for (const auto& s : sinks) {
    if (!s.enabled) continue;
    ensure_registry();
    auto made = output::create_sink(s.name, s.options);
    if (!made) return fail(made.error().code, "sinks." + s.name + ": " + made.error().message);
    out.push_back({std::move(*made), s.queue_depth});
  }
  return out;
}

Result<BoardProfile> find_and_load_board(const std::string& name, const std::string& board_dir) {
  auto dir = find_board_dir(name, board_dir);
  if (!dir) return unexpected<Error>(dir.error());
  return load_board(*dir);
}

namespace {
// "sha256=12hex" of a file's first bytes' hash, or "absent".
std::string file_identity(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return "absent";
  if (sodium_init() < 0) return "sha256-unavailable";
  crypto_hash_sha256_state st;
  crypto_hash_sha256_init(&st);
  char buf[65536];
  while (in.read(buf, sizeof buf) || in.gcount() > 0) {
    crypto_hash_sha256_update(&st, reinterpret_cast<const unsigned char*>(buf), size_t(in.gcount()));
  }
  unsigned char h[crypto_hash_sha256_BYTES];
  crypto_hash_sha256_final(&st, h);
  char hex[13];
  for (int i = 0; i < 6; ++i) std::snprintf(hex + 2 * i, 3, "%02x", h[i]);
  return std::string("sha256=") + hex;
}
}  // namespace

std::vector<ModelIdentity> model_identities(const TrackerConfig& c) {
  const tracker::TrackerModelPaths p = tracker::tracker_model_paths(c);
  std::vector<ModelIdentity> out;
  for (auto [role, path] : {std::pair{"detect", &p.detect}, {"tracking", &p.tracking}, {"face", &p.face_model}}) {
    if (path->empty()) continue;
    out.push_back({role, *path, file_identity(*path)});
  }
  return out;
}

uint64_t sink_errors(const SinkStats& s) { return std::max(s.publish_errors, s.counters.errors); }

namespace {
void row(FILE* out, const char* name, const LatencyHistogram::Summary& s) {
  std::fprintf(out, "  %-22s n=%-7llu p50=%8.3f ms  p99=%8.3f ms  max=%8.3f ms  mean=%8.3f ms\n", name,
               (unsigned long long)s.count, s.p50_ms, s.p99_ms, s.max_ms, s.mean_ms);
}
}  // namespace

void print_summary(FILE* out, const LoopStats& st, const std::string& end, double seconds) {
  std::fprintf(out, "latency (capture timestamp → stage):\n");
  row(out, "capture→tracked", st.capture_to_tracked);
  row(out, "tracker time", st.tracker_time);
  row(out, "tracked→published", st.tracked_to_published);
  row(out, "capture→published", st.capture_to_published);
  row(out, "loop overhead", st.loop_overhead);
  for (const auto& s : st.sinks) {
    std::fprintf(out, "  sink %-17s published=%llu queue_drops=%llu own_drops=%llu errors=%llu p50=%.3f ms p99=%.3f ms\n",
                 s.name.c_str(), (unsigned long long)s.counters.published, (unsigned long long)s.queue_drops,
                 (unsigned long long)s.counters.dropped, (unsigned long long)sink_errors(s),
                 s.capture_to_published.p50_ms, s.capture_to_published.p99_ms);
    if (s.start_failures > 0) {
      std::fprintf(out, "  sink %-17s %s: %llu failed start(s), %llu result(s) lost while down; first: %s%s%s\n",
                   s.name.c_str(), s.running ? "recovered" : "NOT RUNNING", (unsigned long long)s.start_failures,
                   (unsigned long long)s.down_drops, s.first_start_error.c_str(),
                   s.last_start_error != s.first_start_error ? "; last: " : "",
                   s.last_start_error != s.first_start_error ? s.last_start_error.c_str() : "");
    }
  }
  double fps = seconds > 0 ? double(st.frames_tracked) / seconds : 0;
  uint64_t errors = 0, start_failures = 0, sinks_down = 0;
  for (const auto& s : st.sinks) {
    errors += sink_errors(s);
    start_failures += s.start_failures;
    if (!s.running) ++sinks_down;
  }
  std::fprintf(out,
               "end=%s seconds=%.2f frames=%llu tracked=%llu fps=%.2f stale_drops=%llu sequence_gaps=%llu "
               "timeouts=%llu camera_losses=%llu reopens=%llu acquisitions=%llu redetections=%llu losses=%llu "
               "track_errors=%llu bad_frames=%llu sink_drops=%llu sink_errors=%llu sink_start_failures=%llu sinks_down=%llu "
               "tracker_p50_ms=%.3f tracker_p99_ms=%.3f "
               "capture_to_published_p50_ms=%.3f capture_to_published_p99_ms=%.3f capture_to_published_max_ms=%.3f "
               "overhead_p50_ms=%.3f overhead_p99_ms=%.3f\n",
               end.c_str(), seconds, (unsigned long long)st.frames_captured, (unsigned long long)st.frames_tracked,
               fps, (unsigned long long)st.stale_drops, (unsigned long long)st.sequence_gaps,
               (unsigned long long)st.timeouts, (unsigned long long)st.camera_losses, (unsigned long long)st.reopens,
               (unsigned long long)st.acquisitions, (unsigned long long)st.redetections,
               (unsigned long long)st.losses, (unsigned long long)st.track_errors,
               (unsigned long long)st.bad_frames, (unsigned long long)st.sink_drops, (unsigned long long)errors,
               (unsigned long long)start_failures, (unsigned long long)sinks_down,
               st.tracker_time.p50_ms, st.tracker_time.p99_ms,
               st.capture_to_published.p50_ms, st.capture_to_published.p99_ms, st.capture_to_published.max_ms,
               st.loop_overhead.p50_ms, st.loop_overhead.p99_ms);
  std::fflush(out);
}

std::string status_text(const LoopStats& st, double fps) {
  char buf[512];
  int n = std::snprintf(buf, sizeof buf, "fps=%.1f tracker=%.1fms state=%s faces=%d camera=%s drops=%llu",
                        fps, st.last_tracker_ms, std::string(tracker::to_string(st.track_state)).c_str(),
                        st.faces_seen, std::string(to_string(st.state)).c_str(),
                        (unsigned long long)(st.stale_drops + st.sink_drops));
  std::string s(buf, size_t(n));
  for (size_t k = 0; k < 3; ++k) {
    if (st.top_shapes[k] < 0) break;
    std::snprintf(buf, sizeof buf, "%s %s %.2f", k == 0 ? " |" : "",
                  std::string(tracker::kArkitNames[size_t(st.top_shapes[k])]).c_str(), st.top_weights[k]);
    s += buf;
  }
  return s;
}

}  // namespace facet::firmware
