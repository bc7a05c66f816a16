#include "fake_configfs.h"

#include <algorithm>
#include <cerrno>
#include <fstream>
#include <sstream>
#include <system_error>

namespace fs = std::filesystem;

namespace facet::test {
namespace {

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string part;
  while (std::getline(ss, part, '/')) {
    if (!part.empty()) out.push_back(part);
  }
  return out;
}

std::string trim(std::string s) {
  while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
  return s;
}

std::string read_all(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

std::string printable(const std::string& v) {
  bool text = std::all_of(v.begin(), v.end(), [](char c) { return c == '\n' || (c >= 32 && c < 127); });
  if (text) {
    std::string t = trim(v), one;  // a multi-line value (UVC dwFrameInterval) on one listing line
    for (char c : t) one += c == '\n' ? std::string("\\n") : std::string(1, c);
    return one;
  }
  std::string hex;
  char b[4];
  for (unsigned char c : v) {
    std::snprintf(b, sizeof b, "%02x", c);
    hex += b;
  }
  return "hex:" + hex;
}

}  // namespace

FakeConfigfs::FakeConfigfs(const fs::path& tmp, std::vector<std::string> udcs, std::set<std::string> modules)
    : tmp_(tmp.string()),
      root_((tmp / "config/usb_gadget").string()),
      udc_dir_((tmp / "udc").string()),
      dev_dir_((tmp / "dev").string()),
      modules_(std::move(modules)) {
  fs::create_directories(root_);
  fs::create_directories(udc_dir_);
  fs::create_directories(dev_dir_);
  for (const auto& u : udcs) fs::create_directories(fs::path(udc_dir_) / u);
}

output::usb::GadgetPaths FakeConfigfs::paths() const {
  output::usb::GadgetPaths p;
  p.configfs = root_;
  p.udc_class = udc_dir_;
  p.ffs_mount = dev_dir_ + "/ffs-facet";
  return p;
}

std::vector<std::string> FakeConfigfs::rel_parts(const std::string& path) const {
  if (path.rfind(root_ + "/", 0) != 0) return {};
  return split(path.substr(root_.size() + 1));
}

void FakeConfigfs::kernel_file(const std::string& path, const std::string& value) {
  std::ofstream(path, std::ios::binary) << value;
  kernel_made_.insert(path);
}

void FakeConfigfs::kernel_dir(const std::string& path) {
  fs::create_directory(path);
  kernel_made_.insert(path);
}

bool FakeConfigfs::linked(const std::string& function_dir) const {
  for (const auto& [link, target] : links_) {
    if (target == function_dir) return true;
  }
  return false;
}

int FakeConfigfs::make_dir(const std::string& path) {
  auto p = rel_parts(path);
  if (p.empty()) return EPERM;
  if (fs::exists(fs::symlink_status(path))) return EEXIST;
  if (!fs::is_directory(fs::path(path).parent_path())) return ENOENT;
  const size_t n = p.size();
  if (n == 1) {
    fs::create_directory(path);
    for (const char* a : {"idVendor", "idProduct", "bcdDevice", "bcdUSB", "bDeviceClass", "bDeviceSubClass",
                          "bDeviceProtocol", "bMaxPacketSize0", "max_speed"})
      kernel_file(path + "/" + a, "0x0000\n");
    kernel_file(path + "/UDC", "\n");
    for (const char* d : {"configs", "functions", "strings", "os_desc"}) kernel_dir(path + "/" + d);
    for (const char* a : {"use", "b_vendor_code", "qw_sign"}) kernel_file(path + "/os_desc/" + a, "0\n");
    return 0;
  }
  if (n == 3 && p[1] == "strings") {
    fs::create_directory(path);
    for (const char* a : {"manufacturer", "product", "serialnumber"}) kernel_file(path + "/" + a, "\n");
    return 0;
  }
  if (n == 3 && p[1] == "configs") {
    if (p[2].find('.') == std::string::npos) return EINVAL;  // "<label>.<number>"
    fs::create_directory(path);
    kernel_file(path + "/MaxPower", "500\n");
    kernel_file(path + "/bmAttributes", "0x80\n");
    kernel_dir(path + "/strings");
    return 0;
  }
  if (n == 5 && p[1] == "configs" && p[3] == "strings") {
    fs::create_directory(path);
    kernel_file(path + "/configuration", "\n");
    return 0;
  }
  if (n == 3 && p[1] == "functions") {
    auto dot = p[2].find('.');
    if (dot == std::string::npos || dot == 0 || dot + 1 == p[2].size()) return EINVAL;
    const std::string type = p[2].substr(0, dot);
    if (!modules_.count(type)) return ENOENT;  // no usb_f_<type>: the kernel finds no function type
    fs::create_directory(path);
    if (type == "hid") {
      for (const char* a : {"protocol", "subclass", "report_length", "no_out_endpoint"}) kernel_file(path + "/" + a, "0\n");
      kernel_file(path + "/report_desc");
      kernel_file(path + "/dev", "239:0\n");
    } else if (type == "ncm") {
      for (const char* a : {"dev_addr", "host_addr", "ifname", "qmult"}) kernel_file(path + "/" + a, "\n");
      kernel_dir(path + "/os_desc");
      kernel_dir(path + "/os_desc/interface.ncm");
      kernel_file(path + "/os_desc/interface.ncm/compatible_id", "\n");
      kernel_file(path + "/os_desc/interface.ncm/sub_compatible_id", "\n");
    } else if (type == "uvc") {
      for (const char* a : {"streaming_interval", "streaming_maxburst"}) kernel_file(path + "/" + a, a[10] == 'i' ? "1\n" : "0\n");
      kernel_file(path + "/streaming_maxpacket", "1024\n");
      kernel_file(path + "/function_name", "\n");
      for (const char* d : {"control", "control/header", "control/class", "control/class/fs", "control/class/ss",
                            "streaming", "streaming/header", "streaming/uncompressed", "streaming/mjpeg",
                            "streaming/class", "streaming/class/fs", "streaming/class/hs", "streaming/class/ss"})
        kernel_dir(path + "/" + d);
      kernel_file(path + "/control/bInterfaceNumber", "0\n");
      kernel_file(path + "/streaming/bInterfaceNumber", "1\n");
    }
    return 0;
  }
  // The UVC function's user-made groups (uvc_configfs.c): headers, formats and their frames.
  if (n >= 6 && p[1] == "functions" && p[2].rfind("uvc.", 0) == 0) {
    const std::string sub = p[3] + "/" + p[4];
    auto files = [&](std::initializer_list<const char*> names) {
      fs::create_directory(path);
      for (const char* a : names) kernel_file(path + "/" + a, "0\n");
      return 0;
    };
    if (n == 6 && sub == "control/header") return files({"bcdUVC", "dwClockFrequency"});
    if (n == 6 && sub == "streaming/header")
      return files({"bmInfo", "bTerminalLink", "bStillCaptureMethod", "bTriggerSupport", "bTriggerUsage"});
    if (n == 6 && sub == "streaming/uncompressed")
      return files({"bFormatIndex", "guidFormat", "bBitsPerPixel", "bDefaultFrameIndex", "bmaControls"});
    if (n == 6 && sub == "streaming/mjpeg") return files({"bFormatIndex", "bDefaultFrameIndex", "bmFlags", "bmaControls"});
    if (n == 7 && (sub == "streaming/uncompressed" || sub == "streaming/mjpeg"))
      return files({"bFrameIndex", "bmCapabilities", "wWidth", "wHeight", "dwMinBitRate", "dwMaxBitRate",
                    "dwMaxVideoFrameBufferSize", "dwDefaultFrameInterval", "dwFrameInterval"});
  }
  return EPERM;
}

int FakeConfigfs::remove_dir(const std::string& path) {
  auto p = rel_parts(path);
  if (p.empty() || kernel_made_.count(path)) return EPERM;  // default groups go with their parent
  if (!fs::is_directory(fs::symlink_status(path))) return ENOENT;
  if (linked(path)) return EBUSY;
  for (const auto& e : fs::recursive_directory_iterator(path)) {
    if (!kernel_made_.count(e.path().string())) return ENOTEMPTY;
  }
  for (auto it = kernel_made_.begin(); it != kernel_made_.end();) {
    it = it->rfind(path + "/", 0) == 0 ? kernel_made_.erase(it) : std::next(it);
  }
  fs::remove_all(path);
  return 0;
}

int FakeConfigfs::write_attr(const std::string& path, std::span<const uint8_t> bytes) {
  if (!kernel_made_.count(path) || !fs::is_regular_file(path)) return ENOENT;
  auto p = rel_parts(path);
  const std::string value(bytes.begin(), bytes.end());
  if (p.size() == 2 && p[1] == "UDC") {
    const std::string name = trim(value);
    if (!name.empty()) {
      if (trim(read_all(path)) == name) return EBUSY;
      if (!fs::exists(fs::path(udc_dir_) / name)) return ENODEV;
      for (const auto& g : fs::directory_iterator(root_)) {
        if (trim(read_all(g.path() / "UDC")) == name) return EBUSY;
      }
      const std::string functions = root_ + "/" + p[0] + "/functions";
      for (const auto& f : fs::directory_iterator(functions)) {
        const std::string fn = f.path().filename().string();
        if (fn.rfind("ffs.", 0) == 0 && linked(f.path().string()) && !ffs_ready_[fn.substr(4)]) return ENODEV;
      }
    } else if (trim(read_all(path)).empty()) {
      return ENODEV;  // unbinding an unbound gadget
    }
  } else if (p.size() >= 4 && p[1] == "functions" && linked(root_ + "/" + p[0] + "/functions/" + p[2]) &&
             p[2].rfind("hid.", 0) == 0) {
    return EBUSY;  // f_hid locks its attributes while linked
  } else if (p.size() == 8 && p[1] == "functions" && p[2].rfind("uvc.", 0) == 0 && p[3] == "streaming" &&
             linked(root_ + "/" + p[0] + "/functions/" + p[2] + "/streaming/" + p[4] + "/" + p[5])) {
    return EBUSY;  // a frame's attributes are locked once its format is linked into a header
  }
  std::ofstream(path, std::ios::binary | std::ios::trunc) << value;
  ++writes_;
  return 0;
}

int FakeConfigfs::read_attr(const std::string& path, std::string& out) {
  if (!fs::is_regular_file(path)) return ENOENT;
  out = read_all(path);
  return 0;
}

int FakeConfigfs::make_link(const std::string& target, const std::string& link) {
  auto lp = rel_parts(link);
  auto tp = rel_parts(target);
  if (lp.empty() || tp.empty()) return EPERM;
  if (!fs::is_directory(target)) return ENOENT;
  bool config_link = lp.size() == 4 && lp[1] == "configs" && tp.size() == 3 && tp[1] == "functions";
  bool os_desc_link = lp.size() == 3 && lp[1] == "os_desc" && tp.size() == 3 && tp[1] == "configs";
  // UVC: control/class/{fs,ss}/X → control/header/N, streaming/class/{fs,hs,ss}/X → streaming/header/N,
  // streaming/header/N/X → streaming/{uncompressed,mjpeg}/N, all inside one function.
  bool uvc_link = false;
  if (lp.size() >= 6 && tp.size() == 6 && lp[1] == "functions" && lp[2].rfind("uvc.", 0) == 0 && tp[2] == lp[2]) {
    const std::string from = lp[3] + "/" + lp[4], to = tp[3] + "/" + tp[4];
    uvc_link = (lp.size() == 7 && from == "control/class" && to == "control/header") ||
               (lp.size() == 7 && from == "streaming/class" && to == "streaming/header") ||
               (lp.size() == 7 && from == "streaming/header" && (to == "streaming/uncompressed" || to == "streaming/mjpeg"));
  }
  if (!config_link && !os_desc_link && !uvc_link) return EPERM;
  if (fs::exists(fs::symlink_status(link))) return EEXIST;
  fs::create_symlink(target, link);
  links_[link] = target;
  return 0;
}

int FakeConfigfs::remove_link(const std::string& link) {
  if (!fs::is_symlink(fs::symlink_status(link))) return ENOENT;
  fs::remove(link);
  links_.erase(link);
  return 0;
}

bool FakeConfigfs::exists(const std::string& path) { return fs::exists(fs::symlink_status(path)); }

bool FakeConfigfs::is_link(const std::string& path) { return fs::is_symlink(fs::symlink_status(path)); }

std::vector<std::string> FakeConfigfs::list(const std::string& dir) {
  std::vector<std::string> names;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

int FakeConfigfs::mount_functionfs(const std::string& instance, const std::string& dir) {
  if (mounts_.count(dir)) return EBUSY;
  bool found = false;
  for (const auto& g : fs::directory_iterator(root_)) {
    if (fs::is_directory(g.path() / "functions" / ("ffs." + instance))) found = true;
  }
  if (!found) return ENOENT;
  fs::create_directories(dir);
  std::ofstream(dir + "/ep0").flush();
  mounts_[dir] = instance;
  return 0;
}

int FakeConfigfs::unmount(const std::string& dir) {
  if (!mounts_.count(dir)) return EINVAL;
  fs::remove(dir + "/ep0");
  mounts_.erase(dir);
  return 0;
}

std::string FakeConfigfs::listing() const {
  std::vector<std::string> lines;
  for (const auto& e : fs::recursive_directory_iterator(root_)) {
    const std::string rel = e.path().string().substr(root_.size() + 1);
    if (e.is_symlink()) {
      std::string t = fs::read_symlink(e.path()).string();
      if (t.rfind(root_ + "/", 0) == 0) t = t.substr(root_.size() + 1);
      lines.push_back("l " + rel + " -> " + t);
    } else if (e.is_directory()) {
      lines.push_back("d " + rel);
    } else {
      lines.push_back("f " + rel + " = " + printable(read_all(e.path())));
    }
  }
  std::sort(lines.begin(), lines.end());
  std::string out;
  for (const auto& l : lines) out += l + "\n";
  return out;
}

}  // namespace facet::test
