#include "facet/output/usb/ffs.h"

#include "facet/hal/clock.h"
#include "facet/output/usb/dfu.h"

#include <cerrno>
#include <cstring>

namespace facet::output::usb {
namespace {

// USB 2.0 ch. 9 and HID 1.11 constants.
enum : uint8_t {
  kDescInterface = 0x04, kDescEndpoint = 0x05, kDescHid = 0x21, kDescReport = 0x22,
  kXferBulk = 0x02, kXferInterrupt = 0x03,
  kReqGetDescriptor = 0x06,
  kHidGetReport = 0x01, kHidGetIdle = 0x02, kHidGetProtocol = 0x03,
  kHidSetReport = 0x09, kHidSetIdle = 0x0A, kHidSetProtocol = 0x0B,
  kReportInput = 1, kReportFeature = 3,
};
constexpr uint8_t kTypeMask = 0x60, kTypeStandard = 0x00, kTypeClass = 0x20;
constexpr uint8_t kRecipMask = 0x1F, kRecipInterface = 0x01;

void put16(std::vector<uint8_t>& b, uint16_t v) {
  b.push_back(uint8_t(v));
  b.push_back(uint8_t(v >> 8));
}
void put32(std::vector<uint8_t>& b, uint32_t v) {
  for (int i = 0; i < 4; ++i) b.push_back(uint8_t(v >> (8 * i)));
}
void set32(std::vector<uint8_t>& b, size_t at, uint32_t v) {
  for (int i = 0; i < 4; ++i) b[at + size_t(i)] = uint8_t(v >> (8 * i));
}

void interface(std::vector<uint8_t>& b, uint8_t number, uint8_t endpoints, uint8_t cls, uint8_t string) {
  b.insert(b.end(), {9, kDescInterface, number, 0, endpoints, cls, 0, 0, string});
}
void endpoint(std::vector<uint8_t>& b, uint8_t address, uint8_t type, uint16_t packet, uint8_t interval) {
  b.insert(b.end(), {7, kDescEndpoint, address, type});
  put16(b, packet);
  b.push_back(interval);
}
std::array<uint8_t, 9> hid_descriptor() {
  const uint16_t len = uint16_t(hid::head_tracker_report_descriptor().size());
  return {9, kDescHid, 0x11, 0x01, 0x00, 1, kDescReport, uint8_t(len), uint8_t(len >> 8)};
}

// One speed's descriptors; returns how many.
uint32_t speed_set(std::vector<uint8_t>& b, const FfsLayout& l, bool high_speed) {
  uint32_t n = 0;
  uint8_t string = 1;
  if (l.head_tracker) {
    interface(b, uint8_t(l.head_tracker_interface()), 1, 0x03, string++);
    auto h = hid_descriptor();
    b.insert(b.end(), h.begin(), h.end());
    endpoint(b, 0x81, kXferInterrupt, kHeadTrackerPacket, high_speed ? 4 : 1);
    n += 3;
  }
  if (l.control) {
    interface(b, uint8_t(l.control_interface()), 2, 0xFF, string++);
    const uint16_t p = high_speed ? kBulkPacketHs : kBulkPacketFs;
    endpoint(b, 0x02, kXferBulk, p, 0);
    endpoint(b, 0x83, kXferBulk, p, 0);
    n += 3;
  }
  if (l.dfu) {
    // DFU 1.1 interface; no functional descriptor (Linux 6.1's FunctionFS refuses type 0x21 here).
    b.insert(b.end(), {9, kDescInterface, uint8_t(l.dfu_interface()), 0, 0, 0xFE, 0x01, uint8_t(l.dfu_mode ? 2 : 1), string++});
    n += 1;
  }
  return n;
}

}  // namespace

std::vector<uint8_t> ffs_descriptors(const FfsLayout& l) {
  const bool os = l.winusb && l.control;
  std::vector<uint8_t> b;
  put32(b, kFfsDescriptorsMagicV2);
  put32(b, 0);  // length, set below
  put32(b, kFfsHasFsDesc | kFfsHasHsDesc | (os ? kFfsHasMsOsDesc : 0));
  const size_t counts = b.size();
  put32(b, 0);
  put32(b, 0);
  if (os) put32(b, 1);
  uint32_t fs = speed_set(b, l, false);
  uint32_t hs = speed_set(b, l, true);
  set32(b, counts, fs);
  set32(b, counts + 4, hs);
  if (os) {
    // Extended Compat ID feature descriptor for the control interface.
    const uint8_t intf = uint8_t(l.control_interface());
    b.push_back(intf);
    put32(b, 11 + 24);
    put16(b, 1);  // bcdVersion
    put16(b, 4);  // wIndex: extended compat ID
    b.push_back(1);  // bCount
    b.push_back(0);
    b.push_back(intf);  // bFirstInterfaceNumber
    b.push_back(0);     // reserved (kernels before the ExtCompat fix insist on 0, later ones set 1)
    const char id[8] = {'W', 'I', 'N', 'U', 'S', 'B', 0, 0};
    b.insert(b.end(), id, id + 8);
    b.insert(b.end(), 8 + 6, 0);  // sub-compatible ID, reserved
  }
  set32(b, 4, uint32_t(b.size()));
  return b;
}

std::vector<uint8_t> ffs_strings(const FfsLayout& l) {
  std::vector<std::string> strings;
  if (l.head_tracker) strings.push_back("facet head tracker");
  if (l.control) strings.push_back("facet control");
  if (l.dfu) strings.push_back("facet DFU");
  std::vector<uint8_t> b;
  put32(b, kFfsStringsMagic);
  put32(b, 0);
  put32(b, uint32_t(strings.size()));
  put32(b, 1);
  put16(b, 0x0409);
  for (const auto& s : strings) {
    b.insert(b.end(), s.begin(), s.end());
    b.push_back(0);
  }
  set32(b, 4, uint32_t(b.size()));
  return b;
}

// ─── HeadTracker ───

HeadTracker::HeadTracker(const hid::UniqueId& unique_id) : id_(unique_id) {}

bool HeadTracker::in_request(const SetupPacket& s, std::vector<uint8_t>& reply) {
  std::lock_guard lock(mu_);
  reply.clear();
  if ((s.request_type & kTypeMask) == kTypeStandard && s.request == kReqGetDescriptor) {
    if ((s.value >> 8) == kDescReport && (s.value & 0xFF) == 0) {
      auto d = hid::head_tracker_report_descriptor();
      reply.assign(d.begin(), d.end());
      return true;
    }
    if ((s.value >> 8) == kDescHid && (s.value & 0xFF) == 0) {
      auto h = hid_descriptor();
      reply.assign(h.begin(), h.end());
      return true;
    }
    return false;
  }
  if ((s.request_type & kTypeMask) != kTypeClass) return false;
  switch (s.request) {
    case kHidGetReport: {
      const uint8_t type = uint8_t(s.value >> 8), id = uint8_t(s.value);
      if (type == kReportFeature && id == hid::kHeadTrackerInfoReportId) {
        auto b = hid::encode_head_tracker_info(id_);
        reply.assign(b.begin(), b.end());
      } else if (type == kReportFeature && id == hid::kHeadTrackerReportId) {
        auto b = hid::encode_head_tracker_state(state_);
        reply.assign(b.begin(), b.end());
      } else if (type == kReportInput && id == hid::kHeadTrackerReportId) {
        hid::HeadTrackerInput in = latest_;
        in[0] = hid::kHeadTrackerReportId;
        reply.assign(in.begin(), in.end());
      } else {
        return false;
      }
      return true;
    }
    case kHidGetIdle:
      reply = {idle_};
      return true;
    case kHidGetProtocol:
      reply = {1};  // report protocol (no boot protocol)
      return true;
    default:
      return false;
  }
}

bool HeadTracker::accept_out(const SetupPacket& s) const {
  if ((s.request_type & kTypeMask) != kTypeClass) return false;
  switch (s.request) {
    case kHidSetReport:
      return (s.value >> 8) == kReportFeature && (s.value & 0xFF) == hid::kHeadTrackerReportId &&
             s.length == hid::kHeadTrackerStateSize;
    case kHidSetIdle:
      return s.length == 0;
    case kHidSetProtocol:
      return s.length == 0 && s.value == 1;  // only the report protocol exists
    default:
      return false;
  }
}

void HeadTracker::out_data(const SetupPacket& s, std::span<const uint8_t> data) {
  std::lock_guard lock(mu_);
  if (s.request == kHidSetIdle) {
    idle_ = uint8_t(s.value >> 8);
    return;
  }
  if (s.request != kHidSetReport) return;
  auto st = hid::decode_head_tracker_state(data);
  if (!st) return;  // wrong ID byte in the data: the request was already acknowledged; ignore it
  if (st->active() && !state_.active()) sent_any_ = false;  // first report goes out at once
  state_ = *st;
  ++set_reports_;
}

void HeadTracker::disable() {
  std::lock_guard lock(mu_);
  state_ = {};
  fresh_ = false;
  sent_any_ = false;
}

void HeadTracker::offer(const hid::HeadTrackerInput& report) {
  std::lock_guard lock(mu_);
  latest_ = report;
  fresh_ = true;
}

bool HeadTracker::next_report(int64_t now_ns, hid::HeadTrackerInput& out, int64_t& wait_ns) {
  std::lock_guard lock(mu_);
  const int64_t period = int64_t(state_.period_ms() * 1e6);
  if (!state_.active()) {
    wait_ns = 100'000'000;  // nothing to do until SET_REPORT; re-checked at this pace
    return false;
  }
  if (sent_any_ && now_ns - last_sent_ns_ < period) {
    wait_ns = period - (now_ns - last_sent_ns_);
    return false;
  }
  if (!fresh_) {
    wait_ns = 1'000'000;  // due, but no new result yet
    return false;
  }
  out = latest_;
  fresh_ = false;
  // Keep the grid of the requested period (no drift), unless we fell behind by a whole period.
  last_sent_ns_ = sent_any_ && now_ns - last_sent_ns_ < 2 * period ? last_sent_ns_ + period : now_ns;
  sent_any_ = true;
  ++sent_;
  wait_ns = period;
  return true;
}

hid::HeadTrackerState HeadTracker::state() const {
  std::lock_guard lock(mu_);
  return state_;
}
uint64_t HeadTracker::sent() const {
  std::lock_guard lock(mu_);
  return sent_;
}
uint64_t HeadTracker::set_reports() const {
  std::lock_guard lock(mu_);
  return set_reports_;
}
void HeadTracker::report_dropped() {
  std::lock_guard lock(mu_);
  ++dropped_;
}
uint64_t HeadTracker::dropped() const {
  std::lock_guard lock(mu_);
  return dropped_;
}

// ─── Ep0Handler ───

Ep0Handler::Ep0Handler(Ep0Io& io, FfsLayout layout, HeadTracker* ht, DfuHandler* dfu)
    : io_(io), layout_(layout), ht_(ht), dfu_(dfu), now_ns_(&hal::monotonic_ns) {}

void Ep0Handler::stall(const SetupPacket& s) {
  ++counters_.stalled;
  // The opposite of the data direction stalls; ep0 answers it with −1/EL2HLT, as expected.
  if (s.in()) {
    (void)io_.read(nullptr, 0);
  } else {
    (void)io_.write(nullptr, 0);
  }
}

void Ep0Handler::reply(const SetupPacket& s, std::span<const uint8_t> data) {
  size_t n = std::min<size_t>(data.size(), s.length);
  ++counters_.answered;
  (void)io_.write(data.data(), n);
}

void Ep0Handler::on_setup(const SetupPacket& s) {
  ++counters_.setups;
  const bool to_dfu = dfu_ && layout_.dfu && (s.request_type & kRecipMask) == kRecipInterface &&
                      int(s.index & 0xFF) == layout_.dfu_interface();
  if (to_dfu) {
    const int64_t now = now_ns_();
    if (s.in()) {
      std::vector<uint8_t> data;
      if (!dfu_->in_request(s, data, now)) return stall(s);
      return reply(s, data);
    }
    if (!dfu_->accept_out(s, now)) return stall(s);
    std::vector<uint8_t> buf(s.length);
    ssize_t n = io_.read(buf.data(), s.length);
    if (n < 0) return;  // the host gave up on the transfer
    ++counters_.answered;
    dfu_->out_data(s, {buf.data(), size_t(n)}, now);
    return;
  }
  const bool to_ht = ht_ && layout_.head_tracker && (s.request_type & kRecipMask) == kRecipInterface &&
                     int(s.index & 0xFF) == layout_.head_tracker_interface();
  if (!to_ht) {
    stall(s);
    return;
  }
  if (s.in()) {
    std::vector<uint8_t> data;
    if (!ht_->in_request(s, data)) {
      stall(s);
      return;
    }
    reply(s, data);
    return;
  }
  std::array<uint8_t, 64> buf{};
  if (!ht_->accept_out(s) || s.length > buf.size()) {
    stall(s);
    return;
  }
  ssize_t n = io_.read(buf.data(), s.length);
  if (n < 0) return;  // the host gave up on the transfer; nothing to apply
  ++counters_.answered;
  ht_->out_data(s, {buf.data(), size_t(n)});
}

Result<void> Ep0Handler::handle_once() {
  std::array<uint8_t, kEp0EventSize * 4> buf{};
  ssize_t n = io_.read(buf.data(), buf.size());
  if (n < 0) {
    int e = errno;
    if (e == EINTR || e == EAGAIN) return {};
    return fail(e, std::string("ffs: read ep0: ") + std::strerror(e));
  }
  if (n % ssize_t(kEp0EventSize) != 0) ++counters_.bad_events;
  for (size_t off = 0; off + kEp0EventSize <= size_t(n); off += kEp0EventSize) {
    const uint8_t* e = &buf[off];
    ++counters_.events;
    switch (Ep0Event(e[8])) {
      case Ep0Event::kBind: bound_ = true; break;
      case Ep0Event::kUnbind:
        bound_ = enabled_ = false;
        if (ht_) ht_->disable();
        if (dfu_) dfu_->on_disable(now_ns_());
        break;
      case Ep0Event::kEnable:
        enabled_ = true;
        if (dfu_) dfu_->on_enable(now_ns_());
        break;
      case Ep0Event::kDisable:
        enabled_ = false;
        if (ht_) ht_->disable();
        if (dfu_) dfu_->on_disable(now_ns_());
        break;
      case Ep0Event::kSuspend:
      case Ep0Event::kResume: break;
      case Ep0Event::kSetup: {
        SetupPacket s;
        s.request_type = e[0];
        s.request = e[1];
        s.value = uint16_t(e[2] | e[3] << 8);
        s.index = uint16_t(e[4] | e[5] << 8);
        s.length = uint16_t(e[6] | e[7] << 8);
        on_setup(s);
        break;
      }
      default: ++counters_.bad_events; break;
    }
  }
  return {};
}

}  // namespace facet::output::usb
