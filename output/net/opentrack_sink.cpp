#include <cmath>
#include <cstring>

#include "facet/output/opentrack.h"
#include "net_sink.h"

namespace facet::output {
namespace opentrack {

Pose6 to_opentrack(const HeadPose& p) {
  return {p.offset_mm.x / 10.0, -p.offset_mm.y / 10.0, p.offset_mm.z / 10.0,
          -p.euler.yaw,         p.euler.pitch,         p.euler.roll};
}

std::array<uint8_t, kPacketSize> encode(const HeadPose& p) {
  Pose6 o = to_opentrack(p);
  const double v[6] = {o.x_cm, o.y_cm, o.z_cm, o.yaw_deg, o.pitch_deg, o.roll_deg};
  std::array<uint8_t, kPacketSize> b{};
  for (int i = 0; i < 6; ++i) {
    double d = std::isfinite(v[i]) ? v[i] : 0.0;
    uint64_t bits;
    std::memcpy(&bits, &d, 8);
    for (int k = 0; k < 8; ++k) b[size_t(8 * i + k)] = uint8_t(bits >> (8 * k));  // little-endian
  }
  return b;
}

}  // namespace opentrack

namespace {

class OpentrackSink final : public NetSink {
 public:
  using NetSink::NetSink;

 protected:
  std::vector<std::vector<uint8_t>> encode(const tracker::TrackResult& r,
                                           const HeadPose& pose) override {
    if (!is_tracking(r)) return {};
    auto b = opentrack::encode(pose);
    return {std::vector<uint8_t>(b.begin(), b.end())};
  }
};

}  // namespace

Result<std::unique_ptr<Sink>> make_opentrack_sink(const nlohmann::json& options) {
  OptionReader r(options, "sinks.opentrack");
  NetOptions o = read_net_options(r, opentrack::kDefaultPort);
  if (auto e = r.finish(); !e) return unexpected<Error>(e.error());
  return std::unique_ptr<Sink>(std::make_unique<OpentrackSink>("opentrack", o));
}

}  // namespace facet::output
