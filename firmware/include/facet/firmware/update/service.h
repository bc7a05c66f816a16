#pragma once
// UpdateService: the update engine as facetd runs it (DESIGN §7): the board's slots, the boot
// selection at start (once per boot), one Installer behind two ports (DFU, control channel), and
// the health mark of a slot booting on trial.
// Ownership: owns the device I/O and the installer; the ports are handed out by reference.
// Thread safety: on_start/observe_health on facetd's main thread; the ports lock (Installer);
// status_json from any thread.

#include <nlohmann/json.hpp>

#include <memory>
#include <mutex>

#include "facet/firmware/board.h"
#include "facet/firmware/update/device.h"
#include "facet/firmware/update/health.h"

namespace facet::firmware::update {

class UpdateService {
 public:
  static Result<std::unique_ptr<UpdateService>> open(const BoardProfile& board);
  // What facetd and facet-gadget do at start: nullptr for a board without slots; otherwise open,
  // run this boot's selection and log the decision (an open error: logged, nullptr — the device
  // runs without updates rather than not at all; no slot can boot: logged as recovery).
  static std::unique_ptr<UpdateService> start_logged(const BoardProfile& board);

  // Boot selection for this boot (current_boot_id); the choice is kept for status and health.
  Result<BootChoice> on_start();
  output::usb::StreamingInstall& dfu_port() { return dfu_; }
  output::usb::StreamingInstall& control_port() { return control_; }

  // One health sample (facetd: about once a second). When the booted slot is on trial and the
  // samples have been healthy for the board's healthy_after_s, the slot is marked good; returns
  // true on that sample only.
  bool observe_health(int64_t now_ns, const HealthSample& sample);
  bool on_trial() const;

  // {"booted": "a"|"b"|"recovery", "trial", "slots": [{state, version, size}...], "active",
  //  "tries_left", "last_install", "last_error"}
  nlohmann::json status_json() const;

 private:
  UpdateService(std::unique_ptr<UpdateDevice> dev, int healthy_after_s);
  std::unique_ptr<UpdateDevice> dev_;
  Installer installer_;
  InstallPort dfu_, control_;
  HealthMonitor health_;
  mutable std::mutex mu_;
  std::optional<BootChoice> choice_;
  bool marked_ = false;
};

}  // namespace facet::firmware::update
