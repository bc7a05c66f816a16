#pragma once
// The composite USB gadget in configfs (DESIGN §4, §4.1; kernel Documentation/usb/gadget_configfs.rst).
//
// Life cycle, in this order:
//   Gadget g(fs, paths);  g.build(spec)   tears down any tree named spec.name left by an earlier run
//                                          (bound or half-built), then creates the gadget unbound:
//                                          IDs, strings, config c.1, the enabled functions, links
//   g.mount_ffs()                          mounts the FunctionFS instance (functions/ffs.<ffs_name>)
//                                          at paths.ffs_mount; the caller then writes its descriptors
//                                          to ep0 (usb/ffs.h) — the UDC must not be bound before that
//   g.bind()                               writes the UDC name last
//   g.unbind(); g.teardown()               unbind first, then remove links, functions, strings,
//                                          configs and the gadget (unmounting FunctionFS)
// The tree built for one spec (golden listing in tests/output/usb):
//   <root>/<name>/ idVendor idProduct bcdDevice bcdUSB=0x0200 bDeviceClass=0xEF (IAD, misc)
//     bDeviceSubClass=0x02 bDeviceProtocol=0x01
//     strings/0x409/{manufacturer,product,serialnumber}
//     configs/c.1/{MaxPower,bmAttributes=0x80} configs/c.1/strings/0x409/configuration
//     functions/hid.usb0/{protocol=0,subclass=0,report_length=80,report_desc,no_out_endpoint=1}
//     functions/ncm.usb0/{dev_addr,host_addr}
//     functions/ffs.<ffs_name>/                 (head tracker HID + vendor control interfaces)
//     os_desc/{use=1,b_vendor_code=0xcd,qw_sign=MSFT100} + os_desc/c.1 → configs/c.1, when ncm or
//       FunctionFS is on, and functions/ncm.usb0/os_desc/interface.ncm/compatible_id=WINNCM
//       (Windows binds its inbox NCM driver through that ID, and WinUSB through the FunctionFS
//       function's own WINUSB ID, usb/ffs.h)
//     functions/uvc.usb0/                      (when spec.uvc: the tree of usb/uvc.h build_uvc_function)
//     configs/c.1/{hid.usb0,ncm.usb0,ffs.<ffs_name>,uvc.usb0} → the functions (in that order)
//
// Errors (each names the path and what to do): the configfs root missing (configfs not mounted or
// libcomposite not loaded), a function type the kernel does not know (ENOENT from mkdir: names
// `modprobe usb_f_<type>`), the UDC absent (ENODEV, lists the UDCs present) or bound to another
// gadget (EBUSY, names it).
//
// Ownership: Gadget borrows the ConfigfsOps (must outlive it). The destructor does NOT tear down:
// facetd calls unbind()/teardown() on its way out, and a crash leaves the tree for the next build().
// Thread safety: none; one thread (facetd start-up and shutdown) drives it.

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "facet/hal/error.h"

namespace facet::output::usb {

struct UvcFunctionSpec;  // usb/uvc.h

inline constexpr uint16_t kDefaultVid = 0x1209;  // pid.codes
inline constexpr uint16_t kDefaultPid = 0x0001;  // pid.codes test PID (a product needs its own)

struct GadgetSpec {
  std::string name = "facet";        // folder under the configfs root
  uint16_t vid = kDefaultVid, pid = kDefaultPid;
  uint16_t bcd_device = 0x0100;
  std::string manufacturer = "facet";
  std::string product = "facet face tracker";
  std::string serial;                // from the board's device layer; must not be empty
  int max_power_ma = 250;            // 2..500 (configfs MaxPower, mA)
  bool hid = true;                   // f_hid, report 1 (/dev/hidgN)
  bool ncm = true;
  std::string ncm_dev_addr, ncm_host_addr;  // "02:xx:xx:xx:xx:xx"; see mac_addresses_for()
  std::string ffs_name = "facet";    // FunctionFS instance; "" = no FunctionFS function
  std::string udc;                   // controller under /sys/class/udc; "" = build but never bind
  // The webcam (usb/uvc.h): functions/uvc.usb0, linked after the others; null = none.
  std::shared_ptr<const UvcFunctionSpec> uvc;
};

struct GadgetPaths {
  std::string configfs = "/sys/kernel/config/usb_gadget";
  std::string udc_class = "/sys/class/udc";
  std::string ffs_mount = "/dev/ffs-facet";  // where mount_ffs() mounts the FunctionFS instance
};

// Stable, locally administered MAC addresses for NCM derived from the serial (device, host):
// 02:fa:ce:hh:hh:hh with the low bit of the last byte 0 for the device and 1 for the host.
struct MacPair {
  std::string device, host;
};
MacPair mac_addresses_for(const std::string& serial);

// The filesystem operations Gadget uses. system_configfs_ops() is the real one; tests give a
// model of the kernel's configfs over a temporary folder. Paths are absolute. Each returns 0 or
// an errno value (never throws, never sets errno for the caller).
class ConfigfsOps {
 public:
  virtual ~ConfigfsOps() = default;
  virtual int make_dir(const std::string& path) = 0;      // EEXIST if present
  virtual int remove_dir(const std::string& path) = 0;
  virtual int write_attr(const std::string& path, std::span<const uint8_t> bytes) = 0;
  virtual int read_attr(const std::string& path, std::string& out) = 0;
  virtual int make_link(const std::string& target, const std::string& link) = 0;
  virtual int remove_link(const std::string& link) = 0;
  virtual bool exists(const std::string& path) = 0;        // lstat() succeeds
  virtual bool is_link(const std::string& path) = 0;
  virtual std::vector<std::string> list(const std::string& dir) = 0;  // names, sorted; [] if none
  virtual int mount_functionfs(const std::string& instance, const std::string& dir) = 0;
  virtual int unmount(const std::string& dir) = 0;        // EINVAL if nothing is mounted there
};
ConfigfsOps& system_configfs_ops();

class Gadget {
 public:
  Gadget(ConfigfsOps& fs, GadgetPaths paths) : fs_(fs), paths_(std::move(paths)) {}

  Result<void> build(const GadgetSpec& spec);
  Result<void> mount_ffs();
  Result<void> bind();
  Result<void> unbind();    // no-op when not bound
  Result<void> teardown();  // removes every trace of spec.name (also a half-built tree)

  // The gadget's folder (<configfs>/<name>) and the FunctionFS mount point.
  std::string dir() const { return paths_.configfs + "/" + spec_.name; }
  const GadgetPaths& paths() const { return paths_; }
  // The UDC the gadget is bound to ("" when unbound), read back from configfs.
  std::string bound_udc();

 private:
  Result<void> check_root();
  Result<void> check_udc();
  Result<void> mkdir_(const std::string& path);
  Result<void> write_(const std::string& path, const std::string& text);
  Result<void> write_bytes_(const std::string& path, std::span<const uint8_t> bytes);
  Result<void> make_function_(const std::string& type, const std::string& instance);
  Result<void> teardown_dir_(const std::string& gadget_dir);

  ConfigfsOps& fs_;
  GadgetPaths paths_;
  GadgetSpec spec_;
  bool ffs_mounted_ = false;
};

}  // namespace facet::output::usb
