#include "facet/hal/uri.h"

#include <cerrno>
#include <charconv>
#include <cstdlib>

namespace facet::hal {

Result<Uri> parse_uri(std::string_view text) {
  Uri u;
  auto colon = text.find(':');
  if (colon == std::string_view::npos || colon == 0) {
    return fail(EINVAL, "'" + std::string(text) + "': expected SCHEME:PATH (e.g. replay:clip.mp4)");
  }
  u.scheme = std::string(text.substr(0, colon));
  std::string_view rest = text.substr(colon + 1);
  auto q = rest.find('?');
  u.path = std::string(rest.substr(0, q));
  if (q != std::string_view::npos) {
    std::string_view query = rest.substr(q + 1);
    while (!query.empty()) {
      auto amp = query.find('&');
      std::string_view item = query.substr(0, amp);
      query = amp == std::string_view::npos ? std::string_view() : query.substr(amp + 1);
      if (item.empty()) continue;
      auto eq = item.find('=');
      std::string key(item.substr(0, eq));
      std::string value = eq == std::string_view::npos ? std::string() : std::string(item.substr(eq + 1));
      if (key.empty()) return fail(EINVAL, "'" + std::string(text) + "': empty option name");
      if (u.query.count(key)) return fail(EINVAL, "'" + std::string(text) + "': option '" + key + "' given twice");
      u.query.emplace(std::move(key), std::move(value));
    }
  }
  return u;
}

std::string Uri::get(const std::string& key, const std::string& fallback) const {
  auto it = query.find(key);
  return it == query.end() ? fallback : it->second;
}

Result<long> Uri::get_int(const std::string& key, long fallback, long lo, long hi) const {
  auto it = query.find(key);
  if (it == query.end()) return fallback;
  const std::string& s = it->second;
  long v = 0;
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || p != s.data() + s.size() || s.empty()) {
    return fail(EINVAL, "option '" + key + "=" + s + "': not an integer");
  }
  if (v < lo || v > hi) {
    return fail(ERANGE, "option '" + key + "=" + s + "': out of range [" + std::to_string(lo) + ", " +
                            std::to_string(hi) + "]");
  }
  return v;
}

Result<double> Uri::get_double(const std::string& key, double fallback, double lo, double hi) const {
  auto it = query.find(key);
  if (it == query.end()) return fallback;
  const std::string& s = it->second;
  char* end = nullptr;
  errno = 0;
  double v = std::strtod(s.c_str(), &end);
  if (s.empty() || end != s.c_str() + s.size() || errno != 0 || !(v == v)) {
    return fail(EINVAL, "option '" + key + "=" + s + "': not a number");
  }
  if (v < lo || v > hi) {
    return fail(ERANGE, "option '" + key + "=" + s + "': out of range [" + std::to_string(lo) + ", " +
                            std::to_string(hi) + "]");
  }
  return v;
}

Result<void> Uri::check_keys(std::initializer_list<std::string_view> allowed) const {
  for (const auto& [k, v] : query) {
    bool ok = false;
    for (auto a : allowed) ok = ok || a == k;
    if (!ok) {
      std::string list;
      for (auto a : allowed) list += (list.empty() ? "" : ", ") + std::string(a);
      return fail(EINVAL, scheme + ": unknown option '" + k + "' (known: " + list + ")");
    }
  }
  return {};
}

}  // namespace facet::hal
