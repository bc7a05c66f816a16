#include "options.h"

#include <arpa/inet.h>


namespace facet::output {

using nlohmann::json;

OptionReader::OptionReader(const json& options, std::string prefix)
    : options_(options),
      prefix_(std::move(prefix)),
      fields_([this](const std::string& path, std::string message) {
        if (has_error_) return;
        has_error_ = true;
        first_ = Error(EINVAL, path + ": " + message);
      }) {
  if (!options_.is_null() && !options_.is_object()) {
    fields_.report(prefix_, "options must be a JSON object, not " + hal::describe_json(options_));
  }
}

void OptionReader::error(const std::string& key, const std::string& what) { fields_.report(path(key), what); }

std::string OptionReader::path(const std::string& key) const { return hal::join_path(prefix_, key); }

const json* OptionReader::find(const std::string& key) {
  known_.insert(key);
  if (!options_.is_object()) return nullptr;
  auto it = options_.find(key);
  if (it == options_.end()) return nullptr;
  return &*it;
}

int64_t OptionReader::get_int(const std::string& key, int64_t def, int64_t min, int64_t max) {
  const json* v = find(key);
  return v ? fields_.as_int(*v, path(key), min, max).value_or(def) : def;
}

double OptionReader::get_double(const std::string& key, double def, double min, double max) {
  const json* v = find(key);
  return v ? fields_.as_number(*v, path(key), min, max).value_or(def) : def;
}

bool OptionReader::get_bool(const std::string& key, bool def) {
  const json* v = find(key);
  return v ? fields_.as_bool(*v, path(key)).value_or(def) : def;
}

std::string OptionReader::get_string(const std::string& key, const std::string& def, bool allow_empty) {
  const json* v = find(key);
  return v ? fields_.as_string(*v, path(key), allow_empty).value_or(def) : def;
}

std::string OptionReader::get_enum(const std::string& key, const std::string& def,
                                   const std::vector<std::string>& choices) {
  const json* v = find(key);
  return v ? fields_.as_enum(*v, path(key), std::vector<std::string_view>(choices.begin(), choices.end())).value_or(def)
           : def;
}

std::string OptionReader::get_ipv4(const std::string& key, const std::string& def, bool allow_empty) {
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
  if (!has_error_) {
    fields_.unknown_fields(options_, prefix_, std::vector<std::string_view>(known_.begin(), known_.end()));
  }
  if (has_error_) return unexpected<Error>(first_);
  return {};
}

}  // namespace facet::output
