// Fuzz target: the USB vendor control protocol's device side (output/usb/control.h ControlServer:
// the frame parser, the request dispatch, the retry cache and the update session), as a host that
// sends anything drives it over the bulk pair (docs/usb-control-protocol.md). The input is a
// sequence of events; the first byte of each picks (mod 6):
//   0  raw bulk bytes: n, then n bytes, in one feed
//   1  a frame with the right CRC: opcode, sequence (2 bytes), a payload code c, then
//      c & 0x7F payload bytes (c bit 7: an update-data payload, the 8-byte offset of the bytes
//      sent so far first); a split byte k (0: one feed; else two feeds, split at k); a flip byte
//      (non-zero: that byte of the frame is XORed with 0x5A)
//   2  time passes: 2 bytes of ms, then poll()
//   3  the host goes away: reset()
//   4  the handler: a byte (errno its requests fail with, every other code succeeds; bit 7: no
//      installer, unless a session is open), the installer's faults: 3 bytes (checked_install.h)
//   5  a JSON request: opcode, then n and n bytes of JSON text (usually valid) as the payload
// Properties: every response is one whole frame a host's FrameParser reads back (response bit,
// CRC, a JSON object payload; an error status carries {"error": text}); a frame of its own in an
// empty parser gets exactly one response, for its opcode and sequence (the same response again
// only when it repeats the previous request); no request runs more often than responses go out;
// the parser's buffer stays within a frame; the update session keeps the install's contract.

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "checked_install.h"
#include "facet/hal/crc32.h"
#include "facet/output/usb/control.h"
#include "fuzz_check.h"
#include "fuzz_input.h"

using namespace facet;
using namespace facet::output::usb;

namespace {

using fuzz::Input;

// Answers every request from a small state of its own; `code` makes them all fail.
class Handler final : public ControlHandler {
 public:
  fuzz::CheckedInstall install;
  int code = 0;
  bool has_installer = true;
  uint64_t calls = 0;

  Result<nlohmann::json> status() override { return answer({{"protocol", 1}, {"state", "running"}}); }
  Result<nlohmann::json> config_get() override { return answer({{"config", running_}, {"staged", !staged_.is_null()}}); }
  Result<nlohmann::json> config_set(const nlohmann::json& patch) override {
    FUZZ_CHECK(patch.is_object());
    if (code) return answer({});
    if (staged_.is_null()) staged_ = running_;
    staged_.merge_patch(patch);
    return answer({{"config", staged_}});
  }
  Result<nlohmann::json> config_apply(const nlohmann::json* doc) override {
    FUZZ_CHECK(doc == nullptr || doc->is_object());
    if (!doc && staged_.is_null() && !code) {
      ++calls;
      return fail(ENOENT, "config-apply: nothing staged");
    }
    if (code) return answer({});
    running_ = doc ? *doc : staged_;
    staged_ = nullptr;
    return answer({{"saved", "/tmp/none"}, {"restart", true}});
  }
  Result<nlohmann::json> stats() override { return answer({{"frames_captured", calls}}); }
  Result<void> recenter() override {
    ++calls;
    if (code) return fail(code, "recenter refused");
    return {};
  }
  Result<void> reboot() override {
    ++calls;
    if (code) return fail(code, "reboot refused");
    return {};
  }
  StreamingInstall* installer() override {
    ++calls;  // an update request runs through here
    return has_installer ? &install : nullptr;
  }
  Result<nlohmann::json> update_status() override { return answer({{"installing", install.open()}}); }

