#pragma once
// facetctl bridge: decoded report-1 results → the network sinks of output/net (VMC, OpenSeeFace,
// iFacialMocap, opentrack), created through the sink registry exactly as facetd creates them, for
// PCs that read the HID interface but have no NCM link.
// Thread safety: one thread.

#include <memory>
#include <string>
#include <vector>

#include "facet/hal/error.h"
#include "facet/output/sink.h"
#include "report_decode.h"

namespace facet::facetctl {

struct BridgeTarget {
  std::string sink;  // vmc, osf, ifm, opentrack
  std::string host;  // IPv4
  int port = 0;
};

// "HOST:PORT" → host, port 1..65535. EINVAL naming `option` and the bad part.
Result<BridgeTarget> parse_target(const std::string& sink, const std::string& option, const std::string& text);

class Bridge {
 public:
  // Creates and opens one sink per target (errors name the sink's field).
  static Result<std::unique_ptr<Bridge>> open(const std::vector<BridgeTarget>& targets);
  ~Bridge();
  Result<void> publish(const TrackingReport& report);
  std::vector<std::pair<std::string, output::SinkCounters>> counters() const;

 private:
  std::vector<std::unique_ptr<output::Sink>> sinks_;
};

}  // namespace facet::facetctl
