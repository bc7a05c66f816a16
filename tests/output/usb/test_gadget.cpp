// The configfs gadget builder against a model of the kernel's configfs (fake_configfs.h).
#include <gtest/gtest.h>

#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "facet/output/hid.h"
#include "facet/output/usb/gadget.h"
#include "facet/output/usb/uvc.h"

#include <nlohmann/json.hpp>
#include "fake_configfs.h"

namespace fs = std::filesystem;
using namespace facet;
using namespace facet::output::usb;
using facet::test::FakeConfigfs;

namespace {

class TempDir {
 public:
  // In memory when the machine has /dev/shm (like configfs itself; a disk-backed /tmp makes the
  // crash-at-every-step test take seconds instead of a fraction of one).
  TempDir() {
    fs::path base = ::access("/dev/shm", W_OK) == 0 ? fs::path("/dev/shm") : fs::temp_directory_path();
    std::string t = (base / "facet-gadget-XXXXXX").string();
    path_ = ::mkdtemp(t.data());
  }
  ~TempDir() { fs::remove_all(path_); }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

GadgetSpec test_spec() {
  GadgetSpec s;
  s.serial = "QEMU-0000";
  MacPair m = mac_addresses_for(s.serial);
  s.ncm_dev_addr = m.device;
  s.ncm_host_addr = m.host;
  s.udc = "dummy_udc.0";
  return s;
}

std::string golden_path() { return std::string(FACET_USB_GOLDEN_DIR) + "/gadget_tree.txt"; }

std::string read_file(const std::string& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// Builds, mounts FunctionFS, lets the "daemon" write its descriptors, binds.
void bring_up(FakeConfigfs& k, Gadget& g, const GadgetSpec& spec) {
  ASSERT_TRUE(g.build(spec)) << g.build(spec).error().message;
  ASSERT_TRUE(g.mount_ffs());
  k.set_ffs_ready(spec.ffs_name, true);
  auto b = g.bind();
  ASSERT_TRUE(b) << b.error().message;
}

// Fails every operation from the n-th mutating one on with EIO: a crash in the middle of a build.
class CrashAfter final : public ConfigfsOps {
 public:
  CrashAfter(ConfigfsOps& inner, int n) : in_(inner), left_(n) {}
  int make_dir(const std::string& p) override { return step() ? in_.make_dir(p) : EIO; }
  int remove_dir(const std::string& p) override { return step() ? in_.remove_dir(p) : EIO; }
  int write_attr(const std::string& p, std::span<const uint8_t> b) override { return step() ? in_.write_attr(p, b) : EIO; }
  int read_attr(const std::string& p, std::string& o) override { return in_.read_attr(p, o); }
  int make_link(const std::string& t, const std::string& l) override { return step() ? in_.make_link(t, l) : EIO; }
  int remove_link(const std::string& l) override { return step() ? in_.remove_link(l) : EIO; }
  bool exists(const std::string& p) override { return in_.exists(p); }
  bool is_link(const std::string& p) override { return in_.is_link(p); }
  std::vector<std::string> list(const std::string& d) override { return in_.list(d); }
  int mount_functionfs(const std::string& i, const std::string& d) override { return step() ? in_.mount_functionfs(i, d) : EIO; }
  int unmount(const std::string& d) override { return step() ? in_.unmount(d) : EIO; }
  bool crashed() const { return left_ < 0; }

 private:
  bool step() { return --left_ >= 0; }
  ConfigfsOps& in_;
  int left_;
};

}  // namespace

TEST(UsbGadget, TreeMatchesGoldenListing) {
  TempDir t;
  FakeConfigfs k(t.path(), {"dummy_udc.0"});
  Gadget g(k, k.paths());
  bring_up(k, g, test_spec());
  const std::string listing = k.listing();
  if (std::getenv("FACET_UPDATE_GOLDEN")) std::ofstream(golden_path(), std::ios::binary) << listing;
  EXPECT_EQ(listing, read_file(golden_path())) << "regenerate with FACET_UPDATE_GOLDEN=1 after checking the diff";
  EXPECT_EQ(g.bound_udc(), "dummy_udc.0");
  EXPECT_TRUE(k.mounted(k.paths().ffs_mount));
}

TEST(UsbGadget, ReportDescriptorIsTheEncodersBytes) {
  TempDir t;
  FakeConfigfs k(t.path(), {"dummy_udc.0"});
  Gadget g(k, k.paths());
  bring_up(k, g, test_spec());
  std::string d = read_file(g.dir() + "/functions/hid.usb0/report_desc");
  auto want = output::hid::tracking_report_descriptor();
  EXPECT_EQ(std::vector<uint8_t>(d.begin(), d.end()), std::vector<uint8_t>(want.begin(), want.end()));
  EXPECT_EQ(read_file(g.dir() + "/functions/hid.usb0/report_length"), "80\n");
  EXPECT_EQ(read_file(g.dir() + "/idVendor"), "0x1209\n");
  EXPECT_EQ(read_file(g.dir() + "/idProduct"), "0x0001\n");
  EXPECT_EQ(read_file(g.dir() + "/strings/0x409/serialnumber"), "QEMU-0000\n");
}

TEST(UsbGadget, SecondBuildAndTeardownLeaveTheTreeAsTheFirst) {
  TempDir t;
  FakeConfigfs k(t.path(), {"dummy_udc.0"});
  const std::string empty = k.listing();
  EXPECT_EQ(empty, "");
  Gadget g(k, k.paths());
  bring_up(k, g, test_spec());
  const std::string first = k.listing();
  // A second start over a bound gadget (facetd restarted after a crash): same tree.
  Gadget again(k, k.paths());
  bring_up(k, again, test_spec());
  EXPECT_EQ(k.listing(), first);
  ASSERT_TRUE(again.unbind());
  EXPECT_EQ(again.bound_udc(), "");
  ASSERT_TRUE(again.teardown());
  EXPECT_EQ(k.listing(), empty);
  EXPECT_FALSE(k.mounted(k.paths().ffs_mount));
  // Teardown of nothing is fine, and a build after it gives the first tree again.
  EXPECT_TRUE(again.teardown());
  bring_up(k, again, test_spec());
  EXPECT_EQ(k.listing(), first);
}

TEST(UsbGadget, ACrashAtAnyStepLeavesATreeTheNextBuildCleansUp) {
  TempDir t;
  FakeConfigfs k(t.path(), {"dummy_udc.0"});
  std::string want;
  {
    Gadget g(k, k.paths());
    bring_up(k, g, test_spec());
    want = k.listing();
    ASSERT_TRUE(g.unbind());
    ASSERT_TRUE(g.teardown());
  }
  int crashes = 0;
  for (int n = 1; n < 200; ++n) {
    CrashAfter c(k, n);
    Gadget dying(c, k.paths());
    bool ok = dying.build(test_spec()) && dying.mount_ffs() && dying.bind();
    if (!c.crashed() && ok) break;  // n covers the whole start-up: every step was interrupted once
    ++crashes;
    Gadget next(k, k.paths());
    k.set_ffs_ready("facet", false);  // the dead daemon's ep0 went with it
    bring_up(k, next, test_spec());
    ASSERT_EQ(k.listing(), want) << "after a crash at mutating step " << n;
  }
  EXPECT_GT(crashes, 30);  // the build has that many steps; each was a crash point
}

TEST(UsbGadget, ConfigfsNotMountedSaysSo) {
  TempDir t;
  GadgetPaths p;
  p.configfs = (t.path() / "config/usb_gadget").string();
  p.udc_class = (t.path() / "udc").string();
  FakeConfigfs k(t.path() / "other", {});
  Gadget g(k, p);
  auto r = g.build(test_spec());
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, ENOENT);
  EXPECT_NE(r.error().message.find("configfs is not mounted"), std::string::npos) << r.error().message;
  EXPECT_NE(r.error().message.find(p.configfs), std::string::npos);
}

TEST(UsbGadget, ConfigfsWithoutLibcompositeSaysModprobe) {
  TempDir t;
  FakeConfigfs k(t.path(), {});
  GadgetPaths p = k.paths();
  p.configfs = (t.path() / "config/usb_gadget_absent").string();  // config/ exists and is not empty
  Gadget g(k, p);
  auto r = g.build(test_spec());
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("modprobe libcomposite"), std::string::npos) << r.error().message;
}

