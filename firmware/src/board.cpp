#include "facet/firmware/board.h"

#include "facet/hal/data.h"

#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "facet/hal/uri.h"
#include "facet/facet_version.h"
#include "json_check.h"

namespace facet::firmware {

using detail::Checker;
using detail::join_path;
using nlohmann::json;
namespace fs = std::filesystem;

namespace {

// A bounded read (a board file, a device file or a serial node; a device that never ends stops).
std::optional<std::string> slurp(const std::string& path) {
  auto text = detail::read_json_file(path);
  if (!text) return std::nullopt;
  return std::move(*text);
}

std::string expand_root(std::string s, const std::string& root) {
  const std::string key = "{root}";
  for (size_t p = s.find(key); p != std::string::npos; p = s.find(key, p + root.size())) s.replace(p, key.size(), root);
  return s;
}

int hex_digit(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

std::optional<uint16_t> parse_usb_id(Checker& ck, const json& obj, const std::string& path, const char* key,
                                     uint16_t fallback) {
  if (!obj.contains(key)) return fallback;
  const json& v = obj[key];
  std::string s = v.is_string() ? v.get<std::string>() : "";
  bool ok = s.size() == 4;
  unsigned x = 0;
  for (char c : s) {
    int d = hex_digit(c);
    ok = ok && d >= 0;
    x = x * 16 + unsigned(d < 0 ? 0 : d);
  }
  if (!ok) {
    ck.add(join_path(path, key), "expected 4 hex digits as a string (e.g. \"1209\")");
    return std::nullopt;
  }
  return uint16_t(x);
}

void read_keys(Checker& ck, const json& arr, const std::string& path, std::vector<std::array<uint8_t, 32>>& out) {
  if (!arr.is_array()) {
    ck.add(path, "expected an array of 64-hex-digit ed25519 public keys, got " + hal::describe_json(arr));
    return;
  }
  for (size_t i = 0; i < arr.size(); ++i) {
    const std::string kp = path + "[" + std::to_string(i) + "]";
    std::string s = arr[i].is_string() ? arr[i].get<std::string>() : "";
    std::array<uint8_t, 32> key{};
    bool ok = s.size() == 64;
    for (size_t b = 0; ok && b < 32; ++b) {
      int hi = hex_digit(s[2 * b]), lo = hex_digit(s[2 * b + 1]);
      ok = hi >= 0 && lo >= 0;
      key[b] = uint8_t(hi * 16 + lo);
    }
    if (!ok) {
      ck.add(kp, "expected an ed25519 public key as 64 hex digits");
      continue;
    }
    out.push_back(key);
  }
}

// The per-unit device file: serial and trusted keys only.
void read_device_file(Checker& ck, const std::string& file, DeviceLayer& d) {
  auto text = slurp(file);
  if (!text) {
    ck.add("device.file", "cannot read '" + file + "'");
    return;
  }
  Issues parse_issues;
  auto doc = detail::parse_json(*text, parse_issues);
  for (auto& i : parse_issues) ck.add(join_path("device.file", i.path), i.message + " (in '" + file + "')");
  if (!doc) return;
  const std::string p = "device.file(" + file + ")";
  if (!ck.object(*doc, p, {"serial", "trusted_keys"})) return;
  d.serial = ck.get_string(*doc, p, "serial", d.serial, false);
  if (doc->contains("trusted_keys")) {
    d.trusted_keys.clear();
    read_keys(ck, (*doc)["trusted_keys"], p + ".trusted_keys", d.trusted_keys);
  }
}

void read_device(Checker& ck, const json& j, DeviceLayer& d) {
  const std::string p = "device";
  if (!ck.object(j, p, {"serial", "serial_file", "usb_vid", "usb_pid", "trusted_keys", "file"})) return;
  if (ck.require(j, p, "serial")) d.serial = ck.get_string(j, p, "serial", "", false);
  if (auto v = parse_usb_id(ck, j, p, "usb_vid", d.usb_vid)) d.usb_vid = *v;
  if (auto v = parse_usb_id(ck, j, p, "usb_pid", d.usb_pid)) d.usb_pid = *v;
  if (j.contains("trusted_keys")) read_keys(ck, j["trusted_keys"], p + ".trusted_keys", d.trusted_keys);
  // A serial the hardware reports (e.g. /proc/device-tree/serial-number) wins when readable.
  std::string sf = ck.get_optional_string(j, p, "serial_file");
  if (!sf.empty()) {
    if (sf[0] != '/') ck.add(p + ".serial_file", "must be an absolute path");
    if (auto s = slurp(sf)) {
      std::string t;
      for (char c : *s) {
        if (c > ' ' && c < 127) t += c;
      }
      if (!t.empty()) d.serial = t;
    }
  }
  std::string f = ck.get_optional_string(j, p, "file");
  if (!f.empty()) {
    if (f[0] != '/') {
      ck.add(p + ".file", "must be an absolute path");
    } else if (fs::exists(f)) {
      read_device_file(ck, f, d);
    }
  }
}

void check_abs_or_empty(Checker& ck, const std::string& path, const std::string& v) {
  if (!v.empty() && v[0] != '/') ck.add(path, "'" + v + "' must be an absolute path (or null)");
}

// camera.intrinsics: candidate URI (as written, "{root}" allowed) → {"hfov_deg", "sensor_aspect",
// "sensor"}. Run after the candidates are read: a key must name one of them.
void read_intrinsics(Checker& ck, const json& j, BoardProfile& b) {
  const std::string p = "camera.intrinsics";
  if (!j.is_object()) {
    ck.add(p, "expected an object of camera candidate → {hfov_deg, sensor_aspect}, got " + hal::describe_json(j));
    return;
  }
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string ip = join_path(p, it.key());
    const std::string uri = expand_root(it.key(), b.root);
    if (std::find(b.camera_candidates.begin(), b.camera_candidates.end(), uri) == b.camera_candidates.end()) {
      ck.add(ip, "not one of camera.candidates");
      continue;
    }
    const json& e = it.value();
    if (!ck.object(e, ip, {"hfov_deg", "sensor_aspect", "sensor"}) || !ck.require(e, ip, "hfov_deg")) continue;
    tracker::CameraIntrinsics c;
    c.hfov_deg = ck.get_number(e, ip, "hfov_deg", 0, 1, 179);
    c.sensor_aspect = ck.get_number(e, ip, "sensor_aspect", 0, 0, 10);
    ck.get_string(e, ip, "sensor", "");  // what the figures are of (documentation only)
    b.camera_intrinsics[uri] = c;
  }
}

}  // namespace

std::optional<BoardProfile> board_from_text(const std::string& text, const std::string& dir, Issues& issues) {
  size_t before = issues.size();
  auto doc = detail::parse_json(text, issues);
  if (!doc) return std::nullopt;
  Checker ck(issues);
  BoardProfile b;
  b.dir = fs::absolute(dir).lexically_normal().string();
  if (!b.dir.empty() && b.dir.back() == '/') b.dir.pop_back();
  b.root = fs::path(b.dir).parent_path().parent_path().string();
  const json& j = *doc;
  if (!ck.object(j, "", {"schema_version", "name", "description", "arch", "camera", "usb", "display", "leds",
                         "update", "config", "device"})) {
    return std::nullopt;
  }
  if (ck.require(j, "", "schema_version")) {
    ck.get_int(j, "", "schema_version", kBoardSchemaVersion, kBoardSchemaVersion, kBoardSchemaVersion);
  }
  if (ck.require(j, "", "name")) {
    b.name = ck.get_string(j, "", "name", "", false);
    std::string folder = fs::path(b.dir).filename().string();
    if (!b.name.empty() && b.name != folder) ck.add("name", "'" + b.name + "' does not match its folder '" + folder + "'");
  }
  b.description = ck.get_string(j, "", "description", "");
  b.arch = ck.get_enum(j, "", "arch", "any", {"x86_64", "aarch64", "any"});

  if (ck.require(j, "", "camera") && ck.object(j["camera"], "camera", {"candidates", "intrinsics"}) &&
      ck.require(j["camera"], "camera", "candidates")) {
    const json& c = j["camera"]["candidates"];
    if (!c.is_array() || c.empty()) {
      ck.add("camera.candidates", "expected a non-empty array of camera URIs");
    } else {
      for (size_t i = 0; i < c.size(); ++i) {
        const std::string cp = "camera.candidates[" + std::to_string(i) + "]";
        if (!c[i].is_string()) {
          ck.add(cp, "expected a camera URI string, got " + hal::describe_json(c[i]));
          continue;
        }
        std::string uri = expand_root(c[i].get<std::string>(), b.root);
        auto u = hal::parse_uri(uri);
        if (!u) {
          ck.add(cp, u.error().message);
        } else if (u->scheme != "v4l2" && u->scheme != "replay" && u->scheme != "libcamera") {
          ck.add(cp, "unknown camera scheme '" + u->scheme + "' (known: v4l2, libcamera, replay)");
        } else {
          b.camera_candidates.push_back(uri);
        }
      }
    }
    if (j["camera"].contains("intrinsics")) read_intrinsics(ck, j["camera"]["intrinsics"], b);
  }
  if (j.contains("usb") && ck.object(j["usb"], "usb", {"udc"})) b.udc = ck.get_optional_string(j["usb"], "usb", "udc");
  if (j.contains("display") && ck.object(j["display"], "display", {"drm_card", "connector"})) {
    b.drm_card = ck.get_optional_string(j["display"], "display", "drm_card");
    if (b.drm_card != "auto") check_abs_or_empty(ck, "display.drm_card", b.drm_card);
    b.drm_connector = ck.get_optional_string(j["display"], "display", "connector");
  }
  if (j.contains("leds")) {
    const json& l = j["leds"];
    if (!l.is_object()) {
      ck.add("leds", "expected an object of role → sysfs LED folder, got " + hal::describe_json(l));
    } else {
      for (auto it = l.begin(); it != l.end(); ++it) {
        if (it.key() != "status" && it.key() != "error" && it.key() != "activity") {
          ck.add(join_path("leds", it.key()), "unknown LED role (known: status, error, activity)");
          continue;
        }
        std::string v = ck.get_string(l, "leds", it.key(), "", false);
        if (!v.empty() && v.rfind("/sys/class/leds/", 0) != 0) {
          ck.add(join_path("leds", it.key()), "'" + v + "' is not under /sys/class/leds/");
        } else if (!v.empty()) {
          b.leds[it.key()] = v;
        }
      }
    }
  }
  if (j.contains("update") && !j["update"].is_null()) {
    const json& u = j["update"];
    if (ck.object(u, "update", {"slot_a", "slot_b", "boot_state", "allow_downgrade", "trial_boots", "healthy_after_s"})) {
      UpdateSlots s;
      for (auto* k : {"slot_a", "slot_b", "boot_state"}) ck.require(u, "update", k);
      s.slot_a = expand_root(ck.get_string(u, "update", "slot_a", "", false), b.root);
      s.slot_b = expand_root(ck.get_string(u, "update", "slot_b", "", false), b.root);
      s.boot_state = expand_root(ck.get_string(u, "update", "boot_state", "", false), b.root);
      s.allow_downgrade = ck.get_bool(u, "update", "allow_downgrade", false);
      s.trial_boots = int(ck.get_int(u, "update", "trial_boots", 3, 1, 255));
      s.healthy_after_s = int(ck.get_int(u, "update", "healthy_after_s", 30, 1, 3600));
      check_abs_or_empty(ck, "update.slot_a", s.slot_a);
      check_abs_or_empty(ck, "update.slot_b", s.slot_b);
      check_abs_or_empty(ck, "update.boot_state", s.boot_state);
      if (!s.slot_a.empty() && s.slot_a == s.slot_b) ck.add("update.slot_b", "must differ from slot_a");
      b.update = s;
    }
  }
  if (ck.require(j, "", "config") && ck.object(j["config"], "config", {"default", "user"})) {
    const json& c = j["config"];
    if (ck.require(c, "config", "default")) {
      std::string d = ck.get_string(c, "config", "default", "", false);
      if (!d.empty()) {
        b.default_config = fs::path(d).is_absolute() ? d : (fs::path(b.dir) / d).string();
        if (!fs::exists(b.default_config)) ck.add("config.default", "'" + b.default_config + "' does not exist");
      }
    }
    b.user_config = expand_root(ck.get_optional_string(c, "config", "user"), b.root);
    check_abs_or_empty(ck, "config.user", b.user_config);
  }
  if (ck.require(j, "", "device")) read_device(ck, j["device"], b.device);
  if (issues.size() != before) return std::nullopt;
  return b;
}

Result<BoardProfile> load_board(const std::string& dir) {
  const std::string file = (fs::path(dir) / "board.json").string();
  auto text = slurp(file);
  if (!text) return fail(ENOENT, "board profile '" + file + "' cannot be read");
  Issues issues;
  auto b = board_from_text(*text, dir, issues);
  if (!b) return unexpected<Error>(issues_error("board profile '" + file + "'", issues));
  return std::move(*b);
}

Result<std::string> find_board_dir(const std::string& name, const std::string& board_dir) {
  if (name.empty() || name.find('/') != std::string::npos || name[0] == '.') {
    return fail(EINVAL, "board name '" + name + "' is not a plain folder name");
  }
  std::vector<std::string> tried;
  auto probe = [&](const fs::path& base) -> std::optional<std::string> {
    fs::path d = (base / name).lexically_normal();
    tried.push_back(d.string());
    std::error_code ec;
    // Canonical: the build tree's share/facet/boards is a link into the source tree, and {root}
    // (board.cpp expand_root) is the folder above the profile's real folder.
    if (fs::exists(d / "board.json", ec)) return fs::canonical(d, ec).string();
    return std::nullopt;
  };
  if (!board_dir.empty()) {
    if (auto d = probe(board_dir)) return *d;
    return fail(ENOENT, "no board.json for board '" + name + "' in '" + tried.back() + "'");
  }
  if (const char* env = std::getenv("FACET_BOARD_DIR"); env && *env) {
    if (auto d = probe(env)) return *d;
  }
  if (const std::string share = hal::share_dir(); !share.empty()) {
    if (auto d = probe(fs::path(share) / "boards")) return *d;
  }
  std::string list;
  for (const auto& t : tried) list += (list.empty() ? "" : ", ") + t;
  return fail(ENOENT, "no board.json for board '" + name + "' (tried " + list + "; use --board-dir)");
}

tracker::CameraIntrinsics board_camera_intrinsics(const BoardProfile& board, const std::string& uri) {
  auto it = board.camera_intrinsics.find(uri);
  return it == board.camera_intrinsics.end() ? tracker::CameraIntrinsics{} : it->second;
}

Result<std::string> pick_camera(const BoardProfile& board) {
  std::string list;
  for (const auto& c : board.camera_candidates) {
    auto u = hal::parse_uri(c);
    if (!u) continue;
    list += (list.empty() ? "" : ", ") + c;
    if (u->scheme == "libcamera") return c;  // enumerated by libcamera itself at open
    std::error_code ec;
    if (!u->path.empty() && fs::exists(u->path, ec)) return c;
  }
  return fail(ENODEV, "board '" + board.name + "': none of its cameras is present (" + list + ")");
}

}  // namespace facet::firmware
