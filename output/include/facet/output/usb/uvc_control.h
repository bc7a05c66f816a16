#pragma once
// UVC probe/commit negotiation (DESIGN §4.1; UVC 1.1 §4.3.1.1), a pure state machine: no file
// descriptors, no kernel headers in the interface. The streaming side (uvc.h) feeds it the
// SETUP and DATA events of the gadget's video node and sends what it answers.
//
// Requests answered, on the VideoStreaming interface (wIndex low byte = its number):
//   PROBE (CS 1):  SET_CUR → accept wLength bytes (26 or 34; other lengths stall), the DATA event
//                  that follows is the host's proposal, clamped to what is served;
//                  GET_CUR → the current probe; GET_MIN / GET_DEF → the first format's first frame
//                  at its default (first) interval; GET_MAX → the last format's last frame at its
//                  shortest interval; GET_INFO → 0x03; GET_LEN → 34 (22 00); GET_RES → stall.
//   COMMIT (CS 2): SET_CUR + DATA → clamped like a probe, becomes the committed mode; GET_CUR,
//                  GET_INFO, GET_LEN as above; GET_MIN/MAX/DEF/RES stall (UVC 1.1 Table 4-75).
//   anything else (other selectors, the VideoControl interface: facet has no camera controls,
//   standard or vendor requests) → stall.
// Replies never exceed the host's wLength. Clamping: bFormatIndex outside 1..formats → the nearest
// end of that range (0 → 1); bFrameIndex likewise within the format; dwFrameInterval → the nearest
// interval the frame offers (0 → its default); dwMaxVideoFrameSize and dwMaxPayloadTransferSize
// are the device's, bmHint 1, dwClockFrequency 48 MHz (f_uvc's PTS/SCR clock), bmFramingInfo 3,
// versions 1/1/1; the other fields 0.
// A DATA event shorter than 4 bytes (no format/frame fields) changes nothing and is reported as
// EBADMSG; a shorter-than-declared proposal keeps the current values for the missing fields.
// Thread safety: none (the streamer's event thread owns it).

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "facet/hal/error.h"

namespace facet::output::usb {

inline constexpr size_t kStreamingControlSize = 34;  // UVC 1.1 uvc_streaming_control
inline constexpr size_t kStreamingControlSize10 = 26;  // UVC 1.0 (hosts may still send this)

// UVC request codes and VS control selectors (UVC 1.1 A.8, A.9.7).
enum UvcRequest : uint8_t {
  kUvcSetCur = 0x01, kUvcGetCur = 0x81, kUvcGetMin = 0x82, kUvcGetMax = 0x83,
  kUvcGetRes = 0x84, kUvcGetLen = 0x85, kUvcGetInfo = 0x86, kUvcGetDef = 0x87,
};
inline constexpr uint8_t kVsProbeControl = 0x01, kVsCommitControl = 0x02;

// The fields of uvc_streaming_control, host byte order; encode()/decode() give the 34 LE bytes.
struct StreamingControl {
  uint16_t bmHint = 0;
  uint8_t bFormatIndex = 0, bFrameIndex = 0;
  uint32_t dwFrameInterval = 0;  // 100 ns units
  uint16_t wKeyFrameRate = 0, wPFrameRate = 0, wCompQuality = 0, wCompWindowSize = 0, wDelay = 0;
  uint32_t dwMaxVideoFrameSize = 0, dwMaxPayloadTransferSize = 0, dwClockFrequency = 0;
  uint8_t bmFramingInfo = 0, bPreferedVersion = 0, bMinVersion = 0, bMaxVersion = 0;

  std::array<uint8_t, kStreamingControlSize> encode() const;
  // Reads the fields present in `bytes` (up to 34) over a copy of `base`; the rest stay base's.
  static StreamingControl decode(std::span<const uint8_t> bytes, const StreamingControl& base);
  bool operator==(const StreamingControl&) const = default;
};

// What the negotiator serves: formats by bFormatIndex order, each with frames by bFrameIndex order
// (the order the configfs tree gives them, uvc.h).
struct UvcFrameDesc {
  int width = 0, height = 0;
  std::vector<uint32_t> intervals;  // 100 ns units; first = default; non-empty
  uint32_t max_frame_size = 0;      // bytes (dwMaxVideoFrameBufferSize)
};
struct UvcFormatDesc {
  bool mjpeg = false;  // false = uncompressed YUYV
  std::vector<UvcFrameDesc> frames;  // non-empty
};

// The 8-byte SETUP packet (usb_ctrlrequest), host byte order.
struct UsbSetup {
  uint8_t bRequestType = 0, bRequest = 0;
  uint16_t wValue = 0, wIndex = 0, wLength = 0;
};

// The answer to a SETUP: `length` bytes of `data` (length ≤ wLength), or a stall (length < 0).
struct UvcReply {
  int length = -1;
  std::array<uint8_t, 60> data{};  // uvc_request_data's payload size
  bool stall() const { return length < 0; }
};

class UvcNegotiator {
 public:
  // `formats` must be non-empty with non-empty frames and intervals (EINVAL from make()).
  static Result<UvcNegotiator> make(std::vector<UvcFormatDesc> formats, uint8_t streaming_interface,
                                    uint32_t max_payload);

  UvcReply setup(const UsbSetup& req);
  // The DATA event after a SET_CUR that setup() accepted. Returns true when it was a COMMIT (the
  // committed mode changed to committed()). EBADMSG: too short (< 4 bytes) or no SET_CUR pending.
  Result<bool> data(std::span<const uint8_t> bytes);

  const StreamingControl& probe() const { return probe_; }
  const StreamingControl& committed() const { return commit_; }
  bool has_commit() const { return has_commit_; }
  // The format and frame a control names (indices already clamped, so always valid).
  const UvcFormatDesc& format_of(const StreamingControl& c) const { return formats_[c.bFormatIndex - 1]; }
  const UvcFrameDesc& frame_of(const StreamingControl& c) const {
    return format_of(c).frames[c.bFrameIndex - 1];
  }
  uint64_t stalls() const { return stalls_; }
  // Back to the defaults (the host re-enumerated): probe = commit = GET_DEF, nothing committed.
  void reset();

 private:
  UvcNegotiator() = default;
  StreamingControl clamp(const StreamingControl& proposal) const;
  StreamingControl make_control(uint8_t format, uint8_t frame, uint32_t interval) const;
  StreamingControl def() const;
  StreamingControl max() const;

  std::vector<UvcFormatDesc> formats_;
  uint8_t interface_ = 0;
  uint32_t max_payload_ = 0;
  StreamingControl probe_, commit_;
  bool has_commit_ = false;
  int pending_cs_ = 0;  // the selector of an accepted SET_CUR awaiting its DATA; 0 = none
  uint64_t stalls_ = 0;
};

}  // namespace facet::output::usb
