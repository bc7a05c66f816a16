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
      hid::HeadTrackerInput rep;
      if (!head_encoder_.encode(r, p, pose_.recenter_count(), rep)) return {};
      res = writer_->write(rep);
    } else {
      auto rep = hid::encode_tracking_report(r, p);
      res = writer_->write(rep);
    }
    if (!res) ++errors_;
    return res;
  }

  // The writer's counters outlive it: facetd reads them for its summary after close().
  void close() override {
    if (writer_) closed_ = writer_->counters();
    writer_.reset();
  }

  SinkCounters counters() const override {
    SinkCounters c;
    c.errors = errors_;
    const hid::HidWriter::Counters& w = writer_ ? writer_->counters() : closed_;
    c.published = w.written;
    c.dropped = w.dropped_busy + w.dropped_host_gone;
    return c;
  }

  void recenter() override { pose_.request_recenter(); }

 private:
  std::string path_;
  bool head_tracker_;
  PoseConverter pose_;
  std::unique_ptr<hid::HidWriter> writer_;
  hid::HidWriter::Counters closed_;  // the last writer's counters, kept by close()
  uint64_t errors_ = 0;
  hid::HeadTrackerEncoder head_encoder_;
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
