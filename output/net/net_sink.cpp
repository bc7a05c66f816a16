#include "net_sink.h"

namespace facet::output {

NetOptions read_net_options(OptionReader& r, int default_port, bool host_optional,
                            double default_rate) {
  NetOptions o;
  o.host = r.get_ipv4("host", host_optional ? "" : "127.0.0.1", host_optional);
  o.port = int(r.get_int("port", default_port, 1, 65535));
  o.rate_hz = r.get_double("rate_hz", default_rate, 0, 1000);
  o.mirror = r.get_bool("mirror", false);
  return o;
}

Result<void> NetSink::open() {
  auto a = UdpSocket::address(opt_.host, uint16_t(opt_.port));
  if (!a) return unexpected<Error>(a.error());
  dest_ = *a;
  if (auto r = UdpSocket::check_route(dest_); !r)
    return fail(r.error().code, "sinks." + name_ + ": " + opt_.host + ":" + std::to_string(opt_.port) + ": " +
                                    r.error().message);
  auto s = socket_.open();
  if (!s) return s;
  return {};
}

bool NetSink::destination(sockaddr_in* to) {
  *to = dest_;
  return true;
}

Result<void> NetSink::publish(const tracker::TrackResult& r, const hal::FramePtr&) {
  if (!socket_.is_open()) return fail(EBADF, "sinks." + name_ + ": publish before open");
  poll_incoming();
  HeadPose pose = pose_.convert(r);  // always, so recenter and references follow every result
  if (!rate_.admit(r.capture_ns)) {
    ++counters_.dropped;
    return {};
  }
  auto datagrams = encode(r, pose);
  if (datagrams.empty()) return {};
  sockaddr_in to{};
  if (!destination(&to)) {
    ++counters_.dropped;
    return {};
  }
  for (const auto& d : datagrams) {
    auto s = socket_.send_to(to, d);
    if (!s) {
      // A full socket buffer or an absent receiver (ICMP refused) is a drop, not a failure.
      int e = s.error().code;
      // So is a route that went away after the start (the USB link unplugged).
      if (e == EAGAIN || e == ENOBUFS || e == ECONNREFUSED || e == ENETUNREACH || e == EHOSTUNREACH) {
        ++counters_.dropped;
        return {};
      }
      ++counters_.errors;
      return fail(e, "sinks." + name_ + ": " + s.error().message);
    }
  }
  ++counters_.published;
  return {};
}

}  // namespace facet::output
