// The "uvc" sink (uvc.h): hands each published frame to the UvcStreamer.
#include <nlohmann/json.hpp>

#include <cerrno>

#include "facet/output/usb/uvc.h"

namespace facet::output::usb {
namespace {

class UvcSink final : public Sink {
 public:
  UvcSink(UvcStreamer* s, UvcOptions opt) : streamer_(s), opt_(std::move(opt)) {}
  std::string_view name() const override { return "uvc"; }
  Result<void> open() override {
    if (!streamer_)
      return fail(ENODEV, "sinks.uvc: the webcam is part of the USB gadget: it needs usb.enabled (and a board "
                          "with a UDC)");
    return {};
  }
  Result<void> publish(const tracker::TrackResult& r, const hal::FramePtr& frame) override {
    if (!streamer_ || !frame) return {};
    lm_.clear();
    if (opt_.overlay && r.state == tracker::TrackState::kTracking) {
      for (const auto& p : r.landmarks) {
        lm_.push_back(p.x);
        lm_.push_back(p.y);
      }
    }
    streamer_->submit(frame, lm_);
    return {};
  }
  void close() override {}
  SinkCounters counters() const override {
    SinkCounters c;
    if (!streamer_) return c;
    const UvcStats s = streamer_->stats();
    c.published = s.frames_queued;
    c.dropped = s.dropped;
    c.errors = s.encode_errors;
    return c;
  }

 private:
  UvcStreamer* streamer_;
  UvcOptions opt_;
  std::vector<float> lm_;
};

}  // namespace

std::unique_ptr<Sink> make_uvc_sink(UvcStreamer* streamer, UvcOptions opt) {
  return std::make_unique<UvcSink>(streamer, std::move(opt));
}

void register_uvc_sink() {
  static const bool once = [] {
    register_sink("uvc", [](const nlohmann::json& options) -> Result<std::unique_ptr<Sink>> {
      auto o = parse_uvc_options(options);
      if (!o) return unexpected<Error>(o.error());
      return make_uvc_sink(nullptr, std::move(*o));
    });
    return true;
  }();
  (void)once;
}

}  // namespace facet::output::usb
