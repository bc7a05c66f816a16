// The sink registry: name -> factory (DESIGN §1; the rpicam-apps stage registry shape).
#include <map>
#include <mutex>

#include <nlohmann/json.hpp>

#include "facet/output/sink.h"

namespace facet::output {
namespace {

struct Registry {
  std::mutex mutex;
  std::map<std::string, SinkFactory, std::less<>> factories;
};

Registry& registry() {
  static Registry r;
  return r;
}

}  // namespace

void register_sink(std::string name, SinkFactory factory) {
  Registry& r = registry();
  std::lock_guard lock(r.mutex);
  r.factories[std::move(name)] = std::move(factory);
}

Result<std::unique_ptr<Sink>> create_sink(std::string_view name, const nlohmann::json& options) {
  SinkFactory factory;
  {
    Registry& r = registry();
    std::lock_guard lock(r.mutex);
    auto it = r.factories.find(name);
    if (it == r.factories.end()) {
      std::string known;
      for (const auto& [n, f] : r.factories) known += (known.empty() ? "" : ", ") + n;
      return fail(ENOENT, "sinks." + std::string(name) + ": no such sink (known: " + known + ")");
    }
    factory = it->second;
  }
  return factory(options);
}

std::vector<std::string> sink_names() {
  Registry& r = registry();
  std::lock_guard lock(r.mutex);
  std::vector<std::string> names;
  for (const auto& [n, f] : r.factories) names.push_back(n);
  return names;
}

}  // namespace facet::output
