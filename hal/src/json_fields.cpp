#include "facet/hal/json_fields.h"

#include <cmath>
#include <cstdio>

namespace facet::hal {

using nlohmann::json;

std::string join_path(const std::string& parent, std::string_view key) {
  return parent.empty() ? std::string(key) : parent + "." + std::string(key);
}

std::string describe_json(const json& v) {
  if (v.is_object()) return "an object";
  if (v.is_array()) return "an array";
  std::string s = v.dump();
  if (s.size() > 40) s = s.substr(0, 37) + "...";
  return s;
}

namespace {

std::string join_choices(const std::vector<std::string_view>& items) {
  std::string list;
  for (auto c : items) list += (list.empty() ? "" : ", ") + std::string(c);
  return list;
}

std::string int_range(int64_t lo, int64_t hi) { return "[" + std::to_string(lo) + ", " + std::to_string(hi) + "]"; }

}  // namespace

std::optional<int64_t> JsonFields::as_int(const json& v, const std::string& path, int64_t lo, int64_t hi) const {
  int64_t x = 0;
  if (v.is_number_integer()) {
    // Unsigned values beyond int64 are outside every range accepted.
    if (v.is_number_unsigned() && v.get<uint64_t>() > uint64_t(INT64_MAX)) {
      report(path, v.dump() + " is out of range " + int_range(lo, hi));
      return std::nullopt;
    }
    x = v.get<int64_t>();
  } else if (v.is_number_float() && std::isfinite(v.get<double>()) && std::floor(v.get<double>()) == v.get<double>() &&
             std::fabs(v.get<double>()) < 9e15) {
    x = int64_t(v.get<double>());
  } else {
    report(path, "expected an integer, got " + describe_json(v));
    return std::nullopt;
  }
  if (x < lo || x > hi) {
    report(path, std::to_string(x) + " is out of range " + int_range(lo, hi));
    return std::nullopt;
  }
  return x;
}

std::optional<double> JsonFields::as_number(const json& v, const std::string& path, double lo, double hi) const {
  if (!v.is_number()) {
    report(path, "expected a number, got " + describe_json(v));
    return std::nullopt;
  }
  const double x = v.get<double>();
  if (!std::isfinite(x) || x < lo || x > hi) {
    char buf[128];
    std::snprintf(buf, sizeof buf, "%g is out of range [%g, %g]", x, lo, hi);
    report(path, buf);
    return std::nullopt;
  }
  return x;
}

std::optional<bool> JsonFields::as_bool(const json& v, const std::string& path) const {
  if (!v.is_boolean()) {
    report(path, "expected true or false, got " + describe_json(v));
    return std::nullopt;
  }
  return v.get<bool>();
}

std::optional<std::string> JsonFields::as_string(const json& v, const std::string& path, bool allow_empty) const {
  if (!v.is_string()) {
    report(path, "expected a string, got " + describe_json(v));
    return std::nullopt;
  }
  std::string s = v.get<std::string>();
  if (!allow_empty && s.empty()) {
    report(path, "must not be empty");
    return std::nullopt;
  }
  return s;
}

std::optional<std::string> JsonFields::as_enum(const json& v, const std::string& path,
                                               const std::vector<std::string_view>& choices) const {
  if (!v.is_string()) {
    report(path, "expected one of " + join_choices(choices) + ", got " + describe_json(v));
    return std::nullopt;
  }
  std::string s = v.get<std::string>();
  for (auto c : choices) {
    if (c == s) return s;
  }
  report(path, "'" + s + "' is not one of " + join_choices(choices));
  return std::nullopt;
}

bool JsonFields::is_object(const json& v, const std::string& path) const {
  if (v.is_object()) return true;
  report(path, "expected an object, got " + describe_json(v));
  return false;
}

void JsonFields::unknown_fields(const json& obj, const std::string& path, const std::vector<std::string_view>& known) const {
  if (!obj.is_object()) return;
  for (auto it = obj.begin(); it != obj.end(); ++it) {
    bool ok = false;
    for (auto k : known) ok = ok || k == it.key();
    if (!ok) report(join_path(path, it.key()), "unknown field (known here: " + join_choices(known) + ")");
  }
}

}  // namespace facet::hal
