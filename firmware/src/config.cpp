#include "facet/firmware/config.h"

#include "facet/hal/camera.h"
#include "facet/firmware/user_file.h"
#include "json_check.h"

namespace facet::firmware {

using detail::Checker;
using detail::join_path;
using nlohmann::json;

namespace {

// Top-level fields of the board/device layer. They are not part of the user schema (so a config
// file with them fails as unknown), and a request naming them is refused with EPERM.
constexpr std::string_view kReadOnlyFields[] = {"device", "trusted_keys", "serial", "device_id", "usb_ids"};

bool valid_sink_name(const std::string& n) {
  if (n.empty() || n.size() > 32) return false;
  for (char c : n) {
    if (!((c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '-' || c == '_')) return false;
  }
  return true;
}

void read_camera(Checker& ck, const json& j, CameraConfig& c) {
  const std::string p = "camera";
  if (!ck.object(j, p, {"uri", "timeout_ms", "reopen", "max_bad_frames", "hfov_deg", "sensor_aspect"})) return;
  c.uri = ck.get_string(j, p, "uri", c.uri, /*allow_empty=*/false);
  if (c.uri != "auto" && c.uri.find(':') == std::string::npos) {
    ck.add(p + ".uri", "'" + c.uri + "' is not a camera URI (SCHEME:PATH, e.g. v4l2:/dev/video0) nor \"auto\"");
  } else if (c.uri != "auto") {
    if (auto r = hal::check_camera_uri(c.uri); !r) ck.add(p + ".uri", r.error().message);
  }
  c.timeout_ms = int(ck.get_int(j, p, "timeout_ms", c.timeout_ms, 10, 10000));
  c.max_bad_frames = int(ck.get_int(j, p, "max_bad_frames", c.max_bad_frames, 1, 100000));
  // 0 = unknown; a field of view below 1° is no webcam's (and would put f beyond any DEM range).
  c.intrinsics.hfov_deg = ck.get_number(j, p, "hfov_deg", c.intrinsics.hfov_deg, 0, 179);
  if (c.intrinsics.hfov_deg > 0 && c.intrinsics.hfov_deg < 1)
    ck.add(p + ".hfov_deg", std::to_string(c.intrinsics.hfov_deg) + " is below 1 (0 = unknown)");
  c.intrinsics.sensor_aspect = ck.get_number(j, p, "sensor_aspect", c.intrinsics.sensor_aspect, 0, 10);
  if (c.intrinsics.sensor_aspect > 0 && !c.intrinsics.known())
    ck.add(p + ".sensor_aspect", "needs camera.hfov_deg (the aspect is of the camera whose field of view is given)");
  if (j.contains("reopen")) {
    const json& r = j["reopen"];
    const std::string rp = p + ".reopen";
    if (ck.object(r, rp, {"initial_ms", "max_ms", "max_attempts"})) {
      c.reopen.initial_ms = int(ck.get_int(r, rp, "initial_ms", c.reopen.initial_ms, 1, 60000));
      c.reopen.max_ms = int(ck.get_int(r, rp, "max_ms", c.reopen.max_ms, 1, 600000));
      c.reopen.max_attempts = int(ck.get_int(r, rp, "max_attempts", c.reopen.max_attempts, 0, 1000000));
      if (c.reopen.max_ms < c.reopen.initial_ms) {
        ck.add(rp + ".max_ms", std::to_string(c.reopen.max_ms) + " is below initial_ms (" +
                                   std::to_string(c.reopen.initial_ms) + ")");
      }
    }
  }
}

void read_tracker(Checker& ck, const json& j, TrackerConfig& t) {
  const std::string p = "tracker";
  if (!ck.object(j, p, {"model", "tracking_model", "face_model", "fixed_point", "detect_every", "mirror_tracking",
                        "relative_to_rest"}))
    return;
  t.regressor_path = ck.get_string(j, p, "model", t.regressor_path);
  t.tracking_regressor_path = ck.get_string(j, p, "tracking_model", t.tracking_regressor_path);
  t.face_model_path = ck.get_string(j, p, "face_model", t.face_model_path);
  t.fixed_point = ck.get_bool(j, p, "fixed_point", t.fixed_point);
  t.detect_every = int(ck.get_int(j, p, "detect_every", t.detect_every, 0, 10000));
  t.mirror_tracking = ck.get_bool(j, p, "mirror_tracking", t.mirror_tracking);
  t.relative_to_rest = ck.get_bool(j, p, "relative_to_rest", t.relative_to_rest);
}

void read_sinks(Checker& ck, const json& j, std::vector<SinkConfig>& out, const SinkValidator& validate) {
  const std::string p = "sinks";
  if (!j.is_object()) {
    ck.add(p, "expected an object of sink name → options, got " + hal::describe_json(j));
    return;
  }
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string sp = join_path(p, it.key());
    SinkConfig s;
    s.name = it.key();
    if (!valid_sink_name(s.name)) {
      ck.add(sp, "sink name must be 1-32 characters of a-z, 0-9, '-', '_'");
      continue;
    }
    const json& e = it.value();
    if (!e.is_object()) {
      ck.add(sp, "expected an object (the sink's options), got " + hal::describe_json(e));
      continue;
    }
    s.enabled = ck.get_bool(e, sp, "enabled", s.enabled);
    s.queue_depth = int(ck.get_int(e, sp, "queue_depth", s.queue_depth, 1, 64));
    s.options = e;
    s.options.erase("enabled");
    s.options.erase("queue_depth");
    // Validated even when disabled: a bad entry should not wait until someone enables it.
    if (validate) {
      if (auto r = validate(s.name, s.options); !r) {
        std::string m = r.error().message;
        // The registry may or may not prefix its message with the field path; give it one.
        if (m.rfind(sp, 0) == 0) {
          auto colon = m.find(": ");
          std::string path = colon == std::string::npos ? sp : m.substr(0, colon);
          ck.add(path, colon == std::string::npos ? m : m.substr(colon + 2));
        } else {
          ck.add(sp, m);
        }
        continue;
      }
    }
    out.push_back(std::move(s));
  }
}

void read_controls(Checker& ck, const json& j, ControlsConfig& c) {
  const std::string p = "controls";
  if (!ck.object(j, p, {"recenter", "gain", "smoothing"})) return;
  std::string rc = ck.get_enum(j, p, "recenter", "off", {"off", "first_tracked"});
  c.recenter = rc == "first_tracked" ? RecenterMode::kFirstTracked : RecenterMode::kOff;
  if (j.contains("gain")) {
    const json& g = j["gain"];
    const std::string gp = p + ".gain";
    if (!g.is_object()) {
      ck.add(gp, "expected an object of ARKit shape name → gain, got " + hal::describe_json(g));
    } else {
      for (auto it = g.begin(); it != g.end(); ++it) {
        int idx = tracker::arkit_index(it.key());
        if (idx < 0) {
          ck.add(join_path(gp, it.key()), "not an ARKit blendshape name (e.g. jawOpen, eyeBlinkLeft)");
          continue;
        }
        c.gain[size_t(idx)] = float(ck.get_number(g, gp, it.key(), 1.0, 0.0, 10.0));
      }
    }
  }
  if (j.contains("smoothing")) {
    const json& s = j["smoothing"];
    const std::string sp = p + ".smoothing";
    if (ck.object(s, sp, {"enabled", "min_cutoff_hz", "beta", "d_cutoff_hz"})) {
      c.smoothing.enabled = ck.get_bool(s, sp, "enabled", c.smoothing.enabled);
      c.smoothing.min_cutoff_hz = ck.get_number(s, sp, "min_cutoff_hz", c.smoothing.min_cutoff_hz, 0.001, 100.0);
      c.smoothing.beta = ck.get_number(s, sp, "beta", c.smoothing.beta, 0.0, 100.0);
      c.smoothing.d_cutoff_hz = ck.get_number(s, sp, "d_cutoff_hz", c.smoothing.d_cutoff_hz, 0.001, 100.0);
    }
  }
}

void read_realtime(Checker& ck, const json& j, RealtimeConfig& r) {
  const std::string p = "realtime";
  if (!ck.object(j, p, {"sched_fifo", "priority", "capture_cpu", "tracker_cpu", "sink_cpu"})) return;
  r.sched_fifo = ck.get_bool(j, p, "sched_fifo", r.sched_fifo);
  r.priority = int(ck.get_int(j, p, "priority", r.priority, 1, 99));
  r.capture_cpu = int(ck.get_int(j, p, "capture_cpu", r.capture_cpu, -1, 1023));
  r.tracker_cpu = int(ck.get_int(j, p, "tracker_cpu", r.tracker_cpu, -1, 1023));
  r.sink_cpu = int(ck.get_int(j, p, "sink_cpu", r.sink_cpu, -1, 1023));
}

void read_usb(Checker& ck, const json& j, UsbConfig& u) {
  const std::string p = "usb";
  if (!ck.object(j, p, {"enabled", "hid", "head_tracker", "control", "ncm", "dhcp", "max_power_ma"})) return;
  u.enabled = ck.get_bool(j, p, "enabled", u.enabled);
  u.hid = ck.get_bool(j, p, "hid", u.hid);
  u.head_tracker = ck.get_bool(j, p, "head_tracker", u.head_tracker);
  u.control = ck.get_bool(j, p, "control", u.control);
  u.ncm = ck.get_bool(j, p, "ncm", u.ncm);
  u.dhcp = ck.get_bool(j, p, "dhcp", u.dhcp);
  u.max_power_ma = int(ck.get_int(j, p, "max_power_ma", u.max_power_ma, 2, 500));
  if (u.dhcp && !u.ncm && j.contains("dhcp")) ck.add(p + ".dhcp", "true needs usb.ncm (DHCP answers on the NCM link)");
}

}  // namespace

std::string_view to_string(LogLevel level) {
  switch (level) {
    case LogLevel::kError: return "error";
    case LogLevel::kWarn: return "warn";
    case LogLevel::kInfo: return "info";
    case LogLevel::kDebug: return "debug";
  }
  return "?";
}

bool is_read_only_field(const std::string& key) {
  for (auto f : kReadOnlyFields) {
    if (f == key) return true;
  }
  return false;
}

std::optional<Config> config_from_json(const json& doc, Issues& issues, const SinkValidator& sinks) {
  Checker ck(issues);
  size_t before = ck.count();
  Config c;
  if (!doc.is_object()) {
    ck.add("", "the config must be a JSON object, got " + hal::describe_json(doc));
    return std::nullopt;
  }
  for (auto it = doc.begin(); it != doc.end(); ++it) {
    if (is_read_only_field(it.key())) {
      ck.add(it.key(), "belongs to the read-only board/device layer (board.json), not to the user config");
    }
  }
  Issues unknown;
  Checker(unknown).object(doc, "", {"schema_version", "board", "camera", "tracker", "sinks", "controls",
                                    "realtime", "usb", "user", "log_level", "status_interval_ms"});
  for (auto& u : unknown) {
    if (!is_read_only_field(u.path)) ck.add(u.path, std::move(u.message));
  }
  if (ck.require(doc, "", "schema_version")) {
    c.schema_version = int(ck.get_int(doc, "", "schema_version", kConfigSchemaVersion, 1, kConfigSchemaVersion));
  }
  c.board = ck.get_string(doc, "", "board", "");
  if (doc.contains("camera")) read_camera(ck, doc["camera"], c.camera);
  if (doc.contains("tracker")) read_tracker(ck, doc["tracker"], c.tracker);
  if (doc.contains("sinks")) read_sinks(ck, doc["sinks"], c.sinks, sinks);
  if (doc.contains("controls")) read_controls(ck, doc["controls"], c.controls);
  if (doc.contains("realtime")) read_realtime(ck, doc["realtime"], c.realtime);
  if (doc.contains("usb")) read_usb(ck, doc["usb"], c.usb);
  c.user = ck.get_string(doc, "", "user", "");
  if (!c.user.empty()) {
    if (auto ok = check_user_name(c.user); !ok) ck.add("user", ok.error().message);
  }
  std::string lvl = ck.get_enum(doc, "", "log_level", "info", {"error", "warn", "info", "debug"});
  c.log_level = lvl == "error" ? LogLevel::kError
                : lvl == "warn" ? LogLevel::kWarn
                : lvl == "debug" ? LogLevel::kDebug
                                 : LogLevel::kInfo;
  c.status_interval_ms = int(ck.get_int(doc, "", "status_interval_ms", c.status_interval_ms, 100, 3600000));
  if (ck.count() != before) return std::nullopt;
  return c;
}

Result<std::string> read_config_file(const std::string& path) { return detail::read_json_file(path); }

std::optional<json> parse_config_text(const std::string& text, Issues& issues) {
  size_t before = issues.size();
  auto doc = detail::parse_json(text, issues);
  if (issues.size() != before) return std::nullopt;
  return doc;
}

std::optional<Config> config_from_text(const std::string& text, Issues& issues, const SinkValidator& sinks) {
  size_t before = issues.size();
  auto doc = detail::parse_json(text, issues);
  if (!doc) return std::nullopt;
  auto c = config_from_json(*doc, issues, sinks);
  if (issues.size() != before) return std::nullopt;  // duplicate keys were reported by the parser
  return c;
}

Result<json> apply_config_request(const json& current, const json& patch, const SinkValidator& sinks) {
  if (!patch.is_object()) return fail(EINVAL, "config request: expected a JSON object (a merge patch)");
  for (auto it = patch.begin(); it != patch.end(); ++it) {
    if (is_read_only_field(it.key())) {
      return fail(EPERM, it.key() + ": read-only (board/device layer); a config request cannot change it");
    }
    if (it.key() == "schema_version") {
      return fail(EPERM, "schema_version: set by the firmware, not by a config request");
    }
  }
  json next = current;
  next.merge_patch(patch);
  next["schema_version"] = kConfigSchemaVersion;
  Issues issues;
  if (!config_from_json(next, issues, sinks)) return unexpected<Error>(issues_error("config request", issues));
  return next;
}

}  // namespace facet::firmware
