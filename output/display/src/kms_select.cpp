// Pure KMS output selection and DRM snapshots (kms_select.h).
#include "facet/output/display/kms_select.h"

#include <xf86drm.h>
#include <xf86drmMode.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <nlohmann/json.hpp>

namespace facet::output::display {
namespace {

// Kernel names (drm_connector.c) indexed by DRM_MODE_CONNECTOR_*.
constexpr std::array<const char*, 21> kConnectorNames = {
    "Unknown", "VGA",  "DVI-I",  "DVI-D",   "DVI-A", "Composite", "SVIDEO",
    "LVDS",    "Component", "DIN", "DP",    "HDMI-A", "HDMI-B",  "TV",
    "eDP",     "Virtual", "DSI", "DPI",     "Writeback", "SPI",  "USB"};

constexpr uint32_t kWriteback = 18;

// Lower is better; HDMI first (the appliance drives a TV or monitor over HDMI).
int connector_rank(uint32_t type) {
  constexpr std::array<uint32_t, 15> order = {11, 12, 10, 14, 7, 3, 2, 4, 1, 16, 17, 5, 13, 6, 15};
  for (size_t i = 0; i < order.size(); ++i)
    if (order[i] == type) return int(i);
  return int(order.size());
}

int default_mode(const std::vector<KmsMode>& modes) {
  for (size_t i = 0; i < modes.size(); ++i)
    if (modes[i].preferred()) return int(i);
  int best = -1;
  for (size_t i = 0; i < modes.size(); ++i) {
    const KmsMode& m = modes[i];
    if (best < 0) {
      best = int(i);
      continue;
    }
    const KmsMode& b = modes[size_t(best)];
    auto key = [](const KmsMode& x) {
      return std::make_tuple(!x.interlaced(), uint64_t(x.hdisplay) * x.vdisplay, x.refresh_mhz());
    };
    if (key(m) > key(b)) best = int(i);
  }
  return best;
}

}  // namespace

uint64_t KmsMode::refresh_mhz() const {
  if (htotal == 0 || vtotal == 0) return uint64_t(vrefresh) * 1000;
  uint64_t r = uint64_t(clock_khz) * 1000000ull / (uint64_t(htotal) * vtotal);
  if (interlaced()) r *= 2;
  if (vscan > 1) r /= vscan;
  return r;
}

std::string kms_connector_name(uint32_t type, uint32_t type_id) {
  const char* base = type < kConnectorNames.size() ? kConnectorNames[type] : "Unknown";
  return std::string(base) + "-" + std::to_string(type_id);
}

Result<KmsSelection> select_kms_output(const KmsResources& res, const KmsRequest& request) {
  KmsSelection sel;
  std::string seen;
  for (size_t i = 0; i < res.connectors.size(); ++i) {
    const KmsConnector& c = res.connectors[i];
    const std::string name = kms_connector_name(c.type, c.type_id);
    seen += (seen.empty() ? "" : ", ") + name + (c.connected ? "" : " (disconnected)");
    if (!c.connected || c.modes.empty() || c.type == kWriteback) continue;
    if (!request.connector.empty()) {
      if (name == request.connector) sel.connector = int(i);
      continue;
    }
    if (sel.connector < 0 ||
        connector_rank(c.type) < connector_rank(res.connectors[size_t(sel.connector)].type))
      sel.connector = int(i);
  }
  if (sel.connector < 0) {
    if (!request.connector.empty())
      return fail(ENODEV, "kms: connector " + request.connector + " is not connected (connectors: " +
                              (seen.empty() ? "none" : seen) + ")");
    return fail(ENODEV, "kms: no connected display (connectors: " + (seen.empty() ? "none" : seen) + ")");
  }
  const KmsConnector& c = res.connectors[size_t(sel.connector)];

  if (request.width > 0 && request.height > 0) {
    for (size_t i = 0; i < c.modes.size(); ++i) {
      const KmsMode& m = c.modes[i];
      if (m.hdisplay != request.width || m.vdisplay != request.height) continue;
      if (request.refresh_hz > 0 && int(m.vrefresh) != request.refresh_hz) continue;
      if (sel.mode < 0) {
        sel.mode = int(i);
        continue;
      }
      const KmsMode& b = c.modes[size_t(sel.mode)];
      if (std::make_pair(!m.interlaced(), m.refresh_mhz()) > std::make_pair(!b.interlaced(), b.refresh_mhz()))
        sel.mode = int(i);
    }
    if (sel.mode < 0) sel.mode_fallback = true;
  }
  if (sel.mode < 0) sel.mode = default_mode(c.modes);

  // CRTC: keep the one already driving this connector (no needless modeset), else a free one.
  auto crtc_index = [&](uint32_t id) {
    for (size_t i = 0; i < res.crtcs.size(); ++i)
      if (res.crtcs[i] == id) return int(i);
    return -1;
  };
  for (const KmsEncoder& e : res.encoders)
    if (e.id == c.encoder_id && e.crtc_id != 0 && crtc_index(e.crtc_id) >= 0) {
      sel.encoder_id = e.id, sel.crtc_id = e.crtc_id, sel.crtc_index = crtc_index(e.crtc_id);
      return sel;
    }
  auto crtc_busy = [&](uint32_t crtc) {
    for (const KmsConnector& other : res.connectors) {
      if (&other == &c || other.encoder_id == 0) continue;
      for (const KmsEncoder& e : res.encoders)
        if (e.id == other.encoder_id && e.crtc_id == crtc) return true;
    }
    return false;
  };
  for (uint32_t enc_id : c.encoders)
    for (const KmsEncoder& e : res.encoders) {
      if (e.id != enc_id) continue;
      for (size_t i = 0; i < res.crtcs.size() && i < 32; ++i)
        if ((e.possible_crtcs & (1u << i)) && !crtc_busy(res.crtcs[i])) {
          sel.encoder_id = e.id, sel.crtc_id = res.crtcs[i], sel.crtc_index = int(i);
          return sel;
        }
    }
  return fail(EBUSY, "kms: no free CRTC for " + kms_connector_name(c.type, c.type_id));
}

Result<void> parse_kms_mode(const std::string& text, KmsRequest& r, const std::string& what) {
  int w = 0, h = 0, hz = 0;
  char tail = 0;
  const int n = std::sscanf(text.c_str(), "%dx%d@%d%c", &w, &h, &hz, &tail);
  if (!((n == 2 && text.find('@') == std::string::npos) || n == 3) || w <= 0 || h <= 0 ||
      w > 16384 || h > 16384 || hz < 0 || hz > 1000)
    return fail(EINVAL, what + ": '" + text + "' is not WIDTHxHEIGHT or WIDTHxHEIGHT@HZ");
  r.width = w, r.height = h, r.refresh_hz = n == 3 ? hz : 0;
  return {};
}

Result<KmsResources> read_kms_resources(int fd) {
  drmModeRes* res = drmModeGetResources(fd);
  if (!res) return fail(errno ? errno : ENODEV, "kms: drmModeGetResources failed (not a KMS device?)");
  KmsResources out;
  out.crtcs.assign(res->crtcs, res->crtcs + res->count_crtcs);
  for (int i = 0; i < res->count_encoders; ++i) {
    drmModeEncoder* e = drmModeGetEncoder(fd, res->encoders[i]);
    if (!e) continue;
    out.encoders.push_back({e->encoder_id, e->crtc_id, e->possible_crtcs});
    drmModeFreeEncoder(e);
  }
  for (int i = 0; i < res->count_connectors; ++i) {
    drmModeConnector* c = drmModeGetConnector(fd, res->connectors[i]);  // probes: may take a while
    if (!c) continue;
    KmsConnector k;
    k.id = c->connector_id, k.type = c->connector_type, k.type_id = c->connector_type_id;
    k.connected = c->connection == DRM_MODE_CONNECTED;
    k.encoder_id = c->encoder_id;
    k.encoders.assign(c->encoders, c->encoders + c->count_encoders);
    for (int m = 0; m < c->count_modes; ++m) {
      const drmModeModeInfo& d = c->modes[m];
      KmsMode x;
      x.name = d.name;
      x.clock_khz = d.clock;
      x.hdisplay = d.hdisplay, x.hsync_start = d.hsync_start, x.hsync_end = d.hsync_end;
      x.htotal = d.htotal, x.hskew = d.hskew;
      x.vdisplay = d.vdisplay, x.vsync_start = d.vsync_start, x.vsync_end = d.vsync_end;
      x.vtotal = d.vtotal, x.vscan = d.vscan;
      x.vrefresh = d.vrefresh, x.flags = d.flags, x.type = d.type;
      k.modes.push_back(std::move(x));
    }
    out.connectors.push_back(std::move(k));
    drmModeFreeConnector(c);
  }
  drmModeFreeResources(res);
  return out;
}

nlohmann::json kms_resources_to_json(const KmsResources& res) {
  nlohmann::json j;
  j["crtcs"] = res.crtcs;
  j["encoders"] = nlohmann::json::array();
  for (const auto& e : res.encoders)
    j["encoders"].push_back({{"id", e.id}, {"crtc_id", e.crtc_id}, {"possible_crtcs", e.possible_crtcs}});
  j["connectors"] = nlohmann::json::array();
  for (const auto& c : res.connectors) {
    nlohmann::json jc = {{"id", c.id},
                         {"name", kms_connector_name(c.type, c.type_id)},
                         {"type", c.type},
                         {"type_id", c.type_id},
                         {"connected", c.connected},
                         {"encoder_id", c.encoder_id},
                         {"encoders", c.encoders},
                         {"modes", nlohmann::json::array()}};
    for (const auto& m : c.modes)
      jc["modes"].push_back({{"name", m.name},       {"clock", m.clock_khz},
                             {"h", {m.hdisplay, m.hsync_start, m.hsync_end, m.htotal, m.hskew}},
                             {"v", {m.vdisplay, m.vsync_start, m.vsync_end, m.vtotal, m.vscan}},
                             {"vrefresh", m.vrefresh}, {"flags", m.flags}, {"type", m.type}});
    j["connectors"].push_back(std::move(jc));
  }
  return j;
}

Result<KmsResources> kms_resources_from_json(const nlohmann::json& j, const std::string& what) {
  try {  // third-party boundary: nlohmann throws on type mismatches
    KmsResources r;
    r.crtcs = j.at("crtcs").get<std::vector<uint32_t>>();
    for (const auto& e : j.at("encoders"))
      r.encoders.push_back({e.at("id").get<uint32_t>(), e.value("crtc_id", 0u),
                            e.at("possible_crtcs").get<uint32_t>()});
    for (const auto& jc : j.at("connectors")) {
      KmsConnector c;
      c.id = jc.at("id").get<uint32_t>();
      c.type = jc.at("type").get<uint32_t>();
      c.type_id = jc.at("type_id").get<uint32_t>();
      c.connected = jc.at("connected").get<bool>();
      c.encoder_id = jc.value("encoder_id", 0u);
      c.encoders = jc.at("encoders").get<std::vector<uint32_t>>();
      for (const auto& jm : jc.at("modes")) {
        KmsMode m;
        m.name = jm.value("name", "");
        m.clock_khz = jm.at("clock").get<uint32_t>();
        const auto h = jm.at("h").get<std::vector<uint16_t>>(), v = jm.at("v").get<std::vector<uint16_t>>();
        if (h.size() != 5 || v.size() != 5) return fail(EINVAL, what + ": mode '" + m.name + "': h/v need 5 values");
        m.hdisplay = h[0], m.hsync_start = h[1], m.hsync_end = h[2], m.htotal = h[3], m.hskew = h[4];
        m.vdisplay = v[0], m.vsync_start = v[1], m.vsync_end = v[2], m.vtotal = v[3], m.vscan = v[4];
        m.vrefresh = jm.at("vrefresh").get<uint32_t>();
        m.flags = jm.value("flags", 0u);
        m.type = jm.value("type", 0u);
        c.modes.push_back(std::move(m));
      }
      r.connectors.push_back(std::move(c));
    }
    return r;
  } catch (const nlohmann::json::exception& e) {
    return fail(EINVAL, what + ": " + e.what());
  }
}

}  // namespace facet::output::display
