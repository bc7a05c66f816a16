#pragma once
// NetSink: the part every UDP sink shares — options host/port/rate_hz/mirror, the socket, the
// rate limiter, the pose converter and the counters (private to output/). A protocol derives and
// implements encode(); the base sends each non-empty datagram it returns.

#include <string>
#include <vector>

#include "facet/output/pose.h"
#include "facet/output/sink.h"
#include "options.h"
#include "sink_util.h"
#include "udp.h"

namespace facet::output {

struct NetOptions {
  std::string host = "127.0.0.1";
  int port = 0;
  double rate_hz = 0;  // 0 = every result
  bool mirror = false;
};

// Reads host (an empty string allowed only when host_optional), port (default `default_port`),
// rate_hz (default `default_rate`) and mirror.
NetOptions read_net_options(OptionReader& r, int default_port, bool host_optional = false,
                            double default_rate = 0);

class NetSink : public Sink {
 public:
  NetSink(std::string name, NetOptions o)
      : name_(std::move(name)), opt_(std::move(o)), rate_(opt_.rate_hz), pose_(opt_.mirror) {}

  std::string_view name() const override { return name_; }
  Result<void> open() override;
  Result<void> publish(const tracker::TrackResult& r, const hal::FramePtr& frame) override;
  void close() override { socket_.close(); }
  SinkCounters counters() const override { return counters_; }
  void recenter() override { pose_.request_recenter(); }

 protected:
  // The datagrams for one result (none = nothing to send for it, not counted as a drop).
  virtual std::vector<std::vector<uint8_t>> encode(const tracker::TrackResult& r,
                                                   const HeadPose& pose) = 0;
  // Where to send now; false = no receiver yet (the result is dropped and counted).
  virtual bool destination(sockaddr_in* to);
  // Called by publish() before encoding (iFacialMocap's handshake listens here).
  virtual void poll_incoming() {}

  std::string name_;
  NetOptions opt_;
  UdpSocket socket_;
  RateLimiter rate_;
  PoseConverter pose_;
  SinkCounters counters_;
  sockaddr_in dest_{};
};

}  // namespace facet::output
