#pragma once
// DFU 1.1 over FunctionFS (DESIGN §4.1; USB DFU 1.1 spec, docs/updates.md "DFU"): the DFU
// interface's ep0 state machine, feeding a StreamingInstall (usb/install.h) that the update engine
// implements.
//
// Interface: class 0xFE, subclass 0x01, protocol 1 (runtime) or 2 (DFU mode), no endpoints,
// iInterface "facet DFU". No DFU functional descriptor: Linux 6.1's FunctionFS refuses it
// (EINVAL; emulated-board.md §4.3), so hosts assume DFU 1.0 and need the transfer size given
// (dfu-util -t 4096). The device behaves as bmAttributes CanDnload | ManifestationTolerant with
// wTransferSize kDfuTransferSize.
//
// Runtime mode: GETSTATUS (appIDLE/appDETACH, OK), GETSTATE, DETACH(wValue = timeout ms) → appDETACH;
// the next bus reset — its DISABLE, then the ENABLE once the host configured the device again, or
// 1 s after the DISABLE when no ENABLE comes — or else the detach timeout (min(wValue, 5000) ms)
// asks the owner to re-enumerate in DFU mode (on_mode_change(true)); everything else stalls.
// DFU mode:
//   dfuIDLE          DNLOAD(wLength 1..transfer size) → begin a session, first block → DNLOAD-SYNC
//                    (it stalls once a mode change was asked for: the device is about to leave);
//                    ABORT stays; DETACH → back to runtime at the next reset; others stall
//   DNLOAD-SYNC      GETSTATUS → DNLOAD-IDLE (each block is handed to the install when it arrives;
//                    its refusal shows here as dfuERROR with the mapped status)
//   DNLOAD-IDLE      DNLOAD(block + 1) → DNLOAD-SYNC; a block out of order → dfuERROR errADDRESS;
//                    DNLOAD(wLength 0) → MANIFEST-SYNC; ABORT → dfuIDLE (session aborted)
//   MANIFEST-SYNC    GETSTATUS starts finish() on a worker thread → dfuMANIFEST (poll 100 ms)
//   dfuMANIFEST      GETSTATUS: still running → dfuMANIFEST; done → dfuIDLE (OK) or dfuERROR
//   dfuERROR         GETSTATUS reports the status; CLRSTATUS → dfuIDLE; others stall
// A request the state does not allow (UPLOAD always: no upload) stalls and, in DFU mode, enters
// dfuERROR with errSTALLEDPKT, aborting a download in progress; in dfuMANIFEST it only stalls (the
// manifest's result decides the state). Back to runtime mode (on_mode_change(false)): after a successful
// manifest or a DETACH, at the next bus reset or leave_after_ms after the host's last request
// (dfu-util -D alone leaves the device in runtime mode; -R resets it sooner); and after idle_ms
// without requests while no download is in progress (a host that gave up). GETSTATUS's iString is 0: FunctionFS renumbers string IDs
// and a function cannot know the composite's; the status's text is in the log and in the control
// channel's update-status (dfu_status_text).
// Thread safety: the ep0 thread calls the request functions; snapshot() from any thread; locks
// internally. on_mode_change is called on the ep0 thread with no lock held and must not block.

#include <cstdint>
#include <functional>
#include <mutex>
#include <span>
#include <string>
#include <thread>
#include <vector>

#include "facet/output/usb/ffs.h"
#include "facet/output/usb/install.h"

