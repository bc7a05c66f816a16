// Sink "hid": report 1 or head-tracker input report 3 per result (options in facet/output/hid.h).
#include <nlohmann/json.hpp>

#include "facet/output/hid.h"
#include "facet/output/sink.h"
#include "options.h"
#include "sink_util.h"

namespace facet::output {
namespace {

class HidSink final : public Sink {
 public:
  HidSink(std::string path, bool head_tracker, bool mirror)
      : path_(std::move(path)), head_tracker_(head_tracker), pose_(mirror) {}

  std::string_view name() const override { return "hid"; }

  Result<void> open() override {
    auto w = hid::HidWriter::open(path_);
    if (!w) return unexpected<Error>(w.error());
    writer_ = std::move(*w);
    return {};
  }

  Result<void> publish(const tracker::TrackResult& r, const hal::FramePtr&) override {
    if (!writer_) return fail(EBADF, "hid: publish before open");
    HeadPose p = pose_.convert(r);
    Result<void> res;
    if (head_tracker_) {
      if (!is_tracking(r)) return {};
      Vec3 w{};
      if (has_prev_ && r.capture_ns > prev_ns_) {
        // Rotation from the previous head frame to the current one, in the current head frame.
        Vec3 d = to_rotation_vector(conjugate(prev_rot_) * p.rotation);
        double dt = double(r.capture_ns - prev_ns_) * 1e-9;
        w = {d.x / dt, d.y / dt, d.z / dt};
      }
      if (has_prev_ && pose_.recenter_count() != prev_count_) w = {};  // reference jumped
      has_prev_ = true;
      prev_rot_ = p.rotation;
      prev_ns_ = r.capture_ns;
      prev_count_ = pose_.recenter_count();
      auto rep = hid::encode_head_tracker_input(hid::to_android_axes(to_rotation_vector(p.rotation)),
                                                hid::to_android_axes(w), pose_.recenter_count());
      res = writer_->write(rep);
    } else {
      auto rep = hid::encode_tracking_report(r, p);
      res = writer_->write(rep);
    }
    if (!res) ++errors_;
    return res;
  }

  void close() override { writer_.reset(); }

  SinkCounters counters() const override {
    SinkCounters c;
    c.errors = errors_;
    if (writer_) {
      const auto& w = writer_->counters();
      c.published = w.written;
      c.dropped = w.dropped_busy + w.dropped_host_gone;
    }
    return c;
  }

  void recenter() override { pose_.request_recenter(); }

 private:
  std::string path_;
  bool head_tracker_;
  PoseConverter pose_;
  std::unique_ptr<hid::HidWriter> writer_;
  uint64_t errors_ = 0;
  bool has_prev_ = false;
  Quat prev_rot_;
  int64_t prev_ns_ = 0;
  uint8_t prev_count_ = 0;
};

}  // namespace

Result<std::unique_ptr<Sink>> make_hid_sink(const nlohmann::json& options) {
  OptionReader r(options, "sinks.hid");
  std::string path = r.get_string("path", "/dev/hidg0", false);
  std::string report = r.get_enum("report", "tracking", {"tracking", "head_tracker"});
  bool mirror = r.get_bool("mirror", false);
  if (auto e = r.finish(); !e) return unexpected<Error>(e.error());
  return std::unique_ptr<Sink>(std::make_unique<HidSink>(path, report == "head_tracker", mirror));
}

}  // namespace facet::output