TEST(UsbGadget, MissingFunctionModuleIsNamed) {
  for (const char* missing : {"hid", "ncm", "ffs"}) {
    TempDir t;
    std::set<std::string> mods = {"hid", "ncm", "ffs"};
    mods.erase(missing);
    FakeConfigfs k(t.path(), {"dummy_udc.0"}, mods);
    Gadget g(k, k.paths());
    auto r = g.build(test_spec());
    ASSERT_FALSE(r) << missing;
    EXPECT_EQ(r.error().code, ENOENT);
    const std::string want = std::string("this one is usb_f_") + (std::string(missing) == "ffs" ? "fs" : missing);
    EXPECT_NE(r.error().message.find(want), std::string::npos) << r.error().message;
    EXPECT_NE(r.error().message.find("modprobe libcomposite"), std::string::npos);
  }
}

TEST(UsbGadget, AbsentUdcListsThePresentOnes) {
  TempDir t;
  FakeConfigfs k(t.path(), {"fe980000.usb"});
  Gadget g(k, k.paths());
  ASSERT_TRUE(g.build(test_spec()));
  auto r = g.bind();
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, ENODEV);
  EXPECT_NE(r.error().message.find("'dummy_udc.0'"), std::string::npos) << r.error().message;
  EXPECT_NE(r.error().message.find("present: fe980000.usb"), std::string::npos) << r.error().message;
}

