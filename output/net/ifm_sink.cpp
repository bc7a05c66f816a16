#include <arpa/inet.h>

#include <algorithm>

#include <cmath>
#include <cstdio>

#include "facet/output/ifm.h"
#include "net_sink.h"

namespace facet::output {
namespace ifm {

std::string raw_name(int i) {
  std::string n(tracker::kArkitNames[size_t(i)]);
  auto ends = [&](std::string_view s) {
    return n.size() > s.size() && n.compare(n.size() - s.size(), s.size(), s) == 0;
  };
  std::string stem;
  char side = 0;
  if (ends("Left")) {
    stem = n.substr(0, n.size() - 4);
    side = 'L';
  } else if (ends("Right")) {
    stem = n.substr(0, n.size() - 5);
    side = 'R';
  }
  if (!side || stem == "mouth" || stem == "jaw") return n;  // direction shapes keep their names
  return stem + "_" + side;
}

namespace {

void append(std::string& s, const char* fmt, double v) {
  char buf[48];
  std::snprintf(buf, sizeof buf, fmt, std::isfinite(v) ? v : 0.0);
  s += buf;
}

}  // namespace

std::string encode(const HeadPose& p, bool v2) {
  std::string s;
  s.reserve(1100);
  const char sep = v2 ? '&' : '-';
  for (int i = 0; i < tracker::kNumBlendshapes; ++i) {
    s += raw_name(i);
    s += sep;
    s += std::to_string(std::lround(std::clamp(double(p.blendshapes[size_t(i)]), 0.0, 1.0) * 100));
    s += '|';
  }
  auto w = [&](const char* n) { return double(p.blendshapes[size_t(tracker::arkit_index(n))]); };
  s += "=head#";
  const double head[6] = {-p.euler.pitch, p.euler.yaw, -p.euler.roll, p.translation_mm.x / 1000,
                          -p.translation_mm.y / 1000, -p.translation_mm.z / 1000};
  for (int i = 0; i < 6; ++i) {
    if (i) s += ',';
    append(s, i < 3 ? "%.4f" : "%.5f", head[i]);
  }
  auto eye = [&](const char* label, double down, double up, double toward_left, double toward_right) {
    s += label;
    append(s, "%.4f", 25.0 * (down - up));
    s += ',';
    append(s, "%.4f", 30.0 * (toward_left - toward_right));
    s += ",0.0000|";
  };
  s += '|';
  // Right eye: looking "in" is toward the subject's left; left eye: "out" is toward the left.
  eye("rightEye#", w("eyeLookDownRight"), w("eyeLookUpRight"), w("eyeLookInRight"), w("eyeLookOutRight"));
  eye("leftEye#", w("eyeLookDownLeft"), w("eyeLookUpLeft"), w("eyeLookOutLeft"), w("eyeLookInLeft"));
  return s;
}

}  // namespace ifm

namespace {

class IfmSink final : public NetSink {
 public:
  IfmSink(NetOptions n, std::string bind, int listen_port, bool v2)
      : NetSink("ifm", std::move(n)), bind_(std::move(bind)), listen_port_(listen_port), fixed_v2_(v2) {}

  Result<void> open() override {
    has_dest_ = false;
    v2_ = fixed_v2_;
    if (!opt_.host.empty()) {
      // A fixed destination needs no handshake and so no listener: a receiver on the same PC can
      // hold port 49983 itself.
      auto a = UdpSocket::address(opt_.host, uint16_t(opt_.port));
      if (!a) return unexpected<Error>(a.error());
      if (auto s = socket_.open(); !s) return fail(s.error().code, "sinks.ifm: " + s.error().message);
      dest_ = *a;
      has_dest_ = true;
      return {};
    }
    auto s = socket_.open(bind_, uint16_t(listen_port_));
    if (!s)
      return fail(s.error().code, "sinks.ifm: the handshake listener: " + s.error().message +
                                      " (another iFacialMocap sender or receiver on this machine? set sinks.ifm.host "
                                      "to stream to a fixed address without listening)");
    return {};
  }

  // The bound listener port (useful with listen_port 0).
  uint16_t listen_port() const { return socket_.local_port(); }

 protected:
  void poll_incoming() override {
    if (!opt_.host.empty()) return;  // fixed destination: no listener
    uint8_t buf[512];
    for (int i = 0; i < 16; ++i) {  // bounded: at most 16 pending datagrams per publish
      sockaddr_in from{};
      auto n = socket_.receive(buf, &from);
      if (!n) break;
      std::string_view msg(reinterpret_cast<const char*>(buf), *n);
      if (msg.find(ifm::kHandshake) == std::string_view::npos) continue;
      dest_ = from;
      dest_.sin_port = htons(uint16_t(opt_.port));
      has_dest_ = true;
      v2_ = msg.find(ifm::kVersion2) != std::string_view::npos;
    }
  }

  bool destination(sockaddr_in* to) override {
    if (!has_dest_) return false;
    *to = dest_;
    return true;
  }

  std::vector<std::vector<uint8_t>> encode(const tracker::TrackResult& r,
                                           const HeadPose& pose) override {
    if (!is_tracking(r)) return {};
    std::string s = ifm::encode(pose, v2_);
    return {std::vector<uint8_t>(s.begin(), s.end())};
  }

 private:
  std::string bind_;
  int listen_port_;
  bool fixed_v2_;
  bool has_dest_ = false;
  bool v2_ = false;
};

}  // namespace

Result<std::unique_ptr<Sink>> make_ifm_sink(const nlohmann::json& options) {
  OptionReader r(options, "sinks.ifm");
  NetOptions n = read_net_options(r, ifm::kDefaultPort, true, 60);
  std::string bind = r.get_ipv4("bind", "0.0.0.0");
  int listen_port = int(r.get_int("listen_port", ifm::kDefaultPort, 0, 65535));
  bool v2 = r.get_bool("v2", false);
  if (auto e = r.finish(); !e) return unexpected<Error>(e.error());
  return std::unique_ptr<Sink>(std::make_unique<IfmSink>(n, bind, listen_port, v2));
}

}  // namespace facet::output
