#pragma once
// A model of the kernel's configfs gadget tree over a temporary folder, for the gadget tests.
// What the kernel does and a plain folder does not, modelled here (Linux 6.1 gadget configfs):
//   * mkdir of a gadget, string language, config or function creates the attribute files and
//     default groups the kernel creates (idVendor…, strings/, configs/, functions/, os_desc/, …);
//     mkdir of a function whose type has no loaded module fails ENOENT; mkdir anywhere else EPERM;
//   * rmdir succeeds only when every remaining entry is one the kernel created (ENOTEMPTY
//     otherwise) and nothing links to the item (EBUSY);
//   * attributes cannot be created by writing (ENOENT); a function's attributes cannot change
//     while it is linked into a config (EBUSY);
//   * UDC: "" unbinds; a name must exist in the UDC class folder (ENODEV), be bound by no gadget
//     (EBUSY), and every linked FunctionFS instance must have its descriptors (ENODEV);
//   * mount_functionfs needs an ffs.<instance> function (ENOENT) and creates ep0.
// Not modelled: attribute value checks (the kernel parses numbers), the ep0 protocol, os_desc rules.

#include <filesystem>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "facet/output/usb/gadget.h"

namespace facet::test {

class FakeConfigfs final : public output::usb::ConfigfsOps {
 public:
  // Creates <tmp>/config/usb_gadget, <tmp>/udc/<each udc>, <tmp>/dev.
  FakeConfigfs(const std::filesystem::path& tmp, std::vector<std::string> udcs,
               std::set<std::string> modules = {"hid", "ncm", "ffs", "uvc"});

  output::usb::GadgetPaths paths() const;
  std::string root() const { return root_; }
  // Marks a FunctionFS instance as having written its descriptors (the daemon's part).
  void set_ffs_ready(const std::string& instance, bool ready) { ffs_ready_[instance] = ready; }
  bool mounted(const std::string& dir) const { return mounts_.count(dir) != 0; }
  int writes() const { return writes_; }

  // Every entry under the configfs root, one per line, sorted: "d PATH", "f PATH = VALUE" (values
  // with non-printable bytes as hex), "l PATH -> TARGET" (paths relative to the root).
  std::string listing() const;

  int make_dir(const std::string& path) override;
  int remove_dir(const std::string& path) override;
  int write_attr(const std::string& path, std::span<const uint8_t> bytes) override;
  int read_attr(const std::string& path, std::string& out) override;
  int make_link(const std::string& target, const std::string& link) override;
  int remove_link(const std::string& link) override;
  bool exists(const std::string& path) override;
  bool is_link(const std::string& path) override;
  std::vector<std::string> list(const std::string& dir) override;
  int mount_functionfs(const std::string& instance, const std::string& dir) override;
  int unmount(const std::string& dir) override;

 private:
  std::vector<std::string> rel_parts(const std::string& path) const;  // under root_, or {} if not
  void kernel_file(const std::string& path, const std::string& value = "");
  void kernel_dir(const std::string& path);
  bool linked(const std::string& function_dir) const;

  std::string tmp_, root_, udc_dir_, dev_dir_;
  std::set<std::string> modules_;
  std::set<std::string> kernel_made_;  // files and default groups the "kernel" created
  std::map<std::string, bool> ffs_ready_;
  std::map<std::string, std::string> mounts_;  // dir → instance
  std::map<std::string, std::string> links_;   // link → target
  int writes_ = 0;
};

}  // namespace facet::test