TEST(UsbGadget, UdcBoundByAnotherGadgetIsBusy) {
  TempDir t;
  FakeConfigfs k(t.path(), {"dummy_udc.0"});
  GadgetSpec other = test_spec();
  other.name = "g1";
  other.ffs_name = "";
  Gadget g1(k, k.paths());
  bring_up(k, g1, other);
  Gadget g(k, k.paths());
  ASSERT_TRUE(g.build(test_spec()));
  ASSERT_TRUE(g.mount_ffs());
  k.set_ffs_ready("facet", true);
  auto r = g.bind();
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, EBUSY);
  EXPECT_NE(r.error().message.find("/g1"), std::string::npos) << r.error().message;
  // The other gadget was left alone.
  EXPECT_EQ(g1.bound_udc(), "dummy_udc.0");
}

TEST(UsbGadget, BindBeforeFunctionFsDescriptorsFails) {
  TempDir t;
  FakeConfigfs k(t.path(), {"dummy_udc.0"});
  Gadget g(k, k.paths());
  ASSERT_TRUE(g.build(test_spec()));
  ASSERT_TRUE(g.mount_ffs());
  auto r = g.bind();
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, ENODEV);
  EXPECT_NE(r.error().message.find("FunctionFS"), std::string::npos) << r.error().message;
}

TEST(UsbGadget, FunctionsCanBeLeftOut) {
  TempDir t;
  FakeConfigfs k(t.path(), {"dummy_udc.0"}, {"hid"});  // only usb_f_hid loaded: enough for this spec
  GadgetSpec s = test_spec();
  s.ncm = false;
  s.ffs_name = "";
  Gadget g(k, k.paths());
  ASSERT_TRUE(g.build(s));
  ASSERT_TRUE(g.bind());
  EXPECT_EQ(k.list(g.dir() + "/functions"), std::vector<std::string>{"hid.usb0"});
  EXPECT_EQ(k.list(g.dir() + "/os_desc"), (std::vector<std::string>{"b_vendor_code", "qw_sign", "use"}));
}

TEST(UsbGadget, RejectsBadSpecsNamingTheField) {
  TempDir t;
  FakeConfigfs k(t.path(), {"dummy_udc.0"});
  Gadget g(k, k.paths());
  GadgetSpec s = test_spec();
  s.serial = "";
  auto r = g.build(s);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("serial"), std::string::npos);
  s = test_spec();
  s.max_power_ma = 900;
  r = g.build(s);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("max_power_ma"), std::string::npos);
  EXPECT_EQ(k.listing(), "");  // nothing was created
}

