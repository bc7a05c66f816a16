// facetd's answers to the USB control channel (FacetdControl) and its gadget/sink wiring, with the
// config validation of config.cpp and the atomic save of config_store.cpp.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "facet/firmware/config_store.h"
#include "facet/output/usb/control.h"
#include "sink_validator_fixture.h"
#include "test_data.h"
#include "usb_peripheral.h"

using namespace facet;
using namespace facet::firmware;
using nlohmann::json;

namespace {

BoardProfile board(bool device) {
  BoardProfile b;
  b.name = device ? "qemu" : "host";
  b.udc = device ? "dummy_udc.0" : "";
  b.device.serial = "QEMU-0000";
  if (device) b.update = UpdateSlots{"/a", "/b", "/state"};
  return b;
}

json running() { return json{{"schema_version", 1}, {"log_level", "info"}, {"sinks", {{"vmc", {{"port", 39539}}}}}}; }

}  // namespace

TEST(UsbControl, ConfigSetValidatesThroughTheSchemaAndStages) {
  FacetdControl c(board(true), running(), "", test::fake_sink_validator());
  auto bad = c.config_set({{"log_level", "loud"}});
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error().code, EINVAL);
  EXPECT_NE(bad.error().message.find("log_level"), std::string::npos) << bad.error().message;
  auto ro = c.config_set({{"device", {{"serial", "X"}}}});
  ASSERT_FALSE(ro);
  EXPECT_EQ(ro.error().code, EPERM);
  auto sink = c.config_set({{"sinks", {{"vmc", {{"port", 70000}}}}}});
  ASSERT_FALSE(sink);
  EXPECT_NE(sink.error().message.find("sinks.vmc: port: out of range"), std::string::npos) << sink.error().message;
  auto ok = c.config_set({{"log_level", "debug"}});
  ASSERT_TRUE(ok) << ok.error().message;
  EXPECT_EQ((*ok)["config"]["log_level"], "debug");
  // A second patch builds on the staged one.
  auto ok2 = c.config_set({{"status_interval_ms", 500}});
  ASSERT_TRUE(ok2);
  EXPECT_EQ((*ok2)["config"]["log_level"], "debug");
  auto got = c.config_get();
  EXPECT_EQ((*got)["config"]["log_level"], "info");  // the running one is unchanged until apply
  EXPECT_TRUE((*got)["staged"]);
  EXPECT_EQ(c.requested(), AfterControl::kNothing);
}

TEST(UsbControl, ApplySavesAtomicallyAndAsksForARestart) {
  const std::string dir = test::scratch_dir("usb_control_apply");
  const std::string path = dir + "/config.json";
  std::filesystem::remove(path);
  FacetdControl c(board(true), running(), path, test::fake_sink_validator());
  auto none = c.config_apply(nullptr);
  ASSERT_FALSE(none);
  EXPECT_EQ(none.error().code, ENOENT);
  ASSERT_TRUE(c.config_set({{"log_level", "warn"}}));
  auto r = c.config_apply(nullptr);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_EQ((*r)["saved"], path);
  EXPECT_EQ(c.requested(), AfterControl::kRestart);
  auto loaded = load_config(path, test::fake_sink_validator());
  ASSERT_TRUE(loaded) << loaded.error().message;
  EXPECT_EQ(loaded->config.log_level, LogLevel::kWarn);
  // A whole document that does not validate is refused and nothing is written.
  json doc = running();
  doc["camera"] = {{"timeout_ms", 1}};
  auto bad = c.config_apply(&doc);
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("camera.timeout_ms"), std::string::npos) << bad.error().message;
  EXPECT_EQ(load_config(path, test::fake_sink_validator())->config.log_level, LogLevel::kWarn);
  json ro = running();
  ro["device"] = json::object();
  EXPECT_EQ(c.config_apply(&ro).error().code, EPERM);
}

TEST(UsbControl, HostBoardRefusesApplyAndReboot) {
  FacetdControl c(board(false), running(), "", test::fake_sink_validator());
  ASSERT_TRUE(c.config_set({{"log_level", "warn"}}));
  auto r = c.config_apply(nullptr);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, EROFS);
  auto rb = c.reboot();
  ASSERT_FALSE(rb);
  EXPECT_EQ(rb.error().code, EPERM);
  EXPECT_EQ(c.requested(), AfterControl::kNothing);
  // Without a loop, stats and recenter say so instead of crashing.
  EXPECT_EQ(c.stats().error().code, EAGAIN);
  EXPECT_EQ(c.recenter().error().code, EAGAIN);
  auto st = c.status();
  ASSERT_TRUE(st);
  EXPECT_EQ((*st)["board"], "host");
  EXPECT_EQ((*st)["state"], "starting");
  EXPECT_EQ((*st)["serial"], "QEMU-0000");
}

