#pragma once
// Private: the config and board validators' schema checker over nlohmann::json: hal::JsonFields
// (the same checks and messages as the sinks' options) in its "every issue" mode. Every getter
// reports a problem into the Issues list (naming the field path) and returns the fallback, so one
// pass collects ALL problems of a file instead of stopping at the first.

#include <nlohmann/json.hpp>

#include <cstdint>
#include <initializer_list>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "facet/firmware/issues.h"
#include "facet/hal/error.h"
#include "facet/hal/json_fields.h"

namespace facet::firmware::detail {

using nlohmann::json;

using hal::join_path;

// Bounds on what a config or board file may be: bytes, nesting of objects/arrays, issues listed.
inline constexpr size_t kMaxJsonBytes = size_t(1) << 20;
inline constexpr int kMaxJsonDepth = 32;
inline constexpr size_t kMaxIssues = 100;

// Reads a whole file of at most kMaxJsonBytes (a larger one, or a device that never ends, is
// EFBIG; a FIFO or terminal with nothing to read is EAGAIN, never a wait); errors name the file.
Result<std::string> read_json_file(const std::string& path);

// Parses JSON text. Syntax errors, duplicate object keys (which nlohmann would silently collapse to
// the last value), NUL bytes (where nlohmann would stop reading), nesting deeper than kMaxJsonDepth
// and text larger than kMaxJsonBytes become issues; returns nullopt when the text is not usable.
std::optional<json> parse_json(const std::string& text, Issues& issues);

class Checker {
 public:
  explicit Checker(Issues& issues) : issues_(issues) {}

  // Records an issue; after kMaxIssues, one "not listed" line and then only the count grows.
  void add(const std::string& path, std::string message);
  size_t count() const { return issues_.size() + unlisted_; }

  // True when `j` is an object; reports every key not in `allowed` as unknown.
  bool object(const json& j, const std::string& path, std::initializer_list<std::string_view> allowed);
  // Reports `key` missing from `obj` when absent; true when present.
  bool require(const json& obj, const std::string& path, std::string_view key);

  // Optional scalar fields of object `obj` (at `path`): absent → fallback; wrong → issue + fallback.
  bool get_bool(const json& obj, const std::string& path, std::string_view key, bool fallback);
  int64_t get_int(const json& obj, const std::string& path, std::string_view key, int64_t fallback, int64_t lo,
                  int64_t hi);
  double get_number(const json& obj, const std::string& path, std::string_view key, double fallback, double lo,
                    double hi);
  std::string get_string(const json& obj, const std::string& path, std::string_view key, std::string fallback,
                         bool allow_empty = true);
  std::string get_enum(const json& obj, const std::string& path, std::string_view key, std::string fallback,
                       std::initializer_list<std::string_view> choices);
  // A string or null; null and absent give "".
  std::string get_optional_string(const json& obj, const std::string& path, std::string_view key);
  // An integer value itself (not a field).
  std::optional<int64_t> as_int(const json& j, const std::string& path, int64_t lo, int64_t hi);

 private:
  hal::JsonFields fields();
  Issues& issues_;
  size_t unlisted_ = 0;
};

}  // namespace facet::firmware::detail
