#pragma once
// HID outputs (DESIGN §4, §4.1): byte-exact report encoders, the report descriptors that declare
// them, and a non-blocking writer for a file or a /dev/hidgN node.
//
// ─── Report 1: tracking (vendor page 0xFF00, usage 0x01), input, 80 bytes with the ID ───
//   off type      field
//   0   u8        report ID = 1
//   1   u8        layout version = 1
//   2   u16       sequence = TrackResult::seq mod 2^16
//   4   u32       capture time = capture_ns / 1000 mod 2^32 (µs, device CLOCK_MONOTONIC)
//   8   u8        state: 0 searching, 1 tracking, 2 lost
//   9   u8        confidence = round(clamp(confidence, 0, 1) · 255)
//   10  u16       tracker time = round(Σ TrackResult::times_us), saturated to 65535 µs
//   12  4 × i16   HeadPose::rotation w, x, y, z (neutral-relative, head-frame axes, mirror applied,
//                 w ≥ 0), Q14: round(v · 16384) saturated to [−32768, 32767]
//   20  3 × i16   HeadPose::translation_mm x, y, z (camera frame, mirror applied), 0.1 mm units:
//                 round(mm · 10) saturated to [−32768, 32767]
//   26  52 × u8   blendshapes in DESIGN §3 order (mirror applied), round(clamp(v, 0, 1) · 255)
//   78  u16       reserved, 0
//   Little-endian. "round" is round-half-away-from-zero (std::lround); NaN encodes as 0.
//
// ─── Android head tracker (§4.1; Sensor page 0x20, usage 0xE1), reports 3 and 4 ───
//   input 3 (14 bytes): ID, rotation vector 3 × i16 (±32767 = ±π rad), angular velocity 3 × i16
//     (±32767 = ±32 rad/s), reset counter u8.
//   feature 3 (2 bytes, r/w): ID, bit 0 reporting (1 = All Events), bit 1 power (1 = D0 Full
//     Power), bits 2–7 report interval r (period = 10 + r·90/63 ms).
//   feature 4 (40 bytes, read-only): ID, "#AndroidHeadTracker#1.0" (23 bytes, no NUL), 16 bytes
//     of persistent unique ID (zero in the file sink's copy; the USB head tracker sends
//     head_tracker_unique_id(serial)).
//   Axes (read in AOSP hardware/interfaces sensors/aidl/android/hardware/sensors/SensorType.aidl,
//   the HEAD_TRACKER entry): X crosses the ears, + out of the right ear; Y from the back of the
//   head through the nose, + out of the nose; Z from the neck through the top of the head, + up.
//   From facet's head frame (x toward the subject's left, y up, z out of the face):
//   android = (−x, z, y), a proper rotation (det +1). The rotation vector is HeadPose::rotation
//   (reference frame = the recentered neutral pose) expressed in those axes; angular velocity is
//   the rotation between consecutive results divided by their capture-time difference, in the
//   current head frame. The same entry says the HID Persistent Unique ID (0x0302) becomes the
//   dynamic sensor's UUID and must be a UUID in RFC 4122 byte order: head_tracker_unique_id().
//
// ─── Sink "hid" options (facetd config "sinks.hid") ───
//   path    string  "/dev/hidg0"  file or f_hid node; opened O_WRONLY|O_NONBLOCK (a regular file
//                                 is created/truncated)
//   report  enum    "tracking"    "tracking" = report 1 per result; "head_tracker" = input
//                                 report 3 per result (e.g. to a FunctionFS endpoint file)
//   mirror  bool    false         DESIGN §2 mirror
// Writer behaviour (DESIGN §4): EAGAIN drops the report (counted in `dropped`); ESHUTDOWN drops it
// and marks the host gone; while gone, each publish polls the fd with a zero timeout and writes
// only when it reports POLLOUT. Nothing ever blocks the caller.
//
// Thread safety: encoders are pure functions; HidWriter and the sink are single-threaded.

#include <array>
#include <cstdint>
#include <memory>
#include <span>
#include <string>

#include "facet/hal/error.h"
#include "facet/output/pose.h"
#include "facet/tracker/track_result.h"