TEST(UsbControl, DeviceBoardAcceptsReboot) {
  FacetdControl c(board(true), running(), "", test::fake_sink_validator());
  ASSERT_TRUE(c.reboot());
  EXPECT_EQ(c.requested(), AfterControl::kReboot);
}

TEST(UsbControl, OverTheWireThroughTheServer) {
  FacetdControl c(board(true), running(), "", test::fake_sink_validator());
  output::usb::ControlServer s(c);
  output::usb::Frame f;
  f.op = uint8_t(output::usb::Op::kConfigSet);
  f.seq = 1;
  f.payload = R"({"tracker": {"detect_every": -3}})";
  auto out = s.feed(output::usb::encode_frame(f), 0);
  ASSERT_EQ(out.size(), 1u);
  output::usb::FrameParser p;
  p.push(out[0], 0);
  auto ev = p.next(0);
  ASSERT_EQ(ev.kind, output::usb::FrameParser::Event::Kind::kFrame);
  EXPECT_EQ(ev.frame.status, EINVAL);
  EXPECT_NE(ev.frame.payload.find("tracker.detect_every"), std::string::npos) << ev.frame.payload;
}

TEST(UsbWiring, GadgetSpecFromTheBoardAndNetworkDefaults) {
  UsbConfig u;
  u.control = false;
  auto s = gadget_spec(board(true), u);
  EXPECT_EQ(s.serial, "QEMU-0000");
  EXPECT_EQ(s.vid, 0x1209);
  EXPECT_EQ(s.udc, "dummy_udc.0");
  EXPECT_EQ(s.ffs_name, "facet");  // the head tracker still needs FunctionFS
  u.head_tracker = false;
  EXPECT_EQ(gadget_spec(board(true), u).ffs_name, "");
  std::vector<SinkConfig> sinks = {{"vmc", true, 2, json::object()},
                                   {"osf", true, 2, json{{"host", "10.0.0.5"}}},
                                   {"file", true, 2, json{{"path", "x.jsonl"}}}};
  default_network_hosts(sinks);
  EXPECT_EQ(sinks[0].options["host"], "169.254.77.2");
  EXPECT_EQ(sinks[1].options["host"], "10.0.0.5");  // an explicit host stays
  EXPECT_FALSE(sinks[2].options.contains("host"));
}

TEST(UsbWiring, StartWithoutUdcNamesTheBoardField) {
  FacetdControl c(board(false), running(), "", test::fake_sink_validator());
  auto p = UsbPeripheral::start(board(false), UsbConfig{}, c);
  ASSERT_FALSE(p);
  EXPECT_EQ(p.error().code, ENODEV);
  EXPECT_NE(p.error().message.find("usb.udc"), std::string::npos);
}

namespace {

test::CommandResult run_gadget_tool(const std::string& args) {
  return test::run_command(std::string(FACET_GADGET_PATH) + " " + args);
}

}  // namespace

TEST(FacetGadgetTool, UsageAndErrorsNameWhatIsWrong) {
  auto help = run_gadget_tool("--help");
  EXPECT_EQ(help.status, 0);
  EXPECT_NE(help.out.find("facet-gadget up"), std::string::npos);
  EXPECT_EQ(run_gadget_tool("sideways").status, 2);
  EXPECT_EQ(run_gadget_tool("up --frobnicate").status, 2);
  const std::string dir = test::scratch_dir("facet_gadget_tool");
  std::filesystem::remove_all(dir + "/absent");
  auto absent = run_gadget_tool("up --board qemu --configfs " + dir + "/absent");
  EXPECT_EQ(absent.status, 1);
  EXPECT_NE(absent.out.find("configfs is not mounted"), std::string::npos) << absent.out;
  // A plain folder is not configfs: the kernel's attribute files are not there, and the error says
  // which one (the real system calls, not the tests' model).
  std::filesystem::remove_all(dir + "/plain");
  std::filesystem::create_directories(dir + "/plain");
  auto plain = run_gadget_tool("up --board qemu --configfs " + dir + "/plain");
  EXPECT_EQ(plain.status, 1);
  EXPECT_NE(plain.out.find("write '" + dir + "/plain/facet/idVendor'"), std::string::npos) << plain.out;
  auto down = run_gadget_tool("down --board qemu --configfs " + dir + "/plain");
  EXPECT_EQ(down.status, 0) << down.out;
  EXPECT_FALSE(std::filesystem::exists(dir + "/plain/facet"));
}
