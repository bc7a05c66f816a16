// Fuzz target: camera URI parsing and checking ("scheme:path?key=value&..."), and the typed option
// getters the backends use. Properties: a parsed URI has a non-empty scheme without ':' and no
// empty option name; check_camera_uri accepts only what parse_uri accepts.

#include <cstdint>
#include <string>
#include <string_view>

#include "facet/hal/camera.h"
#include "facet/hal/uri.h"
#include "fuzz_check.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  auto u = facet::hal::parse_uri(text);
  const bool checked = facet::hal::check_camera_uri(text).has_value();
  FUZZ_CHECK(!checked || u.has_value());
  if (!u) return 0;
  FUZZ_CHECK(!u->scheme.empty() && u->scheme.find(':') == std::string::npos);
  for (const auto& [k, v] : u->query) {
    FUZZ_CHECK(!k.empty());
    auto i = u->get_int(k, 0, -1000, 1000);
    if (i) FUZZ_CHECK(*i >= -1000 && *i <= 1000);
    auto d = u->get_double(k, 0, 0, 1000);
    if (d) FUZZ_CHECK(*d >= 0 && *d <= 1000);
  }
  (void)u->check_keys({"fps", "loop", "pace", "width", "height", "format"});
  return 0;
}
