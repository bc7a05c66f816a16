#pragma once
// facetctl's USB side: finding facet devices (libusb), the vendor control channel (libusb bulk
// transfers on the interface of class 0xFF) and report 1 (hidapi, the vendor-page HID interface).
// Errors are meant for a person: no device, permission denied (with the udev rule to install),
// interface busy, timeouts — each names the device.
// Thread safety: one thread per object.

#include <libusb-1.0/libusb.h>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "facet/hal/error.h"
#include "facet/output/usb/control.h"

struct hid_device_;

namespace facet::facetctl {

inline constexpr uint16_t kVid = 0x1209, kPid = 0x0001;

// The text of board/udev/70-facet.rules (kept equal by a test).
extern const char* const kUdevRule;
std::string permission_help();  // what to do about EACCES, including the rule

struct DeviceInfo {
  int bus = 0, address = 0;
  std::string serial;        // "" when it could not be read (permission)
  std::string serial_error;  // why not
  std::vector<std::string> functions;  // from the configuration descriptor, e.g. "hid (report 1)"
};

// Every 1209:0001 device on the bus (none is not an error).
Result<std::vector<DeviceInfo>> list_devices();

class ControlChannel {
 public:
  // Opens the device (the one with `serial` when given, else the only one), claims the vendor
  // interface. ENODEV: none found / several and no --serial; EACCES: permission (udev rule);
  // EBUSY: the interface is claimed by another program.
  static Result<std::unique_ptr<ControlChannel>> open(const std::string& serial);
  ~ControlChannel();

  // One request, its response (CRC-checked, matching sequence). The response's status becomes
  // an error carrying the device's message.
  Result<nlohmann::json> request(output::usb::Op op, const std::string& payload = "", int timeout_ms = 3000);

 private:
  ControlChannel() = default;
  libusb_context* ctx_ = nullptr;
  libusb_device_handle* h_ = nullptr;
  int interface_ = -1;
  uint8_t ep_out_ = 0, ep_in_ = 0;
  uint16_t seq_ = 0;
};

// Report 1 from the vendor-page (0xFF00) HID interface via hidapi.
class HidReader {
 public:
  static Result<std::unique_ptr<HidReader>> open(const std::string& serial);
  ~HidReader();
  // One report (ID first, 80 bytes); empty on timeout.
  Result<std::vector<uint8_t>> read(int timeout_ms);

 private:
  HidReader() = default;
  hid_device_* dev_ = nullptr;
};

}  // namespace facet::facetctl
