#include "json_check.h"

#include <fcntl.h>
#include <unistd.h>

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

hal::JsonFields Checker::fields() {
  return hal::JsonFields([this](const std::string& path, std::string message) { add(path, std::move(message)); });
}

bool Checker::object(const json& j, const std::string& path, std::initializer_list<std::string_view> allowed) {
  hal::JsonFields f = fields();
  if (!f.is_object(j, path)) return false;
  f.unknown_fields(j, path, std::vector<std::string_view>(allowed));
  return true;
}

bool Checker::require(const json& obj, const std::string& path, std::string_view key) {
  if (obj.is_object() && obj.contains(key)) return true;
  add(join_path(path, key), "required field is missing");
  return false;
}

// Absent (or `obj` not an object, reported by whoever checked it): nullptr, and the fallback applies.
static const json* field(const json& obj, std::string_view key) {
  if (!obj.is_object()) return nullptr;
  auto it = obj.find(key);
  return it == obj.end() ? nullptr : &*it;
}

bool Checker::get_bool(const json& obj, const std::string& path, std::string_view key, bool fallback) {
  const json* v = field(obj, key);
  return v ? fields().as_bool(*v, join_path(path, key)).value_or(fallback) : fallback;
}

std::optional<int64_t> Checker::as_int(const json& v, const std::string& path, int64_t lo, int64_t hi) {
  return fields().as_int(v, path, lo, hi);
}

int64_t Checker::get_int(const json& obj, const std::string& path, std::string_view key, int64_t fallback,
                         int64_t lo, int64_t hi) {
  const json* v = field(obj, key);
  return v ? fields().as_int(*v, join_path(path, key), lo, hi).value_or(fallback) : fallback;
}

double Checker::get_number(const json& obj, const std::string& path, std::string_view key, double fallback,
                           double lo, double hi) {
  const json* v = field(obj, key);
  return v ? fields().as_number(*v, join_path(path, key), lo, hi).value_or(fallback) : fallback;
}

std::string Checker::get_string(const json& obj, const std::string& path, std::string_view key,
                                std::string fallback, bool allow_empty) {
  const json* v = field(obj, key);
  return v ? fields().as_string(*v, join_path(path, key), allow_empty).value_or(fallback) : fallback;
}

std::string Checker::get_enum(const json& obj, const std::string& path, std::string_view key, std::string fallback,
                              std::initializer_list<std::string_view> choices) {
  const json* v = field(obj, key);
  return v ? fields().as_enum(*v, join_path(path, key), std::vector<std::string_view>(choices)).value_or(fallback)
           : fallback;
}

std::string Checker::get_optional_string(const json& obj, const std::string& path, std::string_view key) {
  const json* v = field(obj, key);
  if (v && v->is_null()) return "";
  return get_string(obj, path, key, "");
}

}  // namespace facet::firmware::detail
