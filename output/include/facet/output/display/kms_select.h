#pragma once
// KMS output selection as a pure function over a snapshot of the DRM resources (DESIGN §6), so the
// choice of connector, mode and CRTC is unit-tested on recorded data (tests/output/display/
// fixtures/kms_*.json) and the kms backend only executes it.
//
// The snapshot mirrors libdrm's drmModeRes / drmModeConnector / drmModeEncoder / drmModeModeInfo
// (only the fields the choice needs). read_kms_resources() fills it from a DRM fd;
// kms_resources_to_json()/from_json() store it (`facet-avatar kms-dump` records a board's).
//
// Rules (select_kms_output):
//  - candidates: connectors whose status is connected and that offer at least one mode;
//  - a configured connector name ("HDMI-A-1", as the kernel names them) must be a candidate, else
//    ENODEV naming it; without one the priority is HDMI-A, HDMI-B, DisplayPort, eDP, DVI-D/I/A,
//    VGA, DSI, DPI, Composite, Virtual (vkms), then anything else; ties go to the lower index;
//  - mode: a configured WxH (and refresh, when given) that the connector offers — the highest
//    refresh when none is given — else the mode the sink marks preferred, else the largest
//    (then fastest) progressive mode; a configured mode that is not offered falls back to that
//    default and sets `mode_fallback`;
//  - CRTC: the one the connector's current encoder drives, else the first CRTC any of the
//    connector's encoders can drive that no other connector is using.
// Thread safety: pure functions; no state.

#include <nlohmann/json_fwd.hpp>

#include <cstdint>
#include <string>
#include <vector>

#include "facet/hal/error.h"

namespace facet::output::display {

struct KmsMode {
  std::string name;  // "1920x1080"
  uint32_t clock_khz = 0;
  uint16_t hdisplay = 0, hsync_start = 0, hsync_end = 0, htotal = 0, hskew = 0;
  uint16_t vdisplay = 0, vsync_start = 0, vsync_end = 0, vtotal = 0, vscan = 0;
  uint32_t vrefresh = 0;  // Hz
  uint32_t flags = 0;     // DRM_MODE_FLAG_*
  uint32_t type = 0;      // DRM_MODE_TYPE_* (PREFERRED = 1 << 3)
  bool preferred() const { return (type & (1u << 3)) != 0; }
  bool interlaced() const { return (flags & (1u << 4)) != 0; }
  // Refresh in mHz from the timings (vrefresh is rounded), for ordering.
  uint64_t refresh_mhz() const;
};

struct KmsConnector {
  uint32_t id = 0;
  uint32_t type = 0;     // DRM_MODE_CONNECTOR_* (HDMIA = 11)
  uint32_t type_id = 0;  // the 1 in "HDMI-A-1"
  bool connected = false;
  uint32_t encoder_id = 0;  // current encoder, 0 = none
  std::vector<uint32_t> encoders;
  std::vector<KmsMode> modes;
};

struct KmsEncoder {
  uint32_t id = 0;
  uint32_t crtc_id = 0;        // current CRTC, 0 = none
  uint32_t possible_crtcs = 0;  // bit i = resources.crtcs[i]
};

struct KmsResources {
  std::vector<uint32_t> crtcs;
  std::vector<KmsEncoder> encoders;
  std::vector<KmsConnector> connectors;
};

struct KmsRequest {
  std::string connector;  // "" = automatic
  int width = 0, height = 0;  // 0 = the default mode
  int refresh_hz = 0;         // 0 = any
};

struct KmsSelection {
  int connector = -1;  // index into resources.connectors
  int mode = -1;       // index into that connector's modes
  uint32_t crtc_id = 0;
  int crtc_index = -1;  // index into resources.crtcs
  uint32_t encoder_id = 0;
  bool mode_fallback = false;  // the configured mode was not offered
};

// The kernel's name of a connector, e.g. (11, 1) → "HDMI-A-1", (15, 1) → "Virtual-1".
std::string kms_connector_name(uint32_t type, uint32_t type_id);

Result<KmsSelection> select_kms_output(const KmsResources& res, const KmsRequest& request);

// Parses "1920x1080" or "1920x1080@60" into a request's size and refresh (EINVAL naming `what`).
Result<void> parse_kms_mode(const std::string& text, KmsRequest& request, const std::string& what);

// Snapshot of a DRM device (drmModeGetResources + connectors + encoders; probes connectors).
Result<KmsResources> read_kms_resources(int drm_fd);

nlohmann::json kms_resources_to_json(const KmsResources& res);
Result<KmsResources> kms_resources_from_json(const nlohmann::json& j, const std::string& what);

}  // namespace facet::output::display
