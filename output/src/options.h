#pragma once
// OptionReader: typed, range-checked reading of one sink's JSON options (private to output/):
// hal::JsonFields (the same checks and messages as the config validator) in its "first error" mode.
//
// Every getter records the first error it meets, naming the field with the reader's prefix
// ("sinks.vmc.port: 70000 is out of range [1, 65535]"); finish() then rejects any field no getter
// asked for and returns that first error. Usage:
//   OptionReader r(options, "sinks.vmc");
//   int port = r.get_int("port", 39539, 1, 65535);
//   if (auto e = r.finish(); !e) return unexpected(e.error());
// Not thread-safe; lives for one create_sink() call.

#include <nlohmann/json.hpp>

#include <cstdint>
#include <set>
#include <string>
#include <vector>

#include "facet/hal/error.h"
#include "facet/hal/json_fields.h"

namespace facet::output {

class OptionReader {
 public:
  OptionReader(const nlohmann::json& options, std::string prefix);

  int64_t get_int(const std::string& key, int64_t def, int64_t min, int64_t max);
  double get_double(const std::string& key, double def, double min, double max);
  bool get_bool(const std::string& key, bool def);
  std::string get_string(const std::string& key, const std::string& def, bool allow_empty = true);
  // One of `choices`; the error lists them.
  std::string get_enum(const std::string& key, const std::string& def,
                       const std::vector<std::string>& choices);
  // A dotted IPv4 address ("127.0.0.1").
  std::string get_ipv4(const std::string& key, const std::string& def, bool allow_empty = false);

  // Records an error about `key` found by the caller (cross-field checks).
  void error(const std::string& key, const std::string& what);
  const std::string& prefix() const { return prefix_; }

  // The first error, or an error for the first unknown field; success otherwise.
  Result<void> finish();

 private:
  const nlohmann::json* find(const std::string& key);
  std::string path(const std::string& key) const;

  const nlohmann::json& options_;
  std::string prefix_;
  std::set<std::string> known_;
  bool has_error_ = false;
  Error first_;
  hal::JsonFields fields_;  // reports into first_; declared last (it refers to the members above)
};

}  // namespace facet::output
