#pragma once
// FunctionFS (DESIGN §4.1; kernel Documentation/usb/functionfs.rst, include/uapi/linux/usb/functionfs.h):
// the descriptor and string blobs of facet's FunctionFS function and its ep0 event handling.
//
// The function's interfaces, numbered from 0 inside the function (FunctionFS maps them onto the
// configuration and rewrites wIndex back before a SETUP reaches ep0):
//   head tracker  class 3 (HID), subclass 0, protocol 0, iInterface 1 "facet head tracker";
//                 HID descriptor 09 21 11 01 00 01 22 <len LE16>; interrupt IN ep 0x81,
//                 wMaxPacketSize 16, bInterval FS 1 (1 ms) / HS 4 (2^3 microframes = 1 ms) → ep1
//   control       class 0xFF, subclass 0, protocol 0, iInterface 2 "facet control";
//                 bulk OUT 0x02 then bulk IN 0x83, wMaxPacketSize FS 64 / HS 512 → ep2 (OUT), ep3 (IN)
//   DFU           class 0xFE, subclass 1, protocol 1 (runtime) or 2 (DFU mode), no endpoints,
//                 iInterface "facet DFU" (usb/dfu.h); after the others, so their numbers do not move
//   (an interface that is left out drops its endpoints; the ep files are numbered in the order
//   the endpoints appear: ep_index_* below)
// Descriptor blob (little-endian u32 header): magic 3 (V2), total length, flags (1 FS | 2 HS, and
// 8 MS OS descriptors when `winusb`), FS count, HS count, [OS count 1], then the FS descriptors,
// the HS ones and the OS one: an Extended Compat ID feature (functionfs.h "OSDesc"): interface =
// the control interface, dwLength 35, bcdVersion 1, wIndex 4, bCount 1, reserved 0, then
// bFirstInterfaceNumber, reserved 0, "WINUSB\0\0", 8 zero bytes, 6 zero bytes — Windows then binds
// WinUSB to the control interface by itself (with the gadget's os_desc enabled). Strings blob:
// magic 2, total length, string count, language count 1, then 0x0409 and each string
// NUL-terminated.
//
// ep0 protocol (events are 12 bytes: an 8-byte usb_ctrlrequest, the type, 3 pad bytes): after a
// SETUP, an IN request is answered by write(ep0) of at most wLength bytes and an OUT request by
// read(ep0) of wLength bytes (a zero-length read acknowledges a request without data); stalling
// is the opposite call (read for IN, write for OUT).
//
// Thread safety: the blob functions are pure. Ep0Handler runs on one thread (the ep0 thread);
// HeadTracker is shared between that thread, the sink thread (offer) and the endpoint writer
// (next_report) and locks internally.

#include <array>
#include <cstdint>
#include <mutex>
#include <span>
#include <string>
#include <vector>

#include "facet/hal/error.h"
#include "facet/output/hid.h"

namespace facet::output::usb {
class DfuHandler;
}

namespace facet::output::usb {

struct FfsLayout {
  bool head_tracker = true;
  bool control = true;
  bool winusb = true;  // the MS OS WINUSB compatible ID for the control interface (needs control)
  bool dfu = false;       // the DFU interface (usb/dfu.h), after the others; no endpoints
  bool dfu_mode = false;  // its protocol: 1 runtime, 2 DFU mode
  // Function-local interface numbers and ep file numbers (epN), −1 when absent.
  int head_tracker_interface() const { return head_tracker ? 0 : -1; }
  int control_interface() const { return control ? (head_tracker ? 1 : 0) : -1; }
  int dfu_interface() const { return dfu ? int(head_tracker) + int(control) : -1; }
  int ep_index_head_tracker() const { return head_tracker ? 1 : -1; }
  int ep_index_control_out() const { return control ? (head_tracker ? 2 : 1) : -1; }
  int ep_index_control_in() const { return control ? (head_tracker ? 3 : 2) : -1; }
};

inline constexpr uint32_t kFfsDescriptorsMagicV2 = 3;
inline constexpr uint32_t kFfsStringsMagic = 2;
inline constexpr uint32_t kFfsHasFsDesc = 1, kFfsHasHsDesc = 2, kFfsHasMsOsDesc = 8;
inline constexpr uint16_t kBulkPacketFs = 64, kBulkPacketHs = 512;
inline constexpr uint16_t kHeadTrackerPacket = 16;

std::vector<uint8_t> ffs_descriptors(const FfsLayout& layout);
std::vector<uint8_t> ffs_strings(const FfsLayout& layout);

// ep0 event types (enum usb_functionfs_event_type).
enum class Ep0Event : uint8_t { kBind = 0, kUnbind = 1, kEnable = 2, kDisable = 3, kSetup = 4, kSuspend = 5, kResume = 6 };
inline constexpr size_t kEp0EventSize = 12;

struct SetupPacket {
  uint8_t request_type = 0, request = 0;
  uint16_t value = 0, index = 0, length = 0;
  bool in() const { return request_type & 0x80; }
};

// The Android head tracker's state (feature report 3), its report descriptor replies, and the
// input-report schedule: report only while reporting and power are both on, at most once per
// the requested period (and only a report newer than the last one sent).
class HeadTracker {
 public:
  explicit HeadTracker(const hid::UniqueId& unique_id);

