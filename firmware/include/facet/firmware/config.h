#pragma once
// Config: facetd's user configuration (docs/config.md), the changeable layer. One JSON file; every
// field is validated (type, range, enum), unknown fields are rejected, and ALL problems are reported,
// each naming its field path. The read-only board/device layer (board.h) is separate: no config
// request can change it (apply_config_request refuses its fields with EPERM).
//
// Sink options are validated by the sink registry (output/sink.h create_sink) through a
// SinkValidator the caller passes, so this module does not depend on which sinks a build has.
// Thread safety: plain values and free functions; no shared state.

#include <nlohmann/json.hpp>

#include <array>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "facet/firmware/issues.h"
#include "facet/hal/error.h"
#include "facet/tracker/smoothing.h"
#include "facet/tracker/track_result.h"
#include "facet/tracker/tracker.h"

namespace facet::firmware {

// The schema this firmware reads and writes. Older files are migrated on load; newer ones (left by a
// newer firmware before a rollback) are not guessed at: see load_config().
inline constexpr int kConfigSchemaVersion = 1;

enum class LogLevel { kError = 0, kWarn = 1, kInfo = 2, kDebug = 3 };
enum class RecenterMode { kOff, kFirstTracked };

struct ReopenPolicy {
  int initial_ms = 100;   // first wait after the camera is lost
  int max_ms = 5000;      // the wait doubles up to this bound (no restart storm)
  int max_attempts = 0;   // consecutive failed reopens before facetd gives up; 0 = never
};

struct CameraConfig {
  std::string uri = "auto";  // "auto" = the board profile's first camera candidate that exists
  int timeout_ms = 200;      // one wait for a frame; also bounds how fast a stop is noticed
  int max_bad_frames = 30;   // undecodable frames in a row that end the run with an error
  ReopenPolicy reopen;
  // The camera's optics when known (a webcam whose field of view the user looked up); unknown (the
  // default) = the board profile's for the camera used (camera.intrinsics), else DEM estimates f.
  tracker::CameraIntrinsics intrinsics;
};

// The `tracker` section is the Tracker's own options (tracker.h), read field by field
// (`model` → regressor_path, `tracking_model` → tracking_regressor_path, `face_model` →
// face_model_path, `mirror_tracking`, ...; docs/config.md).
using TrackerConfig = tracker::TrackerOptions;

struct SinkConfig {
  std::string name;         // registry name (file, hid, vmc, ...)
  bool enabled = true;
  int queue_depth = 2;      // bounded queue in front of the sink; a full queue drops its oldest entry
  nlohmann::json options;   // the sink's own fields (everything but enabled/queue_depth)
};

// One-Euro filter (Casiez et al. 2012) parameters, applied to pose, blendshapes and landmarks
// (tracker/smoothing.h, where the defaults are).
using SmoothingConfig = tracker::SmoothingOptions;

// Mirror is a per-sink option of the pose-sending sinks (output/pose.h), not a loop control.
struct ControlsConfig {
  RecenterMode recenter = RecenterMode::kOff;  // kFirstTracked: the sinks take the first tracked pose as neutral
  std::array<float, tracker::kNumBlendshapes> gain;  // per ARKit shape, output = clamp(w * gain, 0, 1)
  SmoothingConfig smoothing;
  ControlsConfig() { gain.fill(1.0f); }
};

struct RealtimeConfig {
  bool sched_fifo = false;  // SCHED_FIFO for capture and tracker threads (a warning if refused)
  int priority = 10;        // 1..99
  int capture_cpu = -1;     // CPU to pin each thread to; -1 = not pinned
  int tracker_cpu = -1;
  int sink_cpu = -1;
};

// The USB peripheral (DESIGN §4): the composite gadget facetd builds on the board's UDC.
struct UsbConfig {
  bool enabled = false;      // build and bind the gadget (the board must name usb.udc)
  bool hid = true;           // report 1 on f_hid (/dev/hidg0; sinks.hid writes it)
  bool head_tracker = true;  // the Android head tracker, a FunctionFS HID interface
  bool control = true;       // the vendor control channel (FunctionFS bulk pair, facetctl)
  bool ncm = true;           // USB network: the device is 169.254.77.1/16
  bool dhcp = true;          // answer the PC's DHCP on NCM with 169.254.77.2
  int max_power_ma = 250;    // 2..500
};

struct Config {
  int schema_version = kConfigSchemaVersion;
  std::string board;  // the board this file is for; "" = any
  CameraConfig camera;
  TrackerConfig tracker;
  std::vector<SinkConfig> sinks;  // in the file's key order
  ControlsConfig controls;
  RealtimeConfig realtime;
  UsbConfig usb;
  // The per-user mode (user_file.h, docs/per-user.md): the calibrated user whose file (the users
  // folder's NAME.user) the tracker runs; "" (the default) = nobody: the generic model.
  std::string user;
  LogLevel log_level = LogLevel::kInfo;
  int status_interval_ms = 1000;
};

// Validates one sink's options (its registry's create_sink). The error names the field.
using SinkValidator = std::function<Result<void>(const std::string& name, const nlohmann::json& options)>;

// Validates a parsed document into a Config. Every problem goes to `issues`; returns nullopt if any.
std::optional<Config> config_from_json(const nlohmann::json& doc, Issues& issues, const SinkValidator& sinks);

// Reads a config (or board) file; EFBIG beyond 1 MiB. Errors name the file.
Result<std::string> read_config_file(const std::string& path);

// Parses config text without validating its fields: syntax errors, duplicate keys, NUL bytes,
// nesting deeper than 32 and text beyond 1 MiB are issues (at most 100 are listed).
std::optional<nlohmann::json> parse_config_text(const std::string& text, Issues& issues);

// Parses (as parse_config_text) and validates JSON text.
std::optional<Config> config_from_text(const std::string& text, Issues& issues, const SinkValidator& sinks);

// Fields that belong to the read-only board/device layer; a config request naming one is refused.
bool is_read_only_field(const std::string& top_level_key);

// A config change request (over USB, facetctl): an RFC 7386 merge patch applied to the current
// document. EPERM naming the field for any read-only-layer field; EINVAL listing every issue when the
// result does not validate. On success returns the new document (schema_version set to current).
Result<nlohmann::json> apply_config_request(const nlohmann::json& current, const nlohmann::json& patch,
                                            const SinkValidator& sinks);

std::string_view to_string(LogLevel level);

}  // namespace facet::firmware