TEST(UsbGadget, MacAddressesAreStableLocalAndDistinct) {
  MacPair a = mac_addresses_for("QEMU-0000"), b = mac_addresses_for("QEMU-0000"), c = mac_addresses_for("RPI-1");
  EXPECT_EQ(a.device, b.device);
  EXPECT_NE(a.device, c.device);
  EXPECT_NE(a.device, a.host);
  ASSERT_EQ(a.device.size(), 17u);
  EXPECT_EQ(a.device.substr(0, 9), "02:fa:ce:");  // 0x02: locally administered, unicast
  EXPECT_EQ(std::stoi(a.device.substr(15), nullptr, 16) & 1, 0);
  EXPECT_EQ(std::stoi(a.host.substr(15), nullptr, 16) & 1, 1);
}

namespace {
// The default sinks.uvc on a 640×480 YUYV camera at 30 fps: YUYV 640×480 (the camera's mode too)
// and MJPEG 1280×720, each at 30 and 15 fps.
GadgetSpec uvc_spec() {
  GadgetSpec s = test_spec();
  hal::CameraInfo cam;
  cam.width = 640;
  cam.height = 480;
  cam.fps = 30;
  cam.format = hal::PixelFormat::kYuyv;
  auto u = uvc_function_spec(*parse_uvc_options(nlohmann::json::object()), &cam);
  EXPECT_TRUE(u);
  s.uvc = std::make_shared<UvcFunctionSpec>(*u);
  return s;
}
}  // namespace

TEST(UsbGadget, UvcTreeMatchesGoldenListing) {
  TempDir t;
  FakeConfigfs k(t.path(), {"dummy_udc.0"});
  Gadget g(k, k.paths());
  bring_up(k, g, uvc_spec());
  const std::string listing = k.listing();
  const std::string golden = std::string(FACET_USB_GOLDEN_DIR) + "/gadget_uvc_tree.txt";
  if (std::getenv("FACET_UPDATE_GOLDEN")) std::ofstream(golden, std::ios::binary) << listing;
  EXPECT_EQ(listing, read_file(golden)) << "regenerate with FACET_UPDATE_GOLDEN=1 after checking the diff";
  const std::string f = g.dir() + "/functions/uvc.usb0";
  EXPECT_EQ(read_file(f + "/streaming_maxpacket"), "3072\n");
  EXPECT_EQ(read_file(f + "/streaming/uncompressed/u/640x480/dwFrameInterval"), "333333\n666667\n");
  EXPECT_TRUE(k.is_link(g.dir() + "/configs/c.1/uvc.usb0"));
  // Teardown removes every trace, and a crash at any step of a build with UVC is cleaned up too.
  ASSERT_TRUE(g.teardown());
  EXPECT_EQ(k.listing(), "");
  int crashes = 0;
  for (int n = 1; n < 300; ++n) {
    CrashAfter c(k, n);
    Gadget dying(c, k.paths());
    bool ok = dying.build(uvc_spec()) && dying.mount_ffs() && dying.bind();
    if (!c.crashed() && ok) break;
    ++crashes;
    Gadget next(k, k.paths());
    k.set_ffs_ready("facet", false);
    bring_up(k, next, uvc_spec());
    ASSERT_EQ(k.listing(), listing) << "after a crash at mutating step " << n;
  }
  EXPECT_GT(crashes, 60);
}

TEST(UsbGadget, UvcFrameAttributesAreWrittenBeforeTheFormatIsLinked) {
  // The model refuses frame attributes once their format is linked (as the kernel does, EBUSY):
  // a second build_uvc_function over the linked tree shows the order matters.
  TempDir t;
  FakeConfigfs k(t.path(), {"dummy_udc.0"});
  Gadget g(k, k.paths());
  bring_up(k, g, uvc_spec());
  auto r = build_uvc_function(k, g.dir() + "/functions/uvc.usb0", *uvc_spec().uvc);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, EBUSY);
  EXPECT_NE(r.error().message.find("wWidth"), std::string::npos) << r.error().message;
}
