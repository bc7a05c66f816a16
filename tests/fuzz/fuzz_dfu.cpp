// Fuzz target: the DFU interface's class-request state machine (output/usb/dfu.h) behind the
// FunctionFS ep0 event handler (usb/ffs.h Ep0Handler, with the head tracker's interface beside
// it), driven by a host and a bus that do anything. The input is a sequence of events; the first
// byte of each picks (mod 9):
//   0  a raw SETUP event: 8 bytes (bRequestType, bRequest, wValue, wIndex, wLength; LE)
//   1  a request to the DFU interface: r (bit 7 IN, bit 6 standard type instead of class, bits
//      0-2 bRequest), wValue (2 bytes), a wLength code (length_code)
//   2  a raw ep0 read: n (0..48), then n bytes (several, partial or unknown events)
//   3  a bus event: BIND, UNBIND, ENABLE, DISABLE, SUSPEND, RESUME or an unknown type
//   4  time passes: 2 bytes of ms, then the ep0 thread's tick()
//   5  the owner re-enumerates in the mode the handler asked for (set_mode), if it asked
//   6  the install's faults: 4 bytes (checked_install.h)
//   7  a held finish() (a manifest in progress) is let go and waited for
//   8  the ep0 read fails (EINTR, EAGAIN or ESHUTDOWN)
// An OUT data stage takes the next byte d: 0xFF = the host gave up (the read fails); bit 7 set =
// only d & 0x7F bytes came; else all wLength; the bytes are the input's next ones, then 0xA5.
// FUZZ_TRACE=1 in the environment prints the state after each event.
// Properties: every SETUP gets exactly one answer (a reply no longer than wLength, a stall, or its
// data stage read); GETSTATUS tells the state and status the handler holds and makes progress
// (DNLOAD-SYNC → DNLOAD-IDLE, MANIFEST-SYNC → MANIFEST, a finished MANIFEST → dfuIDLE or
// dfuERROR); the state is one of its mode's; an install session is open exactly in DNLOAD-SYNC,
// DNLOAD-IDLE and MANIFEST-SYNC, and no session call breaks the install's contract; a mode change
// is asked for once, for the other mode, until the owner made it.

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "checked_install.h"
#include "facet/output/usb/dfu.h"
#include "facet/output/usb/ffs.h"
#include "fuzz_check.h"
#include "fuzz_input.h"

using namespace facet;
using namespace facet::output::usb;

namespace {

int64_t g_now = 1'000'000'000;  // the fake clock (ns); the target is single-threaded per input
int64_t fake_now() { return g_now; }

using fuzz::Input;

// wLength codes: small values as they are, then the edges that matter.
uint16_t length_code(uint8_t c) {
  switch (c) {
    case 250: return kDfuTransferSize;
    case 251: return kDfuTransferSize + 1;
    case 252: return 6;
    case 253: return 0xFFFF;
    case 254: return 1024;
    case 255: return 5;
    default: return c;
  }
}

// ep0 as Ep0Handler sees it: the first read of handle_once() gets the queued events; later reads
// and writes during it are the SETUPs' answers (stall = the opposite direction, zero length).
class Io final : public Ep0Io {
 public:
  explicit Io(Input& in) : in_(in) {}

  void queue(std::vector<uint8_t> events, int read_errno = 0) {
    events_ = std::move(events);
    read_errno_ = read_errno;
    delivered_ = false;
    answers_ = 0;
    stalled_ = false;
    replied_ = false;
    reply_.clear();
  }
  // The one SETUP queued, when the checks can name it (nullptr: raw bytes, several or none).
  const SetupPacket* single = nullptr;

