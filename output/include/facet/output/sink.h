#pragma once
// Sink: one output of facetd (DESIGN §1). The shape follows rpicam-apps' post-processing stages:
// small classes, each registered by name and created from its JSON options.
//
// Life cycle: create_sink(name, options) validates the options (errors name the field, e.g.
// "sinks.vmc.port: 70000 is out of range [1, 65535]") → open() → publish()… → close().
// Threading: facetd runs each sink on its own thread behind a bounded queue; a sink sees one call
// at a time and may block only itself. publish() must not keep `frame` beyond the call unless it
// copies the shared pointer (frames are shared, immutable).

#include <nlohmann/json_fwd.hpp>

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "facet/hal/camera.h"
#include "facet/hal/error.h"
#include "facet/hal/frame.h"
#include "facet/tracker/track_result.h"

namespace facet::output {

struct SinkCounters {
  uint64_t published = 0;  // items sent out
  uint64_t dropped = 0;    // items the sink itself dropped (EAGAIN on a HID node, rate limit, ...)
  uint64_t errors = 0;     // publish() calls that failed
};

class Sink {
 public:
  virtual ~Sink() = default;
  virtual std::string_view name() const = 0;
  // The camera the results come from, called once before open(): e.g. its frame rate for video
  // writers whose fps option was not given.
  virtual void set_source(const hal::CameraInfo& /*camera*/) {}
  virtual Result<void> open() = 0;
  virtual Result<void> publish(const tracker::TrackResult& result, const hal::FramePtr& frame) = 0;
  virtual void close() = 0;
  virtual SinkCounters counters() const = 0;
  // The user's "recenter" control: the sink takes its next tracked result as the neutral pose
  // (facet/output/pose.h). Sinks that send no pose ignore it. Called on the sink's own thread,
  // between publish() calls, like publish().
  virtual void recenter() {}
};

using SinkFactory = std::function<Result<std::unique_ptr<Sink>>(const nlohmann::json& options)>;

// Registers a sink type under `name` (called once per type at start-up by register_builtin_sinks).
void register_sink(std::string name, SinkFactory factory);
// Creates a sink from its options; EINVAL naming the field on bad options, ENOENT for an unknown name.
Result<std::unique_ptr<Sink>> create_sink(std::string_view name, const nlohmann::json& options);
std::vector<std::string> sink_names();
// Registers every sink this build has: file, hid, vmc, osf, ifm, opentrack (and display when the
// renderer is built in). Each sink's options and defaults are documented in its header:
// file_sink.h, hid.h, vmc.h, osf.h, ifm.h, opentrack.h. Safe to call more than once.
void register_builtin_sinks();

}  // namespace facet::output
