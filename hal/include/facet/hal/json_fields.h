#pragma once
// Typed, range-checked reading of JSON values, shared by the config and board validators (which
// list every issue of a file) and the sinks' option readers (which stop at the first error).
// Each check reports a problem through the caller's `Report` (the field's dotted path and what is
// wrong, e.g. "sinks.vmc.port", "70000 is out of range [1, 65535]") and returns nullopt, so the
// wording of every message is the same whichever layer reads the field.
// Not thread-safe: one reader per document being read.

#include <nlohmann/json.hpp>

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace facet::hal {

// "a.b" from "a" and "b"; "b" when the parent is "" (the document's top level).
std::string join_path(const std::string& parent, std::string_view key);
// A value as a message shows it: scalars as JSON text (cut to 40 characters), "an object", "an array".
std::string describe_json(const nlohmann::json& v);

class JsonFields {
 public:
  using Report = std::function<void(const std::string& path, std::string message)>;
  explicit JsonFields(Report report) : report_(std::move(report)) {}

  void report(const std::string& path, std::string message) const { report_(path, std::move(message)); }

  // A whole number in [lo, hi]; 5.0 is accepted as 5 (JSON writers do that), 5.5 is not.
  std::optional<int64_t> as_int(const nlohmann::json& v, const std::string& path, int64_t lo, int64_t hi) const;
  // A finite number in [lo, hi].
  std::optional<double> as_number(const nlohmann::json& v, const std::string& path, double lo, double hi) const;
  std::optional<bool> as_bool(const nlohmann::json& v, const std::string& path) const;
  std::optional<std::string> as_string(const nlohmann::json& v, const std::string& path, bool allow_empty = true) const;
  // One of `choices`; the message lists them.
  std::optional<std::string> as_enum(const nlohmann::json& v, const std::string& path,
                                     const std::vector<std::string_view>& choices) const;
  // True when `v` is an object; otherwise reports "expected an object, got …".
  bool is_object(const nlohmann::json& v, const std::string& path) const;
  // Reports every key of object `obj` (at `path`) that `known` does not list, naming the known ones.
  void unknown_fields(const nlohmann::json& obj, const std::string& path,
                      const std::vector<std::string_view>& known) const;

 private:
  Report report_;
};

}  // namespace facet::hal