namespace facet::output::hid {

inline constexpr uint8_t kTrackingReportId = 1;
inline constexpr uint8_t kTrackingLayoutVersion = 1;
inline constexpr size_t kTrackingReportSize = 80;
inline constexpr uint8_t kHeadTrackerReportId = 3;      // input 3 and feature 3
inline constexpr uint8_t kHeadTrackerInfoReportId = 4;  // feature 4
inline constexpr size_t kHeadTrackerInputSize = 14;
inline constexpr size_t kHeadTrackerStateSize = 2;
inline constexpr size_t kHeadTrackerInfoSize = 40;

using TrackingReport = std::array<uint8_t, kTrackingReportSize>;
using HeadTrackerInput = std::array<uint8_t, kHeadTrackerInputSize>;

// Saturating, rounding conversions used by the encoders.
int16_t saturate_i16(double v);
uint8_t unit_to_u8(double v);  // clamp(v, 0, 1) · 255, rounded

TrackingReport encode_tracking_report(const tracker::TrackResult& r, const HeadPose& pose);

// Feature report 3 state.
struct HeadTrackerState {
  bool reporting = false;    // Reporting State: All Events
  bool powered = false;      // Power State: D0 Full Power
  uint8_t interval_raw = 0;  // 0..63
  bool active() const { return reporting && powered; }
  double period_ms() const { return 10.0 + interval_raw * 90.0 / 63.0; }
};
std::array<uint8_t, kHeadTrackerStateSize> encode_head_tracker_state(const HeadTrackerState& s);
// Parses a SET_REPORT(feature 3) payload (ID first, exactly 2 bytes).
Result<HeadTrackerState> decode_head_tracker_state(std::span<const uint8_t> bytes);
using UniqueId = std::array<uint8_t, 16>;
std::array<uint8_t, kHeadTrackerInfoSize> encode_head_tracker_info(const UniqueId& id = {});
// A name-based UUID (RFC 9562 version 8, variant 10xx) from the board serial: stable per unit,
// different between units, never all zero.
UniqueId head_tracker_unique_id(const std::string& serial);

// facet head frame → Android head-tracker axes (see above).
Vec3 to_android_axes(const Vec3& v);
// Rotation vector in rad and angular velocity in rad/s, both already in Android axes.
HeadTrackerInput encode_head_tracker_input(const Vec3& rotation_vector, const Vec3& angular_velocity,
                                           uint8_t reset_counter);

// Input report 3 from consecutive results (the angular velocity needs the previous one).
// Not thread-safe; one per sink. No allocation.
class HeadTrackerEncoder {
 public:
  // False (nothing written to `out`) when `r` is not tracking. `recenter_count` is the pose
  // converter's (it is the reset counter, and a change zeroes the angular velocity once).
  bool encode(const tracker::TrackResult& r, const HeadPose& pose, uint8_t recenter_count, HeadTrackerInput& out);
  void reset() { has_prev_ = false; }

 private:
  bool has_prev_ = false;
  Quat prev_rot_;
  int64_t prev_ns_ = 0;
  uint8_t prev_count_ = 0;
};

// Report descriptors (HID 1.11 short items), ready for configfs report_desc or GET_DESCRIPTOR.
std::span<const uint8_t> tracking_report_descriptor();
std::span<const uint8_t> head_tracker_report_descriptor();

// The system calls HidWriter uses, replaceable in tests.
class FdOps {
 public:
  virtual ~FdOps() = default;
  virtual ssize_t write(int fd, const void* buf, size_t n) = 0;  // returns −1 and sets errno
  virtual int poll_out(int fd) = 0;  // poll(POLLOUT, timeout 0): >0 writable, 0 not, <0 error
};
FdOps& system_fd_ops();

// Writes whole reports to one fd without ever blocking (DESIGN §4 "Host gone").
class HidWriter {
 public:
  struct Counters {
    uint64_t written = 0;
    uint64_t dropped_busy = 0;       // EAGAIN: the previous report is still unread
    uint64_t dropped_host_gone = 0;  // ESHUTDOWN, or not writable while the host is gone
    uint64_t errors = 0;             // other write errors and short writes
  };

  // Borrows `ops` (must outlive the writer); takes ownership of `fd` when own_fd.
  HidWriter(int fd, bool own_fd, FdOps& ops = system_fd_ops());
  ~HidWriter();
  HidWriter(const HidWriter&) = delete;
  HidWriter& operator=(const HidWriter&) = delete;

  // Opens `path` O_WRONLY|O_NONBLOCK|O_CLOEXEC (O_CREAT|O_TRUNC for a regular file or a new path).
  static Result<std::unique_ptr<HidWriter>> open(const std::string& path);

  // Success when written or deliberately dropped; an error for anything else (EBADF, EIO...).
  Result<void> write(std::span<const uint8_t> report);
  bool host_gone() const { return host_gone_; }
  const Counters& counters() const { return counters_; }

 private:
  int fd_;
  bool own_fd_;
  FdOps& ops_;
  bool host_gone_ = false;
  Counters counters_;
};

}  // namespace facet::output::hid