  // ep0 requests addressed to the head-tracker interface. `reply` gets the IN data; returns false
  // to stall. For OUT requests accept_out() decides before the data is read (wLength and wValue
  // only), then out_data() gets the bytes.
  bool in_request(const SetupPacket& s, std::vector<uint8_t>& reply);
  bool accept_out(const SetupPacket& s) const;
  void out_data(const SetupPacket& s, std::span<const uint8_t> data);
  // Host deconfigured the function (DISABLE, UNBIND): reporting and power go off, as at plug-in.
  void disable();

  // Sink thread: the newest input report (it replaces one not sent yet).
  void offer(const hid::HeadTrackerInput& report);
  // Writer thread: copies the report to send into `out` and returns true when one is due at
  // `now_ns`; otherwise false and `wait_ns` is how long until one could be (or a poll period).
  bool next_report(int64_t now_ns, hid::HeadTrackerInput& out, int64_t& wait_ns);

  // Writer thread: the report next_report() gave was dropped, the host not polling for it in time
  // (FfsFunction, kHeadTrackerReportTimeoutNs).
  void report_dropped();

  hid::HeadTrackerState state() const;
  uint64_t sent() const;
  uint64_t set_reports() const;  // SET_REPORT(feature 3) accepted
  uint64_t dropped() const;      // report_dropped() calls: the head tracker's sink counts them dropped

 private:
  hid::UniqueId id_;
  mutable std::mutex mu_;
  hid::HeadTrackerState state_;
  hid::HeadTrackerInput latest_{};
  bool fresh_ = false;
  int64_t last_sent_ns_ = 0;
  bool sent_any_ = false;
  uint64_t sent_ = 0, set_reports_ = 0, dropped_ = 0;
  uint8_t idle_ = 0;
};

// What ep0 reads and writes (the ep0 file, or a fake in tests). Return −1 with errno set on error.
class Ep0Io {
 public:
  virtual ~Ep0Io() = default;
  virtual ssize_t read(void* buf, size_t n) = 0;
  virtual ssize_t write(const void* buf, size_t n) = 0;
};

// Handles the events of one ep0 read: SETUPs to the head-tracker interface go to HeadTracker,
// GET_DESCRIPTOR(report 0x22 / HID 0x21) for it is answered here, those to the DFU interface go to
// the DfuHandler (with DISABLE/UNBIND, a bus reset for DFU), and everything else is stalled
// (the control interface uses its bulk endpoints, not ep0).
class Ep0Handler {
 public:
  struct Counters {
    uint64_t setups = 0, stalled = 0, answered = 0, events = 0, bad_events = 0;
  };
  Ep0Handler(Ep0Io& io, FfsLayout layout, HeadTracker* head_tracker, DfuHandler* dfu = nullptr);  // borrows them

  // One read of events and their handling. ENODEV-style errors from ep0 are returned; a short
  // or odd-sized read counts bad_events and is skipped.
  Result<void> handle_once();
  bool enabled() const { return enabled_; }
  bool bound() const { return bound_; }
  const Counters& counters() const { return counters_; }
  // The clock (ns, monotonic) the DFU handler's request and reset times come from; CLOCK_MONOTONIC
  // unless a test or fuzz target drives time itself.
  void set_clock(int64_t (*now_ns)()) { now_ns_ = now_ns; }

 private:
  void on_setup(const SetupPacket& s);
  void stall(const SetupPacket& s);
  void reply(const SetupPacket& s, std::span<const uint8_t> data);

  Ep0Io& io_;
  FfsLayout layout_;
  HeadTracker* ht_;
  DfuHandler* dfu_;
  int64_t (*now_ns_)();
  bool enabled_ = false, bound_ = false;
  Counters counters_;
};

}  // namespace facet::output::usb

