#include "options.h"

#include <arpa/inet.h>

#include <cmath>

namespace facet::output {

using nlohmann::json;

OptionReader::OptionReader(const json& options, std::string prefix)
    : options_(options), prefix_(std::move(prefix)) {
  if (!options_.is_null() && !options_.is_object()) {
    has_error_ = true;
    first_ = Error(EINVAL, prefix_ + ": options must be a JSON object, not " +
                               std::string(options_.type_name()));
  }
}

void OptionReader::error(const std::string& key, const std::string& what) {
  if (has_error_) return;
  has_error_ = true;
  first_ = Error(EINVAL, prefix_ + "." + key + ": " + what);
}

const json* OptionReader::find(const std::string& key) {
  known_.insert(key);
  if (!options_.is_object()) return nullptr;
  auto it = options_.find(key);
  if (it == options_.end()) return nullptr;
  return &*it;
}

int64_t OptionReader::get_int(const std::string& key, int64_t def, int64_t min, int64_t max) {
  const json* v = find(key);
  if (!v) return def;
  if (!v->is_number_integer()) {
    // 5.0 is accepted as 5 (JSON writers do that); 5.5 is not.
    if (v->is_number_float() && std::isfinite(v->get<double>()) &&
        std::floor(v->get<double>()) == v->get<double>() && std::fabs(v->get<double>()) < 9e15) {
      int64_t n = int64_t(v->get<double>());
      if (n < min || n > max) {
        error(key, std::to_string(n) + " is out of range [" + std::to_string(min) + ", " +
                       std::to_string(max) + "]");
        return def;
      }
      return n;
    }
    error(key, "must be an integer, not " + v->dump());
    return def;
  }
  // Unsigned values beyond int64 range are out of every range we accept.
  if (v->is_number_unsigned() && v->get<uint64_t>() > uint64_t(INT64_MAX)) {
    error(key, v->dump() + " is out of range [" + std::to_string(min) + ", " +
                   std::to_string(max) + "]");
    return def;
  }
  int64_t n = v->get<int64_t>();
  if (n < min || n > max) {
    error(key, std::to_string(n) + " is out of range [" + std::to_string(min) + ", " +
                   std::to_string(max) + "]");
    return def;
  }
  return n;
}

double OptionReader::get_double(const std::string& key, double def, double min, double max) {
  const json* v = find(key);
  if (!v) return def;
  if (!v->is_number()) {
    error(key, "must be a number, not " + v->dump());
    return def;
  }
  double d = v->get<double>();
  if (!std::isfinite(d) || d < min || d > max) {
    json lo = min, hi = max;
    error(key, v->dump() + " is out of range [" + lo.dump() + ", " + hi.dump() + "]");
    return def;
  }
  return d;
}

bool OptionReader::get_bool(const std::string& key, bool def) {
  const json* v = find(key);
  if (!v) return def;
  if (!v->is_boolean()) {
    error(key, "must be true or false, not " + v->dump());
    return def;
  }
  return v->get<bool>();
}

std::string OptionReader::get_string(const std::string& key, const std::string& def,
                                     bool allow_empty) {
  const json* v = find(key);
  if (!v) return def;
  if (!v->is_string()) {
    error(key, "must be a string, not " + v->dump());
    return def;
  }
  std::string s = v->get<std::string>();
  if (!allow_empty && s.empty()) {
    error(key, "must not be empty");
    return def;
  }
  return s;
}

std::string OptionReader::get_enum(const std::string& key, const std::string& def,
                                   const std::vector<std::string>& choices) {
  std::string s = get_string(key, def);
  for (const auto& c : choices)
    if (c == s) return s;
  std::string list;
  for (const auto& c : choices) list += (list.empty() ? "" : ", ") + ("\"" + c + "\"");
  error(key, "\"" + s + "\" is not one of " + list);
  return def;
}

std::string OptionReader::get_ipv4(const std::string& key, const std::string& def,
                                   bool allow_empty) {
  std::string s = get_string(key, def);
  if (s.empty() && allow_empty) return s;
  in_addr a{};
  if (inet_pton(AF_INET, s.c_str(), &a) != 1) {
    error(key, "\"" + s + "\" is not a dotted IPv4 address");
    return def;
  }
  return s;
}

Result<void> OptionReader::finish() {
  if (has_error_) return unexpected<Error>(first_);
  if (options_.is_object()) {
    for (auto it = options_.begin(); it != options_.end(); ++it) {
      if (!known_.count(it.key())) {
        std::string list;
        for (const auto& k : known_) list += (list.empty() ? "" : ", ") + k;
        return fail(EINVAL, prefix_ + "." + it.key() + ": unknown field (known: " + list + ")");
      }
    }
  }
  return {};
}

}  // namespace facet::output
