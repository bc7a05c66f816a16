#include "facet/output/usb/uvc_control.h"

#include <algorithm>
#include <cerrno>
#include <cstdlib>

namespace facet::output::usb {
namespace {

constexpr uint8_t kTypeMask = 0x60, kTypeClass = 0x20, kRecipientMask = 0x1f, kRecipientInterface = 0x01;

void put16(uint8_t* p, uint16_t v) {
  p[0] = uint8_t(v);
  p[1] = uint8_t(v >> 8);
}
void put32(uint8_t* p, uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = uint8_t(v >> (8 * i));
}

}  // namespace

std::array<uint8_t, kStreamingControlSize> StreamingControl::encode() const {
  std::array<uint8_t, kStreamingControlSize> b{};
  put16(&b[0], bmHint);
  b[2] = bFormatIndex;
  b[3] = bFrameIndex;
  put32(&b[4], dwFrameInterval);
  put16(&b[8], wKeyFrameRate);
  put16(&b[10], wPFrameRate);
  put16(&b[12], wCompQuality);
  put16(&b[14], wCompWindowSize);
  put16(&b[16], wDelay);
  put32(&b[18], dwMaxVideoFrameSize);
  put32(&b[22], dwMaxPayloadTransferSize);
  put32(&b[26], dwClockFrequency);
  b[30] = bmFramingInfo;
  b[31] = bPreferedVersion;
  b[32] = bMinVersion;
  b[33] = bMaxVersion;
  return b;
}

StreamingControl StreamingControl::decode(std::span<const uint8_t> in, const StreamingControl& base) {
  // Start from base's bytes, overwrite the prefix the host sent, then read every field.
  std::array<uint8_t, kStreamingControlSize> b = base.encode();
  std::copy_n(in.begin(), std::min(in.size(), b.size()), b.begin());
  auto u16 = [&](size_t o) { return uint16_t(b[o] | (b[o + 1] << 8)); };
  auto u32 = [&](size_t o) { return uint32_t(b[o]) | (uint32_t(b[o + 1]) << 8) | (uint32_t(b[o + 2]) << 16) | (uint32_t(b[o + 3]) << 24); };
  StreamingControl c;
  c.bmHint = u16(0);
  c.bFormatIndex = b[2];
  c.bFrameIndex = b[3];
  c.dwFrameInterval = u32(4);
  c.wKeyFrameRate = u16(8);
  c.wPFrameRate = u16(10);
  c.wCompQuality = u16(12);
  c.wCompWindowSize = u16(14);
  c.wDelay = u16(16);
  c.dwMaxVideoFrameSize = u32(18);
  c.dwMaxPayloadTransferSize = u32(22);
  c.dwClockFrequency = u32(26);
  c.bmFramingInfo = b[30];
  c.bPreferedVersion = b[31];
  c.bMinVersion = b[32];
  c.bMaxVersion = b[33];
  return c;
}

Result<UvcNegotiator> UvcNegotiator::make(std::vector<UvcFormatDesc> formats, uint8_t streaming_interface,
                                          uint32_t max_payload) {
  if (formats.empty() || formats.size() > 255) return fail(EINVAL, "uvc: 1..255 formats are needed");
  for (const auto& f : formats) {
    if (f.frames.empty() || f.frames.size() > 255) return fail(EINVAL, "uvc: every format needs 1..255 frames");
    for (const auto& fr : f.frames) {
      if (fr.intervals.empty()) return fail(EINVAL, "uvc: every frame needs at least one interval");
    }
  }
  UvcNegotiator n;
  n.formats_ = std::move(formats);
  n.interface_ = streaming_interface;
  n.max_payload_ = max_payload;
  n.reset();
  return n;
}

void UvcNegotiator::reset() {
  probe_ = commit_ = def();
  has_commit_ = false;
  pending_cs_ = 0;
}

StreamingControl UvcNegotiator::make_control(uint8_t format, uint8_t frame, uint32_t interval) const {
  StreamingControl c;
  c.bmHint = 1;  // dwFrameInterval fixed
  c.bFormatIndex = format;
  c.bFrameIndex = frame;
  c.dwFrameInterval = interval;
  const UvcFrameDesc& fr = formats_[format - 1].frames[frame - 1];
  c.dwMaxVideoFrameSize = fr.max_frame_size;
  c.dwMaxPayloadTransferSize = max_payload_;
  c.dwClockFrequency = 48'000'000;  // f_uvc stamps PTS/SCR in 48 MHz units
  c.bmFramingInfo = 3;
  c.bPreferedVersion = c.bMinVersion = c.bMaxVersion = 1;
  return c;
}

StreamingControl UvcNegotiator::def() const { return make_control(1, 1, formats_[0].frames[0].intervals[0]); }

StreamingControl UvcNegotiator::max() const {
  const uint8_t f = uint8_t(formats_.size());
  const auto& frames = formats_.back().frames;
  const auto& iv = frames.back().intervals;
  return make_control(f, uint8_t(frames.size()), *std::min_element(iv.begin(), iv.end()));
}

StreamingControl UvcNegotiator::clamp(const StreamingControl& p) const {
  const uint8_t f = std::clamp<uint8_t>(p.bFormatIndex, 1, uint8_t(formats_.size()));
  const auto& frames = formats_[f - 1].frames;
  const uint8_t fr = std::clamp<uint8_t>(p.bFrameIndex, 1, uint8_t(frames.size()));
  const auto& iv = frames[fr - 1].intervals;
  uint32_t interval = iv[0];
  if (p.dwFrameInterval != 0) {
    for (uint32_t v : iv) {
      auto dist = [&](uint32_t x) { return x > p.dwFrameInterval ? x - p.dwFrameInterval : p.dwFrameInterval - x; };
      if (dist(v) < dist(interval)) interval = v;
    }
  }
  return make_control(f, fr, interval);
}

UvcReply UvcNegotiator::setup(const UsbSetup& req) {
  UvcReply r;
  auto stall = [&]() {
    ++stalls_;
    pending_cs_ = 0;
    return r;
  };
  const bool class_iface = (req.bRequestType & kTypeMask) == kTypeClass &&
                           (req.bRequestType & kRecipientMask) == kRecipientInterface;
  if (!class_iface || (req.wIndex & 0xff) != interface_) return stall();
  const uint8_t cs = uint8_t(req.wValue >> 8);
  if (cs != kVsProbeControl && cs != kVsCommitControl) return stall();
  const bool probe = cs == kVsProbeControl;
  auto reply_bytes = [&](std::span<const uint8_t> bytes) {
    r.length = int(std::min<size_t>({bytes.size(), req.wLength, r.data.size()}));
    std::copy_n(bytes.begin(), r.length, r.data.begin());
    return r;
  };
  auto reply_control = [&](const StreamingControl& c) {
    auto b = c.encode();
    return reply_bytes(b);
  };
  switch (req.bRequest) {
    case kUvcSetCur:
      if (req.wLength != kStreamingControlSize && req.wLength != kStreamingControlSize10) return stall();
      pending_cs_ = cs;
      r.length = req.wLength;  // the data stage follows as a DATA event
      return r;
    case kUvcGetCur:
      return reply_control(probe ? probe_ : commit_);
    case kUvcGetMin:
    case kUvcGetDef:
      if (!probe) return stall();
      return reply_control(def());
    case kUvcGetMax:
      if (!probe) return stall();
      return reply_control(max());
    case kUvcGetInfo: {
      const uint8_t info[] = {0x03};  // GET and SET supported
      return reply_bytes(info);
    }
    case kUvcGetLen: {
      const uint8_t len[] = {uint8_t(kStreamingControlSize), 0};
      return reply_bytes(len);
    }
    default:
      return stall();
  }
}

Result<bool> UvcNegotiator::data(std::span<const uint8_t> bytes) {
  const int cs = pending_cs_;
  pending_cs_ = 0;
  if (cs == 0) return fail(EBADMSG, "uvc: a DATA event without a SET_CUR before it: ignored");
  if (bytes.size() < 4)
    return fail(EBADMSG, "uvc: a " + std::to_string(bytes.size()) +
                             "-byte probe/commit DATA event (format and frame need 4): ignored");
  const StreamingControl& base = cs == kVsProbeControl ? probe_ : commit_;
  const StreamingControl c = clamp(StreamingControl::decode(bytes, base));
  if (cs == kVsProbeControl) {
    probe_ = c;
    return false;
  }
  commit_ = c;
  probe_ = c;
  has_commit_ = true;
  return true;
}

}  // namespace facet::output::usb
