#include "bridge.h"

#include <arpa/inet.h>

#include <nlohmann/json.hpp>

namespace facet::facetctl {

Result<BridgeTarget> parse_target(const std::string& sink, const std::string& option, const std::string& text) {
  auto colon = text.rfind(':');
  if (colon == std::string::npos || colon == 0)
    return fail(EINVAL, option + " '" + text + "': expected HOST:PORT (e.g. 127.0.0.1:39539)");
  BridgeTarget t;
  t.sink = sink;
  t.host = text.substr(0, colon);
  const std::string port = text.substr(colon + 1);
  in_addr a{};
  if (inet_pton(AF_INET, t.host.c_str(), &a) != 1)
    return fail(EINVAL, option + " '" + text + "': '" + t.host + "' is not an IPv4 address");
  if (port.empty() || port.size() > 5 || port.find_first_not_of("0123456789") != std::string::npos)
    return fail(EINVAL, option + " '" + text + "': port '" + port + "' is not a number");
  t.port = std::stoi(port);
  if (t.port < 1 || t.port > 65535) return fail(EINVAL, option + " '" + text + "': port " + port + " is outside 1..65535");
  return t;
}

Result<std::unique_ptr<Bridge>> Bridge::open(const std::vector<BridgeTarget>& targets) {
  output::register_builtin_sinks();
  std::unique_ptr<Bridge> b(new Bridge);
  for (const auto& t : targets) {
    auto s = output::create_sink(t.sink, nlohmann::json{{"host", t.host}, {"port", t.port}});
    if (!s) return fail(s.error().code, "bridge --" + t.sink + ": " + s.error().message);
    if (auto r = (*s)->open(); !r) return fail(r.error().code, "bridge --" + t.sink + ": " + r.error().message);
    b->sinks_.push_back(std::move(*s));
  }
  return b;
}

Bridge::~Bridge() {
  for (auto& s : sinks_) s->close();
}

Result<void> Bridge::publish(const TrackingReport& report) {
  const tracker::TrackResult r = to_track_result(report);
  Result<void> first;
  for (auto& s : sinks_) {
    auto res = s->publish(r, nullptr);
    if (!res && first) first = res;
  }
  return first;
}

std::vector<std::pair<std::string, output::SinkCounters>> Bridge::counters() const {
  std::vector<std::pair<std::string, output::SinkCounters>> c;
  for (const auto& s : sinks_) c.emplace_back(std::string(s->name()), s->counters());
  return c;
}

}  // namespace facet::facetctl