 private:
  Result<nlohmann::json> answer(nlohmann::json j) {
    ++calls;
    if (code) return fail(code, "refused (errno " + std::to_string(code) + ")");
    return j;
  }
  nlohmann::json running_ = nlohmann::json::object(), staged_;
};

// Checks one response frame as a host reads it.
void check_response(const std::vector<uint8_t>& bytes, int64_t now) {
  FUZZ_CHECK(bytes.size() >= kControlHeaderSize + kControlCrcSize && bytes.size() <= kMaxFrame);
  FrameParser host;
  FUZZ_CHECK(host.push(bytes, now) == bytes.size());
  const FrameParser::Event ev = host.next(now);
  FUZZ_CHECK(ev.kind == FrameParser::Event::Kind::kFrame);
  FUZZ_CHECK(host.buffered() == 0);
  FUZZ_CHECK(ev.frame.op & kResponseBit);
  const auto j = nlohmann::json::parse(ev.frame.payload, nullptr, false);
  FUZZ_CHECK(!j.is_discarded() && j.is_object());
  if (ev.frame.status != 0) FUZZ_CHECK(j.contains("error") && j["error"].is_string());
}

std::vector<uint8_t> frame(uint8_t op, uint16_t seq, const std::string& payload) {
  Frame f;
  f.op = op;
  f.seq = seq;
  f.payload = payload;
  return encode_frame(f);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  Input in{data, size};
  Handler handler;
  ControlServer server(handler);
  int64_t now = 1'000'000'000;
  uint64_t update_sent = 0;  // update-data bytes since the last update-begin, as the host counts
  std::vector<uint8_t> last_request, last_response;  // the previous request answered with success

  // Responses of feeds other than send_alone's: they may have replaced the server's retry cache,
  // so the next replay is not predicted from the last send_alone.
  auto check_all = [&](const std::vector<std::vector<uint8_t>>& out, uint64_t calls_before) {
    for (const auto& r : out) check_response(r, now);
    FUZZ_CHECK(handler.calls - calls_before <= out.size());
    if (!out.empty()) last_request.clear();
  };
  // A frame sent on its own into an empty parser: exactly one response, for it; a success that
  // ran nothing is a replay, which only the same request as the previous success gets.
  auto send_alone = [&](const std::vector<uint8_t>& req) {
    const uint64_t calls = handler.calls;
    const auto out = server.feed(req, now);
    for (const auto& r : out) check_response(r, now);
    FUZZ_CHECK(handler.calls - calls <= out.size());
    FUZZ_CHECK(out.size() == 1);
    const auto& r = out[0];
    FUZZ_CHECK(r[3] == (req[3] | kResponseBit));
    FUZZ_CHECK(r[4] == req[4] && r[5] == req[5]);
    const bool ok = r[6] == 0 && r[7] == 0;
    const bool request = !(req[3] & kResponseBit) && std::string(op_name(req[3])) != "unknown";
    if (ok && handler.calls == calls && !last_request.empty()) FUZZ_CHECK(req == last_request && r == last_response);
    if (request && !last_request.empty() && req == last_request) FUZZ_CHECK(r == last_response && handler.calls == calls);
    if (ok) {
      last_request = req;
      last_response = r;
    }
  };
  while (in.more()) {
    const uint8_t op = in.byte() % 6;
    if (op == 0) {
      const std::string b = in.take(in.byte());
      const uint64_t calls = handler.calls;
      check_all(server.feed({reinterpret_cast<const uint8_t*>(b.data()), b.size()}, now), calls);
    } else if (op == 1 || op == 5) {
      const uint8_t fop = in.byte();
      uint16_t seq = 0;
      std::string payload;
      if (op == 1) {
        seq = in.u16();
        const uint8_t c = in.byte();
        if (c & 0x80) {
          for (int k = 0; k < 8; ++k) payload.push_back(char(uint8_t(update_sent >> (8 * k))));
        }
        payload += in.take(c & 0x7F);
      } else {
        seq = uint16_t(in.i * 7919u);
        payload = in.take(in.byte());
      }
      if (Op(fop) == Op::kUpdateBegin) update_sent = 0;
      if (Op(fop) == Op::kUpdateData && payload.size() >= 8) update_sent += payload.size() - 8;
      std::vector<uint8_t> req = frame(fop, seq, payload);
      const uint8_t split = op == 1 ? in.byte() : 0;
      const uint8_t flip = op == 1 ? in.byte() : 0;
      if (flip) req[flip % req.size()] ^= 0x5A;
      if (split == 0 && flip == 0 && server.buffered() == 0) {
        send_alone(req);
      } else {
        const size_t at = split % req.size();
        const uint64_t calls = handler.calls;
        auto out = server.feed({req.data(), at}, now);
        auto rest = server.feed({req.data() + at, req.size() - at}, now);
        out.insert(out.end(), rest.begin(), rest.end());
        check_all(out, calls);
      }
    } else if (op == 2) {
      const int64_t ms = in.u16();
      now += ms * 1'000'000;
      const uint64_t calls = handler.calls;
      check_all(server.poll(now), calls);
      FUZZ_CHECK(server.buffered() == 0 || ms * 1'000'000 <= kPartialTimeoutNs);  // a partial frame expired
    } else if (op == 3) {
      server.reset();
      last_request.clear();
      last_response.clear();
    } else {
      static const int codes[] = {0, EINVAL, EPERM, ENOENT, EAGAIN, EROFS, EBUSY, EIO};
      const uint8_t h = in.byte();
      handler.code = codes[h % 8];
      if (!handler.install.open()) handler.has_installer = !(h & 0x80);  // facetd's never goes mid-session
      fuzz::CheckedInstall::Faults f;
      f.begin_code = codes[in.byte() % 8];
      f.write_after = uint32_t(in.byte()) * 16;
      const uint8_t w = in.byte();
      f.write_code = codes[1 + w % 7];
      f.finish_code = codes[(w >> 3) % 8];
      handler.install.set_faults(f);
    }
  }
  return 0;
}
