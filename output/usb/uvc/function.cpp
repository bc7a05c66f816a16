// sinks.uvc options, the modes served and the configfs tree of the UVC function (uvc.h).
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>

#include "../../src/options.h"
#include "facet/output/usb/uvc.h"

namespace facet::output::usb {

using nlohmann::json;

namespace {

constexpr const char* kPrefix = "sinks.uvc";

UvcModeOption mode(bool mjpeg, int w, int h, std::vector<int> fps) { return {mjpeg, w, h, std::move(fps)}; }

Result<UvcModeOption> parse_mode(const json& j, const std::string& prefix) {
  if (!j.is_object()) return fail(EINVAL, prefix + ": must be an object {format, width, height, fps}");
  json rest = j;
  json fps = rest.contains("fps") ? rest["fps"] : json(30);
  rest.erase("fps");
  OptionReader r(rest, prefix);
  UvcModeOption m;
  m.mjpeg = r.get_enum("format", "yuyv", {"yuyv", "mjpeg"}) == "mjpeg";
  m.width = int(r.get_int("width", 640, 16, 4096));
  m.height = int(r.get_int("height", 480, 16, 4096));
  if (auto e = r.finish(); !e) return unexpected<Error>(e.error());
  if (m.width % 2 != 0) return fail(EINVAL, prefix + ".width: " + std::to_string(m.width) + " must be even (YUYV pairs pixels)");
  if (m.height % 2 != 0) return fail(EINVAL, prefix + ".height: " + std::to_string(m.height) + " must be even");
  if (!fps.is_array()) fps = json::array({fps});
  if (fps.empty() || fps.size() > 8) return fail(EINVAL, prefix + ".fps: 1..8 frame rates are needed");
  Error bad;
  const hal::JsonFields fields([&](const std::string& path, std::string message) { bad = Error(EINVAL, path + ": " + message); });
  for (size_t i = 0; i < fps.size(); ++i) {
    const std::string f = prefix + ".fps" + (fps.size() > 1 ? "[" + std::to_string(i) + "]" : "");
    const auto n = fields.as_int(fps[i], f, 1, 120);
    if (!n) return unexpected<Error>(bad);
    if (std::find(m.fps.begin(), m.fps.end(), int(*n)) == m.fps.end()) m.fps.push_back(int(*n));
  }
  std::sort(m.fps.begin(), m.fps.end(), std::greater<>());
  return m;
}

uint32_t interval_100ns(int fps) { return uint32_t(std::lround(1e7 / fps)); }

std::string mode_name(const UvcModeOption& m) {
  return std::string(m.mjpeg ? "mjpeg " : "yuyv ") + std::to_string(m.width) + "x" + std::to_string(m.height);
}

std::string err_text(int e) { return errno_name(e) + " (" + std::strerror(e) + ")"; }

}  // namespace

Result<UvcOptions> parse_uvc_options(const json& options) {
  UvcOptions o;
  json rest = options.is_object() ? options : json::object();
  if (!options.is_null() && !options.is_object())
    return fail(EINVAL, std::string(kPrefix) + ": options must be a JSON object, not " + options.type_name());
  std::optional<json> modes;
  if (rest.contains("modes")) {
    modes = rest["modes"];
    rest.erase("modes");
  }
  OptionReader r(rest, kPrefix);
  o.native = r.get_bool("native", o.native);
  o.overlay = r.get_bool("overlay", o.overlay);
  o.mjpeg_quality = int(r.get_int("mjpeg_quality", o.mjpeg_quality, 1, 100));
  o.maxpacket = int(r.get_int("maxpacket", o.maxpacket, 1, 3072));
  o.interval = int(r.get_int("interval", o.interval, 1, 16));
  o.buffers = int(r.get_int("buffers", o.buffers, 2, 8));
  if (o.maxpacket > 1024 && o.maxpacket % 1024 != 0)
    r.error("maxpacket", std::to_string(o.maxpacket) + " must be 1..1024 or 2048 or 3072 (high-bandwidth isochronous "
                                                        "carries 2 or 3 packets of 1024 per microframe)");
  if (auto e = r.finish(); !e) return unexpected<Error>(e.error());
  if (modes) {
    if (!modes->is_array() || modes->empty() || modes->size() > 8)
      return fail(EINVAL, std::string(kPrefix) + ".modes: must be an array of 1..8 modes");
    for (size_t i = 0; i < modes->size(); ++i) {
      auto m = parse_mode((*modes)[i], std::string(kPrefix) + ".modes[" + std::to_string(i) + "]");
      if (!m) return unexpected<Error>(m.error());
      o.modes.push_back(std::move(*m));
    }
  } else {
    o.modes = {mode(false, 640, 480, {30, 15}), mode(true, 1280, 720, {30, 15})};
  }
  return o;
}

double uvc_iso_budget_bytes_per_s(int maxpacket, int interval) {
  const int header = 12;  // f_uvc's payload header with PTS and SCR (UVCG_REQUEST_HEADER_LEN)
  return double(std::max(0, maxpacket - header)) * 8000.0 / double(1 << (std::clamp(interval, 1, 16) - 1));
}

Result<UvcFunctionSpec> uvc_function_spec(const UvcOptions& opt, const hal::CameraInfo* camera) {
  UvcFunctionSpec spec;
  spec.maxpacket = opt.maxpacket;
  spec.interval = opt.interval;
  std::vector<UvcModeOption> modes = opt.modes;
  const bool have_camera = camera && camera->width > 0 && camera->height > 0;
  if (opt.native && have_camera) {
    const bool mjpeg = camera->format == hal::PixelFormat::kMjpeg;
    const int fps = camera->fps > 0 ? int(std::lround(camera->fps)) : 30;
    UvcModeOption native = mode(mjpeg, camera->width & ~1, camera->height & ~1, {std::clamp(fps, 1, 120)});
    const bool dup = std::any_of(modes.begin(), modes.end(), [&](const UvcModeOption& m) {
      return m.mjpeg == native.mjpeg && m.width == native.width && m.height == native.height;
    });
    if (!dup) modes.push_back(native);
  }
  const double budget = uvc_iso_budget_bytes_per_s(opt.maxpacket, opt.interval);
  UvcFormatDesc yuyv{false, {}}, mjpeg{true, {}};
  for (const UvcModeOption& m : modes) {
    UvcFormatDesc& f = m.mjpeg ? mjpeg : yuyv;
    if (std::any_of(f.frames.begin(), f.frames.end(), [&](const UvcFrameDesc& d) { return d.width == m.width && d.height == m.height; }))
      continue;  // the same size twice: the first entry wins
    std::vector<int> fps;
    const uint32_t bytes = uvc_yuyv_frame_bytes(m.width, m.height);
    for (int r : m.fps) {
      if (have_camera && camera->fps > 0 && r > camera->fps + 0.5) {
        spec.notes.push_back(mode_name(m) + ": " + std::to_string(r) + " fps dropped: the camera gives " +
                             std::to_string(int(std::lround(camera->fps))));
        continue;
      }
      if (!m.mjpeg && double(bytes) * r > budget) {
        spec.notes.push_back(mode_name(m) + ": " + std::to_string(r) + " fps dropped: " + std::to_string(bytes) +
                             " bytes/frame exceed the isochronous budget of " + std::to_string(int64_t(budget)) +
                             " bytes/s (maxpacket " + std::to_string(opt.maxpacket) + ", interval " +
                             std::to_string(opt.interval) + ")");
        continue;
      }
      fps.push_back(r);
    }
    if (fps.empty()) {
      // The fastest whole rate that fits both limits, if any.
      int best = int(std::floor(m.mjpeg ? 1e9 : budget / bytes));
      if (have_camera && camera->fps > 0) best = std::min(best, int(std::lround(camera->fps)));
      best = std::min(best, 120);
      if (best < 1) {
        spec.notes.push_back(mode_name(m) + ": not served: not even 1 fps fits");
        continue;
      }
      spec.notes.push_back(mode_name(m) + ": served at " + std::to_string(best) + " fps instead");
      fps.push_back(best);
    }
    UvcFrameDesc d;
    d.width = m.width;
    d.height = m.height;
    d.max_frame_size = bytes;
    for (int r : fps) d.intervals.push_back(interval_100ns(r));
    f.frames.push_back(std::move(d));
  }
  if (!yuyv.frames.empty()) spec.formats.push_back(std::move(yuyv));
  if (!mjpeg.frames.empty()) spec.formats.push_back(std::move(mjpeg));
  if (spec.formats.empty()) return fail(EINVAL, std::string(kPrefix) + ".modes: no mode can be served (see the notes)");
  return spec;
}

namespace {

class Tree {
 public:
  Tree(ConfigfsOps& fs) : fs_(fs) {}
  Result<void> mkdir(const std::string& p) {
    int e = fs_.make_dir(p);
    if (e != 0 && e != EEXIST) return fail(e, "usb uvc: mkdir '" + p + "': " + err_text(e));
    return {};
  }
  Result<void> write(const std::string& p, const std::string& v) {
    const std::string line = v + "\n";
    int e = fs_.write_attr(p, {reinterpret_cast<const uint8_t*>(line.data()), line.size()});
    if (e != 0) return fail(e, "usb uvc: write '" + p + "': " + err_text(e));
    return {};
  }
  Result<void> link(const std::string& target, const std::string& l) {
    int e = fs_.make_link(target, l);
    if (e != 0 && e != EEXIST) return fail(e, "usb uvc: link '" + l + "' -> '" + target + "': " + err_text(e));
    return {};
  }

