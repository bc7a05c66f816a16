#include "facet/output/usb/gadget.h"

#include <dirent.h>
#include <fcntl.h>
#include <sys/mount.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>

#include "facet/hal/crc32.h"
#include "facet/output/hid.h"
#include "facet/output/usb/uvc.h"

namespace facet::output::usb {
namespace {

class SystemConfigfsOps final : public ConfigfsOps {
 public:
  int make_dir(const std::string& p) override { return ::mkdir(p.c_str(), 0755) == 0 ? 0 : errno; }
  int remove_dir(const std::string& p) override { return ::rmdir(p.c_str()) == 0 ? 0 : errno; }
  int write_attr(const std::string& p, std::span<const uint8_t> b) override {
    // configfs attributes take one write() each (a second write would be a second value).
    int fd = ::open(p.c_str(), O_WRONLY | O_CLOEXEC);
    if (fd < 0) return errno;
    ssize_t n = ::write(fd, b.data(), b.size());
    int e = n < 0 ? errno : (size_t(n) == b.size() ? 0 : EIO);
    if (::close(fd) != 0 && e == 0) e = errno;
    return e;
  }
  int read_attr(const std::string& p, std::string& out) override {
    int fd = ::open(p.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) return errno;
    char buf[4096];
    ssize_t n = ::read(fd, buf, sizeof buf);
    int e = n < 0 ? errno : 0;
    ::close(fd);
    if (e == 0) out.assign(buf, size_t(n));
    return e;
  }
  int make_link(const std::string& t, const std::string& l) override {
    return ::symlink(t.c_str(), l.c_str()) == 0 ? 0 : errno;
  }
  int remove_link(const std::string& l) override { return ::unlink(l.c_str()) == 0 ? 0 : errno; }
  bool exists(const std::string& p) override {
    struct stat st {};
    return ::lstat(p.c_str(), &st) == 0;
  }
  bool is_link(const std::string& p) override {
    struct stat st {};
    return ::lstat(p.c_str(), &st) == 0 && S_ISLNK(st.st_mode);
  }
  std::vector<std::string> list(const std::string& dir) override {
    std::vector<std::string> names;
    DIR* d = ::opendir(dir.c_str());
    if (!d) return names;
    while (dirent* e = ::readdir(d)) {
      if (std::strcmp(e->d_name, ".") != 0 && std::strcmp(e->d_name, "..") != 0) names.emplace_back(e->d_name);
    }
    ::closedir(d);
    std::sort(names.begin(), names.end());
    return names;
  }
  int mount_functionfs(const std::string& instance, const std::string& dir) override {
    if (::mkdir(dir.c_str(), 0755) != 0 && errno != EEXIST) return errno;
    return ::mount(instance.c_str(), dir.c_str(), "functionfs", 0, nullptr) == 0 ? 0 : errno;
  }
  int unmount(const std::string& dir) override { return ::umount2(dir.c_str(), 0) == 0 ? 0 : errno; }
};

std::string hex4(uint16_t v) {
  char b[8];
  std::snprintf(b, sizeof b, "0x%04x", v);
  return b;
}

std::string err_text(int e) { return errno_name(e) + " (" + std::strerror(e) + ")"; }

std::string trim(std::string s) {
  while (!s.empty() && (s.back() == '\n' || s.back() == ' ' || s.back() == '\0')) s.pop_back();
  return s;
}

// Function type → kernel module that provides it.
std::string module_for(const std::string& type) {
  if (type == "ffs") return "usb_f_fs";
  return "usb_f_" + type;
}

}  // namespace

ConfigfsOps& system_configfs_ops() {
  static SystemConfigfsOps ops;
  return ops;
}

MacPair mac_addresses_for(const std::string& serial) {
  uint32_t h = hal::crc32({reinterpret_cast<const uint8_t*>(serial.data()), serial.size()});
  char dev[18], host[18];
  unsigned a = (h >> 16) & 0xFF, b = (h >> 8) & 0xFF, c = h & 0xFE;
  std::snprintf(dev, sizeof dev, "02:fa:ce:%02x:%02x:%02x", a, b, c);
  std::snprintf(host, sizeof host, "02:fa:ce:%02x:%02x:%02x", a, b, c | 1);
  return {dev, host};
}

Result<void> Gadget::check_root() {
  if (fs_.exists(paths_.configfs)) return {};
  // .../usb_gadget appears when configfs is mounted and libcomposite is loaded.
  std::string parent = paths_.configfs.substr(0, paths_.configfs.find_last_of('/'));
  if (!parent.empty() && fs_.exists(parent) && !fs_.list(parent).empty()) {
    return fail(ENOENT, "usb gadget: '" + paths_.configfs +
                            "' does not exist: configfs is mounted but libcomposite is not loaded "
                            "(modprobe libcomposite)");
  }
  return fail(ENOENT, "usb gadget: '" + paths_.configfs + "' does not exist: configfs is not mounted (mount -t "
                      "configfs none " + (parent.empty() ? std::string("/sys/kernel/config") : parent) +
                      ") or libcomposite is not loaded (modprobe libcomposite)");
}

Result<void> Gadget::mkdir_(const std::string& path) {
  int e = fs_.make_dir(path);
  if (e != 0 && e != EEXIST) return fail(e, "usb gadget: mkdir '" + path + "': " + err_text(e));
  return {};
}

Result<void> Gadget::write_bytes_(const std::string& path, std::span<const uint8_t> bytes) {
  int e = fs_.write_attr(path, bytes);
  if (e != 0) return fail(e, "usb gadget: write '" + path + "': " + err_text(e));
  return {};
}

Result<void> Gadget::write_(const std::string& path, const std::string& text) {
  std::string line = text + "\n";
  return write_bytes_(path, {reinterpret_cast<const uint8_t*>(line.data()), line.size()});
}

Result<void> Gadget::make_function_(const std::string& type, const std::string& instance) {
  std::string path = dir() + "/functions/" + type + "." + instance;
  int e = fs_.make_dir(path);
  if (e == ENOENT) {
    return fail(ENOENT, "usb gadget: mkdir '" + path + "': the kernel has no '" + type +
                            "' gadget function: load its module (modprobe libcomposite usb_f_hid usb_f_ncm "
                            "usb_f_fs; this one is " + module_for(type) + ")");
  }
  if (e != 0 && e != EEXIST) return fail(e, "usb gadget: mkdir '" + path + "': " + err_text(e));
  return {};
}

Result<void> Gadget::build(const GadgetSpec& spec) {
  if (spec.name.empty() || spec.name.find('/') != std::string::npos)
    return fail(EINVAL, "usb gadget: name '" + spec.name + "' must be a non-empty folder name");
  if (spec.serial.empty()) return fail(EINVAL, "usb gadget: the serial number is empty (board device.serial)");
  if (spec.max_power_ma < 2 || spec.max_power_ma > 500)
    return fail(EINVAL, "usb gadget: max_power_ma " + std::to_string(spec.max_power_ma) + " is outside 2..500");
  if (spec.ncm && (spec.ncm_dev_addr.empty() || spec.ncm_host_addr.empty()))
    return fail(EINVAL, "usb gadget: ncm needs both MAC addresses (mac_addresses_for)");
  if (auto r = check_root(); !r) return r;
  // Whatever an earlier run left under this name (bound, half-built) goes first.
  spec_ = spec;
  if (fs_.exists(dir())) {
    if (auto r = teardown(); !r) return r;
  }
  const std::string g = dir();
  if (auto r = mkdir_(g); !r) return r;
  struct Attr {
    const char* name;
    std::string value;
  };
  const Attr dev_attrs[] = {
      {"idVendor", hex4(spec.vid)},  {"idProduct", hex4(spec.pid)},   {"bcdDevice", hex4(spec.bcd_device)},
      {"bcdUSB", "0x0200"},          {"bDeviceClass", "0xEF"},        {"bDeviceSubClass", "0x02"},
      {"bDeviceProtocol", "0x01"},
  };
  for (const auto& a : dev_attrs) {
    if (auto r = write_(g + "/" + a.name, a.value); !r) return r;
  }
  if (auto r = mkdir_(g + "/strings/0x409"); !r) return r;
  if (auto r = write_(g + "/strings/0x409/manufacturer", spec.manufacturer); !r) return r;
  if (auto r = write_(g + "/strings/0x409/product", spec.product); !r) return r;
  if (auto r = write_(g + "/strings/0x409/serialnumber", spec.serial); !r) return r;
  const std::string c = g + "/configs/c.1";
  if (auto r = mkdir_(c); !r) return r;
  if (auto r = write_(c + "/MaxPower", std::to_string(spec.max_power_ma)); !r) return r;
  if (auto r = write_(c + "/bmAttributes", "0x80"); !r) return r;
  if (auto r = mkdir_(c + "/strings/0x409"); !r) return r;
  if (auto r = write_(c + "/strings/0x409/configuration", "facet"); !r) return r;

  std::vector<std::string> links;
  if (spec.hid) {
    if (auto r = make_function_("hid", "usb0"); !r) return r;
    const std::string f = g + "/functions/hid.usb0";
    if (auto r = write_(f + "/protocol", "0"); !r) return r;
    if (auto r = write_(f + "/subclass", "0"); !r) return r;
    if (auto r = write_(f + "/report_length", std::to_string(hid::kTrackingReportSize)); !r) return r;
    if (auto r = write_bytes_(f + "/report_desc", hid::tracking_report_descriptor()); !r) return r;
    // Report 1 is input only: no interrupt OUT endpoint (f_hid adds one unless told otherwise).
    if (auto r = write_(f + "/no_out_endpoint", "1"); !r) return r;
    links.push_back("hid.usb0");
  }
  if (spec.ncm) {
    if (auto r = make_function_("ncm", "usb0"); !r) return r;
    const std::string f = g + "/functions/ncm.usb0";
    if (auto r = write_(f + "/dev_addr", spec.ncm_dev_addr); !r) return r;
    if (auto r = write_(f + "/host_addr", spec.ncm_host_addr); !r) return r;
    // Windows binds its inbox NCM driver (UsbNcm) through this Microsoft OS compatible ID.
    if (auto r = write_(f + "/os_desc/interface.ncm/compatible_id", "WINNCM"); !r) return r;
    links.push_back("ncm.usb0");
  }
  if (!spec.ffs_name.empty()) {
    if (auto r = make_function_("ffs", spec.ffs_name); !r) return r;
    links.push_back("ffs." + spec.ffs_name);
  }
  if (spec.uvc) {
    if (auto r = make_function_("uvc", "usb0"); !r) return r;
    if (auto r = build_uvc_function(fs_, g + "/functions/uvc.usb0", *spec.uvc); !r) return r;
    links.push_back("uvc.usb0");
  }
  for (const auto& l : links) {
    int e = fs_.make_link(g + "/functions/" + l, c + "/" + l);
    if (e != 0 && e != EEXIST)
      return fail(e, "usb gadget: link '" + c + "/" + l + "': " + err_text(e));
  }
  // Microsoft OS descriptors: Windows reads the compatible IDs (WINNCM for NCM, WINUSB for the
  // FunctionFS control interface) through them.
  if (spec.ncm || !spec.ffs_name.empty()) {
    if (auto r = write_(g + "/os_desc/use", "1"); !r) return r;
    if (auto r = write_(g + "/os_desc/b_vendor_code", "0xcd"); !r) return r;
    if (auto r = write_(g + "/os_desc/qw_sign", "MSFT100"); !r) return r;
    int e = fs_.make_link(c, g + "/os_desc/c.1");
    if (e != 0 && e != EEXIST) return fail(e, "usb gadget: link '" + g + "/os_desc/c.1': " + err_text(e));
  }
  return {};
}

Result<void> Gadget::mount_ffs() {
  if (spec_.ffs_name.empty()) return {};
  int e = fs_.mount_functionfs(spec_.ffs_name, paths_.ffs_mount);
  if (e == EBUSY) {
    ffs_mounted_ = true;  // already mounted (an earlier run's mount survived)
    return {};
  }
  if (e != 0) {
    return fail(e, "usb gadget: mount -t functionfs " + spec_.ffs_name + " " + paths_.ffs_mount + ": " +
                       err_text(e) + (e == ENODEV ? " (modprobe usb_f_fs)" : ""));
  }
  ffs_mounted_ = true;
  return {};
}

Result<void> Gadget::check_udc() {
  if (spec_.udc.empty()) return fail(ENODEV, "usb gadget: the board names no UDC (usb.udc): nothing to bind to");
  if (!fs_.exists(paths_.udc_class + "/" + spec_.udc)) {
    std::string present;
    for (const auto& n : fs_.list(paths_.udc_class)) present += (present.empty() ? "" : ", ") + n;
    return fail(ENODEV, "usb gadget: UDC '" + spec_.udc + "' is not in " + paths_.udc_class + " (present: " +
                            (present.empty() ? "none; is the controller's driver (dwc2, dummy_hcd) loaded?" : present) +
                            ")");
  }
  for (const auto& other : fs_.list(paths_.configfs)) {
    if (other == spec_.name) continue;
    std::string udc;
    if (fs_.read_attr(paths_.configfs + "/" + other + "/UDC", udc) == 0 && trim(udc) == spec_.udc) {
      return fail(EBUSY, "usb gadget: UDC '" + spec_.udc + "' is busy: gadget '" + paths_.configfs + "/" + other +
                             "' is bound to it (echo '' > " + paths_.configfs + "/" + other + "/UDC)");
    }
  }
  return {};
}

Result<void> Gadget::bind() {
  if (auto r = check_udc(); !r) return r;
  const std::string line = spec_.udc + "\n";
  int e = fs_.write_attr(dir() + "/UDC", {reinterpret_cast<const uint8_t*>(line.data()), line.size()});
  if (e == 0) return {};
  std::string why = err_text(e);
  if (e == EBUSY) why += ": the UDC is bound to another gadget";
  if (e == ENODEV || e == EIO) why += ": a FunctionFS instance without descriptors yet, or the UDC went away";
  return fail(e, "usb gadget: bind '" + dir() + "/UDC' to " + spec_.udc + ": " + why);
}

std::string Gadget::bound_udc() {
  std::string udc;
  if (fs_.read_attr(dir() + "/UDC", udc) != 0) return "";
  return trim(udc);
}

Result<void> Gadget::unbind() {
  if (!fs_.exists(dir()) || bound_udc().empty()) return {};
  static const uint8_t kNewline[] = {'\n'};
  int e = fs_.write_attr(dir() + "/UDC", kNewline);
  if (e != 0 && e != ENODEV) return fail(e, "usb gadget: unbind '" + dir() + "/UDC': " + err_text(e));
  return {};
}

Result<void> Gadget::teardown_dir_(const std::string& g) {
  auto rm_dir = [&](const std::string& p) -> Result<void> {
    int e = fs_.remove_dir(p);
    if (e != 0 && e != ENOENT) return fail(e, "usb gadget: rmdir '" + p + "': " + err_text(e));
    return {};
  };
  auto rm_links = [&](const std::string& d) -> Result<void> {
    for (const auto& n : fs_.list(d)) {
      const std::string p = d + "/" + n;
      if (!fs_.is_link(p)) continue;
      int e = fs_.remove_link(p);
      if (e != 0 && e != ENOENT) return fail(e, "usb gadget: unlink '" + p + "': " + err_text(e));
    }
    return {};
  };
  if (auto r = rm_links(g + "/os_desc"); !r) return r;
  for (const auto& c : fs_.list(g + "/configs")) {
    const std::string cd = g + "/configs/" + c;
    if (auto r = rm_links(cd); !r) return r;
    for (const auto& lang : fs_.list(cd + "/strings")) {
      if (auto r = rm_dir(cd + "/strings/" + lang); !r) return r;
    }
    if (auto r = rm_dir(cd); !r) return r;
  }
  for (const auto& f : fs_.list(g + "/functions")) {
    if (f.rfind("ffs.", 0) == 0) {
      // A mounted FunctionFS instance keeps its function; the mount point is ours to release.
      int e = fs_.unmount(paths_.ffs_mount);
      if (e != 0 && e != EINVAL && e != ENOENT)
        return fail(e, "usb gadget: umount '" + paths_.ffs_mount + "': " + err_text(e));
      ffs_mounted_ = false;
    }
    if (f.rfind("uvc.", 0) == 0) {
      if (auto r = teardown_uvc_function(fs_, g + "/functions/" + f); !r) return r;
    }
    if (auto r = rm_dir(g + "/functions/" + f); !r) return r;
  }
  for (const auto& lang : fs_.list(g + "/strings")) {
    if (auto r = rm_dir(g + "/strings/" + lang); !r) return r;
  }
  return rm_dir(g);
}

Result<void> Gadget::teardown() {
  if (!fs_.exists(dir())) {
    if (ffs_mounted_) fs_.unmount(paths_.ffs_mount);
    ffs_mounted_ = false;
    return {};
  }
  if (auto r = unbind(); !r) return r;
  return teardown_dir_(dir());
}

}  // namespace facet::output::usb