  ssize_t read(void* buf, size_t n) override {
    if (!delivered_) {
      delivered_ = true;
      if (read_errno_) {
        errno = read_errno_;
        return -1;
      }
      const size_t k = std::min(n, events_.size());
      if (k) std::memcpy(buf, events_.data(), k);
      return ssize_t(k);
    }
    ++answers_;
    if (single) {
      if (single->in()) {
        FUZZ_CHECK(buf == nullptr && n == 0);  // the only read an IN request gets is its stall
        stalled_ = true;
        errno = EL2HLT;
        return -1;
      }
      FUZZ_CHECK(n == single->length);
    }
    if (buf == nullptr && n == 0 && single == nullptr) return -1;  // maybe an IN's stall
    const uint8_t d = in_.byte();
    if (d == 0xFF) {
      errno = ESHUTDOWN;
      return -1;
    }
    const size_t got = (d & 0x80) ? std::min<size_t>(n, d & 0x7F) : n;
    auto* out = static_cast<uint8_t*>(buf);
    for (size_t k = 0; k < got; ++k) out[k] = in_.more() ? in_.byte() : 0xA5;
    return ssize_t(got);
  }
  ssize_t write(const void* buf, size_t n) override {
    FUZZ_CHECK(delivered_);
    ++answers_;
    if (single) {
      if (!single->in()) {
        FUZZ_CHECK(buf == nullptr && n == 0);  // an OUT request is answered by a write only as a stall
        stalled_ = true;
        errno = EL2HLT;
        return -1;
      }
      FUZZ_CHECK(n <= single->length);
      replied_ = true;
      const auto* b = static_cast<const uint8_t*>(buf);
      reply_.assign(b, b + n);
    }
    return ssize_t(n);
  }

  int answers() const { return answers_; }
  bool stalled() const { return stalled_; }
  bool replied() const { return replied_; }
  const std::vector<uint8_t>& reply() const { return reply_; }

