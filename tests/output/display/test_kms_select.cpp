// Connector / mode / CRTC selection on recorded DRM resource snapshots (fixtures/kms_*.json).
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "facet/output/display/kms_select.h"

namespace facet::output::display {
namespace {

KmsResources load(const std::string& name) {
  const std::string path = std::string(FACET_DISPLAY_FIXTURES) + "/" + name;
  std::ifstream in(path);
  EXPECT_TRUE(in) << path;
  auto r = kms_resources_from_json(nlohmann::json::parse(in), path);
  EXPECT_TRUE(r) << r.error().to_string();
  return r ? *r : KmsResources{};
}

const KmsMode& mode_of(const KmsResources& r, const KmsSelection& s) {
  return r.connectors[size_t(s.connector)].modes[size_t(s.mode)];
}
std::string name_of(const KmsResources& r, const KmsSelection& s) {
  const auto& c = r.connectors[size_t(s.connector)];
  return kms_connector_name(c.type, c.type_id);
}

TEST(KmsSelect, ConnectorNamesFollowTheKernel) {
  EXPECT_EQ(kms_connector_name(11, 1), "HDMI-A-1");
  EXPECT_EQ(kms_connector_name(15, 1), "Virtual-1");
  EXPECT_EQ(kms_connector_name(14, 2), "eDP-2");
  EXPECT_EQ(kms_connector_name(99, 1), "Unknown-1");
}

TEST(KmsSelect, Pi4PicksTheConnectedHdmiPortAndItsPreferredMode) {
  const auto r = load("kms_rpi4_tv_on_hdmi2.json");
  auto s = select_kms_output(r, {});
  ASSERT_TRUE(s) << s.error().to_string();
  EXPECT_EQ(name_of(r, *s), "HDMI-A-2");
  EXPECT_EQ(mode_of(r, *s).hdisplay, 3840);
  EXPECT_FALSE(s->mode_fallback);
  EXPECT_EQ(s->crtc_id, 96u);  // encoder 41: possible_crtcs 0x10 = bit 4 = crtcs[4]
  EXPECT_EQ(s->crtc_index, 4);
}

TEST(KmsSelect, ConfiguredSizeTakesTheFastestProgressiveMode) {
  const auto r = load("kms_rpi4_tv_on_hdmi2.json");
  KmsRequest q;
  ASSERT_TRUE(parse_kms_mode("1920x1080", q, "display.mode"));
  auto s = select_kms_output(r, q);
  ASSERT_TRUE(s);
  EXPECT_EQ(mode_of(r, *s).vrefresh, 60u);
  EXPECT_FALSE(mode_of(r, *s).interlaced());
  ASSERT_TRUE(parse_kms_mode("1920x1080@50", q, "display.mode"));
  s = select_kms_output(r, q);
  ASSERT_TRUE(s);
  EXPECT_EQ(mode_of(r, *s).vrefresh, 50u);
  EXPECT_EQ(mode_of(r, *s).hdisplay, 1920);
}

TEST(KmsSelect, UnofferedModeFallsBackToPreferredAndSaysSo) {
  const auto r = load("kms_rpi4_tv_on_hdmi2.json");
  KmsRequest q;
  q.width = 1280, q.height = 1024;
  auto s = select_kms_output(r, q);
  ASSERT_TRUE(s);
  EXPECT_TRUE(s->mode_fallback);
  EXPECT_TRUE(mode_of(r, *s).preferred());
}

TEST(KmsSelect, HdmiBeatsTheLitLaptopPanelAndGetsAFreeCrtc) {
  const auto r = load("kms_laptop_edp_and_hdmi.json");
  auto s = select_kms_output(r, {});
  ASSERT_TRUE(s);
  EXPECT_EQ(name_of(r, *s), "HDMI-A-1");
  EXPECT_EQ(mode_of(r, *s).vdisplay, 1200);
  EXPECT_EQ(s->crtc_id, 72u) << "CRTC 51 drives eDP-1";
  EXPECT_EQ(s->crtc_index, 1);
}

TEST(KmsSelect, ConfiguredConnectorKeepsItsCurrentCrtc) {
  const auto r = load("kms_laptop_edp_and_hdmi.json");
  KmsRequest q;
  q.connector = "eDP-1";
  auto s = select_kms_output(r, q);
  ASSERT_TRUE(s);
  EXPECT_EQ(name_of(r, *s), "eDP-1");
  EXPECT_EQ(s->crtc_id, 51u);
  EXPECT_EQ(s->encoder_id, 94u);
  q.connector = "DP-1";  // present but empty
  s = select_kms_output(r, q);
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error().code, ENODEV);
  EXPECT_NE(s.error().message.find("DP-1"), std::string::npos);
}

TEST(KmsSelect, VkmsVirtualConnector) {
  const auto r = load("kms_vkms.json");
  auto s = select_kms_output(r, {});
  ASSERT_TRUE(s);
  EXPECT_EQ(name_of(r, *s), "Virtual-1");
  EXPECT_EQ(mode_of(r, *s).hdisplay, 1024);
  EXPECT_EQ(s->crtc_id, 38u);
}

TEST(KmsSelect, NothingConnectedIsEnodevListingTheConnectors) {
  const auto r = load("kms_rpi_zero2_unplugged.json");
  auto s = select_kms_output(r, {});
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error().code, ENODEV);
  EXPECT_NE(s.error().message.find("HDMI-A-1 (disconnected)"), std::string::npos) << s.error().message;
}

