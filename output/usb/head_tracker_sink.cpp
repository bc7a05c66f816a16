#include "facet/output/pose.h"
#include "facet/output/usb/head_tracker_sink.h"

namespace facet::output::usb {
namespace {

class HeadTrackerSink final : public Sink {
 public:
  HeadTrackerSink(HeadTracker& target, bool mirror) : target_(target), pose_(mirror) {}
  std::string_view name() const override { return "usb_head_tracker"; }
  Result<void> open() override { return {}; }
  Result<void> publish(const tracker::TrackResult& r, const hal::FramePtr&) override {
    HeadPose p = pose_.convert(r);
    hid::HeadTrackerInput rep;
    if (!encoder_.encode(r, p, pose_.recenter_count(), rep)) return {};
    target_.offer(rep);
    ++published_;
    return {};
  }
  void close() override {}
  SinkCounters counters() const override {
    SinkCounters c;
    c.published = published_;
    c.dropped = target_.dropped();  // reports the host did not poll in time (HeadTracker::report_dropped)
    return c;
  }
  void recenter() override { pose_.request_recenter(); }

 private:
  HeadTracker& target_;
  PoseConverter pose_;
  hid::HeadTrackerEncoder encoder_;
  uint64_t published_ = 0;
};

}  // namespace

std::unique_ptr<Sink> make_head_tracker_sink(HeadTracker& target, bool mirror) {
  return std::make_unique<HeadTrackerSink>(target, mirror);
}

}  // namespace facet::output::usb
