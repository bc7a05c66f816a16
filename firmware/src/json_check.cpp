#include "json_check.h"

#include <fcntl.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <set>

namespace facet::firmware {

Error issues_error(const std::string& what, const Issues& issues) {
  std::string msg = what;
  for (size_t i = 0; i < issues.size(); ++i) msg += (i == 0 ? ": " : "; ") + issues[i].to_string();
  return Error(EINVAL, msg);
}

}  // namespace facet::firmware

namespace facet::firmware::detail {

std::string join_path(const std::string& parent, std::string_view key) {
  return parent.empty() ? std::string(key) : parent + "." + std::string(key);
}

std::string json_type_name(const json& j) {
  if (j.is_number_integer()) return "an integer";
  if (j.is_number()) return "a number";
  if (j.is_string()) return "a string";
  if (j.is_boolean()) return "a boolean";
  if (j.is_null()) return "null";
  if (j.is_array()) return "an array";
  return "an object";
}

Result<std::string> read_json_file(const std::string& path) {
  int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);  // a FIFO or a TTY: EAGAIN, not a hang
  if (fd < 0) return fail(errno, "cannot read '" + path + "': " + std::strerror(errno));
  std::string text;
  char buf[16384];
  for (;;) {
    ssize_t n = ::read(fd, buf, sizeof buf);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      int e = errno;
      ::close(fd);
      return fail(e, "cannot read '" + path + "': " + std::strerror(e));
    }
    if (n == 0) break;
    if (text.size() + size_t(n) > kMaxJsonBytes) {
      ::close(fd);
      return fail(EFBIG, "'" + path + "' is larger than " + std::to_string(kMaxJsonBytes) + " bytes");
    }
    text.append(buf, size_t(n));
  }
  ::close(fd);
  return text;
}

std::optional<json> parse_json(const std::string& text, Issues& issues) {
  if (text.size() > kMaxJsonBytes) {
    issues.push_back({"", "larger than " + std::to_string(kMaxJsonBytes) + " bytes"});
    return std::nullopt;
  }
  if (size_t nul = text.find('\0'); nul != std::string::npos) {
    issues.push_back({"", "not valid JSON: a NUL byte at offset " + std::to_string(nul)});
    return std::nullopt;
  }
  bool too_deep = false;
  // Track the keys of each open object to report duplicates (JSON allows them; we do not).
  std::vector<std::set<std::string>> open;
  std::vector<std::string> path;  // key path of the open objects, for the message
  std::string pending_key;
  auto cb = [&](int depth, json::parse_event_t ev, json& parsed) {
    if ((ev == json::parse_event_t::object_start || ev == json::parse_event_t::array_start) &&
        depth >= kMaxJsonDepth) {
      // Discarded, not built: nothing deeper than the bound reaches the (recursive) json copies.
      if (!too_deep) issues.push_back({"", "nested deeper than " + std::to_string(kMaxJsonDepth) + " levels"});
      too_deep = true;
      return false;
    }
    if (too_deep) return false;
    switch (ev) {
      case json::parse_event_t::object_start:
        open.emplace_back();
        path.push_back(pending_key);
        pending_key.clear();
        break;
      case json::parse_event_t::object_end:
        if (!open.empty()) open.pop_back();
        if (!path.empty()) path.pop_back();
        break;
      case json::parse_event_t::array_start:
        path.push_back(pending_key);
        pending_key.clear();
        break;
      case json::parse_event_t::array_end:
        if (!path.empty()) path.pop_back();
        break;
      case json::parse_event_t::key: {
        std::string k = parsed.get<std::string>();
        if (!open.empty() && !open.back().insert(k).second) {
          std::string p;
          for (const auto& s : path) {
            if (!s.empty()) p = join_path(p, s);
          }
          if (issues.size() < kMaxIssues) issues.push_back({join_path(p, k), "duplicate key"});
        }
        pending_key = k;
        break;
      }
      case json::parse_event_t::value:
        pending_key.clear();
        break;
    }
    return true;
  };
  try {
    json j = json::parse(text, cb, /*allow_exceptions=*/true, /*ignore_comments=*/false);
    if (too_deep) return std::nullopt;
    return j;
  } catch (const json::exception& e) {  // third-party boundary: nlohmann reports syntax errors by throwing
    std::string what = e.what();
    // "[json.exception.parse_error.101] parse error at line 3, column 5: ..." → keep the useful part.
    auto pos = what.find("] ");
    issues.push_back({"", "not valid JSON: " + (pos == std::string::npos ? what : what.substr(pos + 2))});
    return std::nullopt;
  }
}

void Checker::add(const std::string& path, std::string message) {
  if (issues_.size() < kMaxIssues) {
    issues_.push_back({path, std::move(message)});
  } else {
    if (unlisted_ == 0) issues_.push_back({"", "further issues not listed"});
    ++unlisted_;
  }
}