namespace facet::output::usb {

inline constexpr uint16_t kDfuTransferSize = 4096;

enum class DfuRequest : uint8_t { kDetach = 0, kDnload = 1, kUpload = 2, kGetStatus = 3, kClrStatus = 4, kGetState = 5, kAbort = 6 };

enum class DfuState : uint8_t {
  kAppIdle = 0, kAppDetach = 1, kIdle = 2, kDnloadSync = 3, kDnBusy = 4, kDnloadIdle = 5,
  kManifestSync = 6, kManifest = 7, kManifestWaitReset = 8, kUploadIdle = 9, kError = 10,
};

enum class DfuStatus : uint8_t {
  kOk = 0, kErrTarget = 1, kErrFile = 2, kErrWrite = 3, kErrErase = 4, kErrCheckErased = 5, kErrProg = 6,
  kErrVerify = 7, kErrAddress = 8, kErrNotDone = 9, kErrFirmware = 10, kErrVendor = 11, kErrUsbr = 12,
  kErrPor = 13, kErrUnknown = 14, kErrStalledPkt = 15,
};

const char* dfu_state_name(DfuState s);    // "dfuIDLE", "appDETACH", …
const char* dfu_status_name(DfuStatus s);  // "OK", "errTARGET", …
const char* dfu_status_text(DfuStatus s);  // the spec's meaning, one line
// StreamingInstall's error codes (usb/install.h) → DFU status.
DfuStatus dfu_status_for_error(int code);

class DfuHandler {
 public:
  struct Options {
    uint16_t transfer_size = kDfuTransferSize;
    uint32_t max_detach_ms = 5000;   // the detach timeout is min(DETACH's wValue, this)
    uint32_t dnload_poll_ms = 1;     // bwPollTimeout while downloading
    uint32_t manifest_poll_ms = 100;  // bwPollTimeout while manifesting
    uint32_t leave_after_ms = 1000;   // DFU mode → runtime this long after the last request, once
                                      // a download was manifested or the host sent DETACH
    uint32_t idle_ms = 10000;         // … and after this long without any request (no session)
  };
  struct Snapshot {
    bool dfu_mode = false;
    DfuState state = DfuState::kAppIdle;
    DfuStatus status = DfuStatus::kOk;
    std::string message;          // why the last error, or what the last install did
    DfuStatus last_status = DfuStatus::kOk;  // how the last download ended (kept across modes)
    uint64_t bytes = 0;           // of the current/last download
    uint32_t blocks = 0;
    uint64_t installs_ok = 0, installs_failed = 0, stalls = 0;
  };
  using ModeChange = std::function<void(bool dfu_mode)>;

  // Borrows `target` (must outlive this object).
  DfuHandler(StreamingInstall& target, Options options, ModeChange on_mode_change);
  ~DfuHandler();  // waits for a manifest in progress
  DfuHandler(const DfuHandler&) = delete;
  DfuHandler& operator=(const DfuHandler&) = delete;

  // SETUPs addressed to the DFU interface. IN: fills `reply`, false = stall. OUT: accept_out decides
  // from the SETUP alone (false = stall), then out_data gets the wLength bytes read from ep0.
  bool in_request(const SetupPacket& s, std::vector<uint8_t>& reply, int64_t now_ns);
  bool accept_out(const SetupPacket& s, int64_t now_ns);
  void out_data(const SetupPacket& s, std::span<const uint8_t> data, int64_t now_ns);
  // DISABLE or UNBIND from ep0 (a bus reset begins, the host deconfiguring, the cable).
  void on_disable(int64_t now_ns);
  // ENABLE from ep0: after a reset that on_disable saw, the host has configured the device again —
  // the reset is over, and the mode change is asked for now (the host's reset call fails if the
  // device leaves during it).
  void on_enable(int64_t now_ns);
  // Regular call from the ep0 thread (≤ 100 ms apart): the detach timeout.
  void tick(int64_t now_ns);
  // The owner re-enumerated in this mode: the state starts over (appIDLE or dfuIDLE).
  void set_mode(bool dfu_mode);

  Snapshot snapshot() const;
  void wait_manifest();  // tests: until a manifest in progress has finished

 private:
  bool stall_locked();  // returns false (for "stall")
  void error_locked(DfuStatus st, std::string message);
  std::vector<uint8_t> status_reply_locked();
  void request_mode(bool dfu);

  StreamingInstall& target_;
  Options opt_;
  ModeChange on_mode_change_;
  mutable std::mutex mu_;
  Snapshot snap_;
  uint16_t next_block_ = 0;
  bool session_ = false;
  int64_t detach_deadline_ns_ = 0;
  bool leave_at_reset_ = false;   // DFU mode: back to runtime at the next reset
  bool mode_requested_ = false;   // a mode change was asked for and not yet done
  bool reset_seen_ = false;       // the DISABLE of the reset that changes the mode
  bool reset_to_dfu_ = false;
  int64_t reset_deadline_ns_ = 0;
  int64_t last_request_ns_ = -1;  // DFU mode: the host's last request (−1: since set_mode)
  std::thread manifest_;
  bool manifest_running_ = false, manifest_done_ = false;
  Result<std::string> manifest_result_ = std::string();
};

}  // namespace facet::output::usb