 private:
  Input& in_;
  std::vector<uint8_t> events_;
  int read_errno_ = 0;
  bool delivered_ = true;
  int answers_ = 0;
  bool stalled_ = false, replied_ = false;
  std::vector<uint8_t> reply_;
};

std::vector<uint8_t> event(Ep0Event type, const SetupPacket& s = {}) {
  std::vector<uint8_t> e(kEp0EventSize, 0);
  e[0] = s.request_type;
  e[1] = s.request;
  e[2] = uint8_t(s.value);
  e[3] = uint8_t(s.value >> 8);
  e[4] = uint8_t(s.index);
  e[5] = uint8_t(s.index >> 8);
  e[6] = uint8_t(s.length);
  e[7] = uint8_t(s.length >> 8);
  e[8] = uint8_t(type);
  return e;
}

bool dfu_mode_state(DfuState s) {
  switch (s) {
    case DfuState::kIdle:
    case DfuState::kDnloadSync:
    case DfuState::kDnloadIdle:
    case DfuState::kManifestSync:
    case DfuState::kManifest:
    case DfuState::kError: return true;
    default: return false;
  }
}

bool session_state(DfuState s) {
  return s == DfuState::kDnloadSync || s == DfuState::kDnloadIdle || s == DfuState::kManifestSync;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const bool trace = std::getenv("FUZZ_TRACE") != nullptr;  // one line per event
  Input in{data, size};
  g_now = 1'000'000'000;
  fuzz::CheckedInstall install;
  fuzz::CheckedInstall::Faults faults;
  bool asked = false, asked_mode = false;
  bool manifest_joined = false;  // the worker of the current manifest has ended
  Io io(in);
  FfsLayout layout;
  layout.dfu = true;
  HeadTracker ht(output::hid::UniqueId{});
  {
    DfuHandler dfu(install, DfuHandler::Options{}, [&](bool dfu_mode) {
      FUZZ_CHECK(!asked);  // once, until the owner made the change
      asked = true;
      asked_mode = dfu_mode;
    });
    Ep0Handler ep0(io, layout, &ht, &dfu);
    ep0.set_clock(&fake_now);
    const int dfu_if = layout.dfu_interface();

    while (in.more()) {
      const DfuHandler::Snapshot before = dfu.snapshot();
      const uint8_t op = in.byte() % 9;
      SetupPacket s;
      bool is_setup = false;
      if (op == 0 || op == 1) {
        if (op == 0) {
          s.request_type = in.byte();
          s.request = in.byte();
          s.value = in.u16();
          s.index = in.u16();
          s.length = in.u16();
        } else {
          const uint8_t r = in.byte();
          s.request_type = uint8_t((r & 0x80) | ((r & 0x40) ? 0x00 : 0x20) | 0x01);
          s.request = r & 7;
          s.value = in.u16();
          s.index = uint16_t(dfu_if);
          s.length = length_code(in.byte());
        }
        is_setup = true;
        io.single = &s;
        io.queue(event(Ep0Event::kSetup, s));
      } else if (op == 2) {
        const size_t n = std::min<size_t>(in.byte() % 49, size - in.i);
        io.single = nullptr;
        io.queue(std::vector<uint8_t>(data + in.i, data + in.i + n));
        in.i += n;
      } else if (op == 3) {
        static const Ep0Event kinds[] = {Ep0Event::kBind,    Ep0Event::kUnbind,  Ep0Event::kEnable, Ep0Event::kDisable,
                                         Ep0Event::kSuspend, Ep0Event::kResume, Ep0Event(9)};
        io.single = nullptr;
        io.queue(event(kinds[in.byte() % 7]));
      } else if (op == 4) {
        g_now += int64_t(in.u16()) * 1'000'000;
        dfu.tick(g_now);
      } else if (op == 5) {
        if (asked) {
          asked = false;
          dfu.set_mode(asked_mode);
        }
      } else if (op == 6) {
        static const int codes[] = {0, EKEYREJECTED, EMEDIUMTYPE, EFBIG, ENODATA, EILSEQ, EBUSY, EIO};
        faults.begin_code = codes[in.byte() % 8];
        faults.write_after = uint32_t(in.byte()) * 64;
        const uint8_t f = in.byte();
        faults.write_code = codes[1 + f % 7];
        faults.finish_code = codes[(f >> 3) % 8];
        faults.hold_finish = in.byte() & 1;
        install.set_faults(faults);
      } else if (op == 7) {
        install.release();
        dfu.wait_manifest();
        manifest_joined = true;
      } else {
        static const int errs[] = {EINTR, EAGAIN, ESHUTDOWN};
        io.single = nullptr;
        io.queue({}, errs[in.byte() % 3]);
      }
      if (op <= 3 || op == 8) {
        const auto r = ep0.handle_once();
        FUZZ_CHECK(r.has_value() || op == 8);
      }
      // Without a held finish() the manifest's worker ends by itself: wait for it, so that what
      // the next GETSTATUS sees does not depend on thread timing.
      if (!faults.hold_finish) {
        dfu.wait_manifest();
        manifest_joined = true;
      }
      const DfuHandler::Snapshot after = dfu.snapshot();

      if (is_setup) {
        FUZZ_CHECK(io.answers() == 1);
        const bool to_dfu = (s.request_type & 0x1F) == 0x01 && int(s.index & 0xFF) == dfu_if;
        const bool get_status = to_dfu && s.in() && (s.request_type & 0x60) == 0x20 &&
                                s.request == uint8_t(DfuRequest::kGetStatus) && s.length >= 6;
        if (get_status) {
          FUZZ_CHECK(io.replied());
          FUZZ_CHECK(io.reply().size() == 6);
          FUZZ_CHECK(io.reply()[0] == uint8_t(after.status));
          FUZZ_CHECK(io.reply()[4] == uint8_t(after.state));
          if (before.state == DfuState::kDnloadSync) FUZZ_CHECK(after.state == DfuState::kDnloadIdle);
          if (before.state == DfuState::kManifestSync) {
            FUZZ_CHECK(after.state == DfuState::kManifest);
            manifest_joined = false;
            if (!faults.hold_finish) {
              dfu.wait_manifest();
              manifest_joined = true;
            }
          }
          if (before.state == DfuState::kManifest && manifest_joined)
            FUZZ_CHECK(after.state == DfuState::kIdle || after.state == DfuState::kError);
        }
      }
      const DfuHandler::Snapshot now = dfu.snapshot();
      if (trace)
        std::fprintf(stderr, "op %d: %s %s, %s, session %d\n", op, now.dfu_mode ? "dfu" : "runtime",
                     dfu_state_name(now.state), dfu_status_name(now.status), int(install.open()));
      if (now.dfu_mode) {
        FUZZ_CHECK(dfu_mode_state(now.state));
      } else {
        FUZZ_CHECK(now.state == DfuState::kAppIdle || now.state == DfuState::kAppDetach);
      }
      if (now.state != DfuState::kManifest) {
        // Outside a manifest no finish() runs, and the session is open exactly in its states.
        FUZZ_CHECK(!install.finishing());
        FUZZ_CHECK(install.open() == (now.dfu_mode && session_state(now.state)));
      }
      if (asked) FUZZ_CHECK(asked_mode != now.dfu_mode);
    }
    install.release();
    faults.hold_finish = false;
    install.set_faults(faults);
  }  // ~DfuHandler waits for a manifest in progress
  return 0;
}