 private:
  ConfigfsOps& fs_;
};

#define FACET_TRY(expr)                    \
  do {                                     \
    if (auto r_ = (expr); !r_) return r_;  \
  } while (0)

}  // namespace

Result<void> build_uvc_function(ConfigfsOps& fs, const std::string& f, const UvcFunctionSpec& spec) {
  Tree t(fs);
  FACET_TRY(t.mkdir(f + "/control/header/h"));
  FACET_TRY(t.link(f + "/control/header/h", f + "/control/class/fs/h"));
  FACET_TRY(t.link(f + "/control/header/h", f + "/control/class/ss/h"));
  std::vector<std::string> format_dirs;
  for (const UvcFormatDesc& fmt : spec.formats) {
    const std::string fd = f + (fmt.mjpeg ? "/streaming/mjpeg/m" : "/streaming/uncompressed/u");
    FACET_TRY(t.mkdir(fd));
    for (const UvcFrameDesc& fr : fmt.frames) {
      const std::string d = fd + "/" + std::to_string(fr.width) + "x" + std::to_string(fr.height);
      FACET_TRY(t.mkdir(d));
      const uint64_t bits = uint64_t(fr.max_frame_size) * 8 * uint64_t(std::lround(1e7 / fr.intervals[0]));
      std::string intervals;
      for (uint32_t iv : fr.intervals) intervals += (intervals.empty() ? "" : "\n") + std::to_string(iv);
      FACET_TRY(t.write(d + "/wWidth", std::to_string(fr.width)));
      FACET_TRY(t.write(d + "/wHeight", std::to_string(fr.height)));
      FACET_TRY(t.write(d + "/dwMaxVideoFrameBufferSize", std::to_string(fr.max_frame_size)));
      FACET_TRY(t.write(d + "/dwMinBitRate", std::to_string(std::min<uint64_t>(bits, UINT32_MAX))));
      FACET_TRY(t.write(d + "/dwMaxBitRate", std::to_string(std::min<uint64_t>(bits, UINT32_MAX))));
      FACET_TRY(t.write(d + "/dwDefaultFrameInterval", std::to_string(fr.intervals[0])));
      FACET_TRY(t.write(d + "/dwFrameInterval", intervals));
    }
    format_dirs.push_back(fd);
  }
  FACET_TRY(t.mkdir(f + "/streaming/header/h"));
  for (const auto& fd : format_dirs) FACET_TRY(t.link(fd, f + "/streaming/header/h/" + fd.substr(fd.size() - 1)));
  for (const char* s : {"fs", "hs", "ss"}) FACET_TRY(t.link(f + "/streaming/header/h", f + "/streaming/class/" + s + "/h"));
  FACET_TRY(t.write(f + "/streaming_maxpacket", std::to_string(spec.maxpacket)));
  FACET_TRY(t.write(f + "/streaming_interval", std::to_string(spec.interval)));
  FACET_TRY(t.write(f + "/streaming_maxburst", std::to_string(spec.maxburst)));
  return {};
}

Result<void> teardown_uvc_function(ConfigfsOps& fs, const std::string& f) {
  auto unlink = [&](const std::string& l) -> Result<void> {
    if (!fs.is_link(l)) return {};
    int e = fs.remove_link(l);
    if (e != 0 && e != ENOENT) return fail(e, "usb uvc: unlink '" + l + "': " + err_text(e));
    return {};
  };
  auto rmdir = [&](const std::string& d) -> Result<void> {
    if (!fs.exists(d)) return {};
    int e = fs.remove_dir(d);
    if (e != 0 && e != ENOENT) return fail(e, "usb uvc: rmdir '" + d + "': " + err_text(e));
    return {};
  };
  for (const char* s : {"fs", "hs", "ss"}) {
    for (const auto& n : fs.list(f + "/streaming/class/" + s)) FACET_TRY(unlink(f + "/streaming/class/" + s + "/" + n));
  }
  for (const auto& h : fs.list(f + "/streaming/header")) {
    const std::string hd = f + "/streaming/header/" + h;
    if (fs.is_link(hd)) continue;
    for (const auto& n : fs.list(hd)) FACET_TRY(unlink(hd + "/" + n));
    FACET_TRY(rmdir(hd));
  }
  for (const char* kind : {"uncompressed", "mjpeg"}) {
    const std::string kd = f + "/streaming/" + kind;
    for (const auto& fmt : fs.list(kd)) {
      const std::string fd = kd + "/" + fmt;
      for (const auto& fr : fs.list(fd)) {
        // Frames are the sub-folders; the format's own attributes are files.
        if (!fs.list(fd + "/" + fr).empty()) FACET_TRY(rmdir(fd + "/" + fr));
      }
      FACET_TRY(rmdir(fd));
    }
  }
  for (const char* s : {"fs", "ss"}) {
    for (const auto& n : fs.list(f + "/control/class/" + s)) FACET_TRY(unlink(f + "/control/class/" + s + "/" + n));
  }
  for (const auto& h : fs.list(f + "/control/header")) FACET_TRY(rmdir(f + "/control/header/" + h));
  return {};
}

}  // namespace facet::output::usb