TEST(KmsSelect, CompositeWhenHdmiIsUnplugged) {
  const auto r = load("kms_rpi_zero2_composite.json");
  auto s = select_kms_output(r, {});
  ASSERT_TRUE(s);
  EXPECT_EQ(name_of(r, *s), "Composite-1");
  EXPECT_TRUE(mode_of(r, *s).interlaced());
  EXPECT_EQ(s->crtc_id, 85u);
}

TEST(KmsSelect, DefaultModeWithoutPreferredIsTheLargestProgressive) {
  auto r = load("kms_rpi4_tv_on_hdmi2.json");
  for (auto& m : r.connectors[1].modes) m.type &= ~(1u << 3);
  r.connectors[1].modes.erase(r.connectors[1].modes.begin());  // drop the 4K mode
  auto s = select_kms_output(r, {});
  ASSERT_TRUE(s);
  EXPECT_EQ(mode_of(r, *s).hdisplay, 1920);
  EXPECT_EQ(mode_of(r, *s).vrefresh, 60u);
  EXPECT_FALSE(mode_of(r, *s).interlaced());
}

TEST(KmsSelect, ModeTextIsValidated) {
  KmsRequest q;
  EXPECT_TRUE(parse_kms_mode("1280x720@60", q, "m"));
  EXPECT_EQ(q.refresh_hz, 60);
  for (const char* bad : {"", "1280", "1280x", "x720", "1280x720@", "-5x3", "1280x720@60Hz"})
    EXPECT_FALSE(parse_kms_mode(bad, q, "display.mode")) << bad;
}

TEST(KmsSelect, JsonRoundTrip) {
  const auto r = load("kms_laptop_edp_and_hdmi.json");
  auto back = kms_resources_from_json(kms_resources_to_json(r), "round trip");
  ASSERT_TRUE(back);
  EXPECT_EQ(kms_resources_to_json(*back), kms_resources_to_json(r));
  EXPECT_FALSE(kms_resources_from_json(nlohmann::json::parse(R"({"crtcs": "x"})"), "bad"));
}

TEST(KmsSelect, RefreshFromTimings) {
  const auto r = load("kms_rpi4_tv_on_hdmi2.json");
  const auto& modes = r.connectors[1].modes;
  EXPECT_EQ(modes[1].refresh_mhz(), 60000u);  // 148.5 MHz / (2200 × 1125)
  EXPECT_EQ(modes[8].refresh_mhz(), 59940u);  // 720x480: 27 MHz / (858 × 525)
}

}  // namespace
}  // namespace facet::output::display
