// Fuzz target: UVC probe/commit negotiation (output/usb/uvc_control.h) driven by a host that sends
// anything. The input is a sequence of events: a byte whose low bit is 0 starts a SETUP (the next 8
// bytes: bRequestType, bRequest, wValue, wIndex, wLength, little-endian), 1 a DATA event (the next
// byte is its length, 0..60, then that many bytes). Properties: a reply is a stall or at most
// wLength and 60 bytes long; the probe and the committed control always name a served format and
// frame and one of that frame's intervals, whatever the host proposed.

#include <algorithm>
#include <cstdint>
#include <span>

#include "facet/output/usb/uvc_control.h"
#include "fuzz_check.h"

using namespace facet::output::usb;

namespace {

const std::vector<UvcFormatDesc>& formats() {
  static const std::vector<UvcFormatDesc> f = {
      {false, {{640, 480, {333333, 666666}, 614400}, {320, 240, {333333}, 153600}}},
      {true, {{1280, 720, {333333, 666666, 1000000}, 1843200}}},
  };
  return f;
}

void check_served(const StreamingControl& c) {
  const auto& f = formats();
  FUZZ_CHECK(c.bFormatIndex >= 1 && c.bFormatIndex <= f.size());
  const auto& frames = f[c.bFormatIndex - 1].frames;
  FUZZ_CHECK(c.bFrameIndex >= 1 && c.bFrameIndex <= frames.size());
  const auto& iv = frames[c.bFrameIndex - 1].intervals;
  FUZZ_CHECK(std::find(iv.begin(), iv.end(), c.dwFrameInterval) != iv.end());
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  auto made = UvcNegotiator::make(formats(), 1, 3072);
  FUZZ_CHECK(made.has_value());
  UvcNegotiator& n = *made;
  size_t i = 0;
  while (i < size) {
    const uint8_t kind = data[i++];
    if ((kind & 1) == 0) {
      if (size - i < 8) break;
      UsbSetup s;
      s.bRequestType = data[i];
      s.bRequest = data[i + 1];
      s.wValue = uint16_t(data[i + 2] | data[i + 3] << 8);
      s.wIndex = uint16_t(data[i + 4] | data[i + 5] << 8);
      s.wLength = uint16_t(data[i + 6] | data[i + 7] << 8);
      i += 8;
      const UvcReply r = n.setup(s);
      FUZZ_CHECK(r.stall() || (r.length <= int(s.wLength) && r.length <= int(r.data.size())));
    } else {
      if (i >= size) break;
      const size_t len = std::min<size_t>({data[i++], 60, size - i});
      (void)n.data(std::span<const uint8_t>(data + i, len));
      i += len;
    }
    check_served(n.probe());
    if (n.has_commit()) check_served(n.committed());
  }
  return 0;
}
