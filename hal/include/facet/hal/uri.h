#pragma once
// URI parsing for camera and sink addresses: "scheme:path?key=value&key2=value2".
// Values are kept as text; typed getters validate and name the offending key.

#include <map>
#include <string>
#include <string_view>

#include "facet/hal/error.h"

namespace facet::hal {

struct Uri {
  std::string scheme;
  std::string path;
  std::map<std::string, std::string> query;

  bool has(const std::string& key) const { return query.count(key) != 0; }
  // Integer option in [lo, hi], `fallback` when absent; EINVAL naming the key otherwise.
  Result<long> get_int(const std::string& key, long fallback, long lo, long hi) const;
  Result<double> get_double(const std::string& key, double fallback, double lo, double hi) const;
  std::string get(const std::string& key, const std::string& fallback) const;
  // EINVAL naming the first key not in `allowed` (so a typo is not silently ignored).
  Result<void> check_keys(std::initializer_list<std::string_view> allowed) const;
};

Result<Uri> parse_uri(std::string_view text);

}  // namespace facet::hal