bool Checker::object(const json& j, const std::string& path, std::initializer_list<std::string_view> allowed) {
  if (!j.is_object()) {
    add(path, "expected an object, got " + json_type_name(j));
    return false;
  }
  for (auto it = j.begin(); it != j.end(); ++it) {
    bool ok = false;
    for (auto a : allowed) ok = ok || a == it.key();
    if (!ok) {
      std::string known;
      for (auto a : allowed) known += (known.empty() ? "" : ", ") + std::string(a);
      add(join_path(path, it.key()), "unknown field (known here: " + known + ")");
    }
  }
  return true;
}

bool Checker::require(const json& obj, const std::string& path, std::string_view key) {
  if (obj.is_object() && obj.contains(key)) return true;
  add(join_path(path, key), "required field is missing");
  return false;
}

bool Checker::get_bool(const json& obj, const std::string& path, std::string_view key, bool fallback) {
  if (!obj.is_object() || !obj.contains(key)) return fallback;
  const json& v = obj.at(std::string(key));
  if (!v.is_boolean()) {
    add(join_path(path, key), "expected true or false, got " + json_type_name(v));
    return fallback;
  }
  return v.get<bool>();
}

std::optional<int64_t> Checker::as_int(const json& v, const std::string& path, int64_t lo, int64_t hi) {
  int64_t x = 0;
  if (v.is_number_integer()) {
    if (v.is_number_unsigned() && v.get<uint64_t>() > uint64_t(INT64_MAX)) {
      add(path, v.dump() + " is out of range [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
      return std::nullopt;
    }
    x = v.get<int64_t>();
  } else if (v.is_number_float() && std::floor(v.get<double>()) == v.get<double>() &&
             std::fabs(v.get<double>()) < 9e15) {
    x = int64_t(v.get<double>());  // 3.0 is an integer; 3.5 is not
  } else {
    add(path, "expected an integer, got " + (v.is_number() ? v.dump() : json_type_name(v)));
    return std::nullopt;
  }
  if (x < lo || x > hi) {
    add(path, std::to_string(x) + " is out of range [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
    return std::nullopt;
  }
  return x;
}

int64_t Checker::get_int(const json& obj, const std::string& path, std::string_view key, int64_t fallback,
                         int64_t lo, int64_t hi) {
  if (!obj.is_object() || !obj.contains(key)) return fallback;
  return as_int(obj.at(std::string(key)), join_path(path, key), lo, hi).value_or(fallback);
}

double Checker::get_number(const json& obj, const std::string& path, std::string_view key, double fallback,
                           double lo, double hi) {
  if (!obj.is_object() || !obj.contains(key)) return fallback;
  const json& v = obj.at(std::string(key));
  if (!v.is_number()) {
    add(join_path(path, key), "expected a number, got " + json_type_name(v));
    return fallback;
  }
  double x = v.get<double>();
  if (!std::isfinite(x) || x < lo || x > hi) {
    char buf[128];
    std::snprintf(buf, sizeof buf, "%g is out of range [%g, %g]", x, lo, hi);
    add(join_path(path, key), buf);
    return fallback;
  }
  return x;
}

std::string Checker::get_string(const json& obj, const std::string& path, std::string_view key,
                                std::string fallback, bool allow_empty) {
  if (!obj.is_object() || !obj.contains(key)) return fallback;
  const json& v = obj.at(std::string(key));
  if (!v.is_string()) {
    add(join_path(path, key), "expected a string, got " + json_type_name(v));
    return fallback;
  }
  std::string s = v.get<std::string>();
  if (!allow_empty && s.empty()) {
    add(join_path(path, key), "must not be empty");
    return fallback;
  }
  return s;
}

std::string Checker::get_enum(const json& obj, const std::string& path, std::string_view key, std::string fallback,
                              std::initializer_list<std::string_view> choices) {
  if (!obj.is_object() || !obj.contains(key)) return fallback;
  const json& v = obj.at(std::string(key));
  std::string list;
  for (auto c : choices) list += (list.empty() ? "" : ", ") + std::string(c);
  if (!v.is_string()) {
    add(join_path(path, key), "expected one of " + list + ", got " + json_type_name(v));
    return fallback;
  }
  std::string s = v.get<std::string>();
  for (auto c : choices) {
    if (c == s) return s;
  }
  add(join_path(path, key), "'" + s + "' is not one of " + list);
  return fallback;
}

std::string Checker::get_optional_string(const json& obj, const std::string& path, std::string_view key) {
  if (obj.is_object() && obj.contains(key) && obj.at(std::string(key)).is_null()) return "";
  return get_string(obj, path, key, "");
}

}  // namespace facet::firmware::detail
