// Fuzz target: facetd's config checker on arbitrary bytes (a config file, or a config request
// over USB applied as a merge patch). Properties: a Config comes back exactly when no issue was
// reported, at most 101 issues are listed, and an accepted request re-validates.

#include <nlohmann/json.hpp>

#include <cstdint>
#include <string>

#include "facet/firmware/config.h"
#include "fuzz_check.h"

namespace {

// Stands in for the sink registry: "file" takes string fields, anything else is unknown. It reads
// the whole options value, as the real registry's readers do.
facet::Result<void> validate_sink(const std::string& name, const nlohmann::json& options) {
  if (name != "file") return facet::fail(ENOENT, "unknown sink '" + name + "'");
  for (auto it = options.begin(); it != options.end(); ++it) {
    if (!it->is_string()) return facet::fail(EINVAL, "sinks.file." + it.key() + ": expected a string");
  }
  return {};
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace facet::firmware;
  const std::string text(reinterpret_cast<const char*>(data), size);
  Issues issues;
  auto cfg = config_from_text(text, issues, validate_sink);
  FUZZ_CHECK(cfg.has_value() == issues.empty());
  FUZZ_CHECK(issues.size() <= 101);
  Issues parse_issues;
  auto doc = parse_config_text(text, parse_issues);
  FUZZ_CHECK(doc.has_value() == parse_issues.empty());
  if (doc) {
    const nlohmann::json current = {{"schema_version", kConfigSchemaVersion}};
    auto next = apply_config_request(current, *doc, validate_sink);
    if (next) {
      Issues again;
      FUZZ_CHECK(config_from_json(*next, again, validate_sink).has_value());
    }
  }
  return 0;
}
