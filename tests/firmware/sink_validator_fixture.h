#pragma once
// Test fixture: a SinkValidator standing in for the sink registry, so the config tests do not depend
// on which sinks a build has. Knows "file" (a string "path") and "vmc" (an integer "port").

#include <nlohmann/json.hpp>

#include "facet/firmware/config.h"

namespace facet::test {

inline firmware::SinkValidator fake_sink_validator() {
  return [](const std::string& name, const nlohmann::json& o) -> Result<void> {
    if (name == "file") {
      if (o.contains("path") && !o["path"].is_string()) return fail(EINVAL, "sinks.file.path: expected a string");
      for (auto it = o.begin(); it != o.end(); ++it) {
        if (it.key() != "path") return fail(EINVAL, "sinks.file." + it.key() + ": unknown field");
      }
      return {};
    }
    if (name == "vmc") {
      if (o.contains("port") && (!o["port"].is_number_integer() || o["port"] < 1 || o["port"] > 65535)) {
        return fail(EINVAL, "port: out of range [1, 65535]");  // unprefixed on purpose: facetd adds the path
      }
      return {};
    }
    return fail(ENOENT, "unknown sink '" + name + "'");
  };
}

}  // namespace facet::test
