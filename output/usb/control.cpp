#include "facet/output/usb/control.h"

#include <algorithm>
#include <cstring>

#include "facet/hal/crc32.h"

namespace facet::output::usb {
namespace {

uint16_t get16(const uint8_t* p) { return uint16_t(p[0] | p[1] << 8); }
uint32_t get32(const uint8_t* p) { return uint32_t(p[0]) | uint32_t(p[1]) << 8 | uint32_t(p[2]) << 16 | uint32_t(p[3]) << 24; }
void put16(uint8_t* p, uint16_t v) {
  p[0] = uint8_t(v);
  p[1] = uint8_t(v >> 8);
}
void put32(uint8_t* p, uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = uint8_t(v >> (8 * i));
}

std::string hex2(uint8_t v) {
  static const char d[] = "0123456789abcdef";
  return std::string("0x") + d[v >> 4] + d[v & 15];
}

}  // namespace

const char* op_name(uint8_t op) {
  switch (Op(op & ~kResponseBit)) {
    case Op::kStatus: return "status";
    case Op::kConfigGet: return "config-get";
    case Op::kConfigSet: return "config-set";
    case Op::kConfigApply: return "config-apply";
    case Op::kStats: return "stats";
    case Op::kRecenter: return "recenter";
    case Op::kReboot: return "reboot";
    case Op::kUpdateBegin: return "update-begin";
    case Op::kUpdateData: return "update-data";
    case Op::kUpdateEnd: return "update-end";
    case Op::kUpdateStatus: return "update-status";
    case Op::kCalibrateBegin: return "calibrate-begin";
    case Op::kCalibrateStatus: return "calibrate-status";
    case Op::kCalibrateCancel: return "calibrate-cancel";
    case Op::kUsersList: return "users-list";
    case Op::kUserDelete: return "user-delete";
  }
  return "unknown";
}

Result<nlohmann::json> ControlHandler::calibrate_begin(const std::string&, int) {
  return fail(EOPNOTSUPP, "calibrate-begin: this device has no per-user mode");
}
Result<nlohmann::json> ControlHandler::calibrate_status() {
  return fail(EOPNOTSUPP, "calibrate-status: this device has no per-user mode");
}
Result<nlohmann::json> ControlHandler::calibrate_cancel() {
  return fail(EOPNOTSUPP, "calibrate-cancel: this device has no per-user mode");
}
Result<nlohmann::json> ControlHandler::users_list() { return fail(EOPNOTSUPP, "users-list: this device has no per-user mode"); }
Result<nlohmann::json> ControlHandler::user_delete(const std::string&) {
  return fail(EOPNOTSUPP, "user-delete: this device has no per-user mode");
}

std::vector<uint8_t> encode_frame(const Frame& in) {
  Frame f = in;
  if (f.payload.size() > kMaxPayload) {
    f.status = EMSGSIZE;
    f.payload = R"({"error":"response larger than the protocol's 65536-byte payload limit"})";
  }
  std::vector<uint8_t> b(kControlHeaderSize + f.payload.size() + kControlCrcSize);
  b[0] = kControlMagic0;
  b[1] = kControlMagic1;
  b[2] = kControlVersion;
  b[3] = f.op;
  put16(&b[4], f.seq);
  put16(&b[6], f.status);
  put32(&b[8], uint32_t(f.payload.size()));
  std::memcpy(&b[kControlHeaderSize], f.payload.data(), f.payload.size());
  const size_t body = kControlHeaderSize + f.payload.size();
  put32(&b[body], hal::crc32({b.data(), body}));
  return b;
}

// ─── FrameParser ───

FrameParser::FrameParser() : buf_(kMaxFrame) {}

size_t FrameParser::push(std::span<const uint8_t> bytes, int64_t now_ns) {
  const size_t n = std::min(bytes.size(), buf_.size() - len_);
  if (n == 0) return 0;
  if (len_ == 0) first_byte_ns_ = now_ns;
  std::memcpy(&buf_[len_], bytes.data(), n);
  len_ += n;
  return n;
}

void FrameParser::drop(size_t n) {
  n = std::min(n, len_);
  std::memmove(buf_.data(), buf_.data() + n, len_ - n);
  len_ -= n;
}

FrameParser::Event FrameParser::next(int64_t now_ns) {
  Event ev;
  while (len_ > 0) {
    if (buf_[0] != kControlMagic0 || (len_ >= 2 && buf_[1] != kControlMagic1)) {
      size_t i = 1;
      while (i < len_ && !(buf_[i] == kControlMagic0 && (i + 1 == len_ || buf_[i + 1] == kControlMagic1))) ++i;
      drop(i);
      if (!in_garbage_) {
        in_garbage_ = true;
        ev.kind = Event::Kind::kError;
        ev.error = EPROTO;
        ev.what = "bytes that are not a frame (no \"fc\" magic) were skipped";
        return ev;
      }
      continue;
    }
    const bool timed_out = now_ns - first_byte_ns_ > kPartialTimeoutNs;
    if (len_ < kControlHeaderSize) {
      if (!timed_out) return ev;
      ev.kind = Event::Kind::kError;
      ev.error = ETIMEDOUT;
      ev.what = "a truncated frame (" + std::to_string(len_) + " bytes, no complete header) was dropped";
      drop(len_);
      return ev;
    }
    in_garbage_ = false;
    const uint8_t version = buf_[2];
    ev.op = buf_[3];
    ev.seq = get16(&buf_[4]);
    const uint32_t n = get32(&buf_[8]);
    if (n > kMaxPayload) {
      drop(2);  // resync after this magic
      ev.kind = Event::Kind::kError;
      ev.error = EMSGSIZE;
      ev.what = "payload length " + std::to_string(n) + " exceeds " + std::to_string(kMaxPayload);
      return ev;
    }
    const size_t total = kControlHeaderSize + n + kControlCrcSize;
    if (len_ < total) {
      if (!timed_out) return ev;
      ev.kind = Event::Kind::kError;
      ev.error = ETIMEDOUT;
      ev.what = "a truncated frame (" + std::to_string(len_) + " of " + std::to_string(total) +
                " bytes) was dropped";
      drop(len_);
      return ev;
    }
    if (version != kControlVersion) {
      drop(total);
      ev.kind = Event::Kind::kError;
      ev.error = EPROTONOSUPPORT;
      ev.what = "protocol version " + std::to_string(version) + " (this device speaks " +
                std::to_string(kControlVersion) + ")";
      first_byte_ns_ = now_ns;
      return ev;
    }
    const uint32_t crc = get32(&buf_[kControlHeaderSize + n]);
    if (crc != hal::crc32({buf_.data(), kControlHeaderSize + n})) {
      drop(total);
      ev.kind = Event::Kind::kError;
      ev.error = EBADMSG;
      ev.what = "CRC mismatch";
      first_byte_ns_ = now_ns;
      return ev;
    }
    ev.kind = Event::Kind::kFrame;
    ev.frame.op = ev.op;
    ev.frame.seq = ev.seq;
    ev.frame.status = get16(&buf_[6]);
    ev.frame.payload.assign(reinterpret_cast<const char*>(&buf_[kControlHeaderSize]), n);
    drop(total);
    first_byte_ns_ = now_ns;
    return ev;
  }
  return ev;
}

// ─── ControlServer ───

std::vector<uint8_t> ControlServer::error_frame(uint8_t op, uint16_t seq, int code, const std::string& what) {
  ++counters_.errors;
  Frame f;
  f.op = uint8_t(op | kResponseBit);
  f.seq = seq;
  f.status = uint16_t(code);
  f.payload = nlohmann::json{{"error", what}}.dump();
  return encode_frame(f);
}

std::vector<uint8_t> ControlServer::handle(const Frame& req) {
  ++counters_.requests;
  if (req.op & kResponseBit)
    return error_frame(req.op, req.seq, EOPNOTSUPP, "opcode " + hex2(req.op) + " is a response, not a request");
  // A retry is the same request again (sequence, opcode and payload); another request that
  // happens to reuse the sequence runs (it used to get the previous request's response).
  if (last_seq_ && *last_seq_ == req.seq && last_op_ == req.op && last_payload_ == req.payload &&
      !last_response_.empty()) {
    ++counters_.retries;
    return last_response_;
  }
  const std::string name = op_name(req.op);
  if (name == "unknown") return error_frame(req.op, req.seq, EOPNOTSUPP, "unknown opcode " + hex2(req.op));
  Result<nlohmann::json> r = nlohmann::json::object();
  if (Op(req.op) >= Op::kUpdateBegin && Op(req.op) <= Op::kUpdateStatus) {
    r = update_request(req);  // update-data's payload is binary, not JSON
  } else {
    nlohmann::json arg;
    bool has_arg = !req.payload.empty();
    if (has_arg) {
      arg = nlohmann::json::parse(req.payload, nullptr, /*allow_exceptions=*/false);
      if (arg.is_discarded() || !arg.is_object())
        return error_frame(req.op, req.seq, EINVAL, name + ": the payload must be a JSON object");
    }
    switch (Op(req.op)) {
      case Op::kStatus: r = handler_.status(); break;
      case Op::kConfigGet: r = handler_.config_get(); break;
      case Op::kConfigSet:
        if (!has_arg) return error_frame(req.op, req.seq, EINVAL, "config-set: the payload must be a merge patch");
        r = handler_.config_set(arg);
        break;
      case Op::kConfigApply: r = handler_.config_apply(has_arg ? &arg : nullptr); break;
      case Op::kStats: r = handler_.stats(); break;
      case Op::kRecenter:
        if (auto v = handler_.recenter(); !v) r = unexpected<Error>(v.error());
        break;
      case Op::kReboot:
        if (auto v = handler_.reboot(); !v) r = unexpected<Error>(v.error());
        break;
      case Op::kCalibrateBegin:
      case Op::kUserDelete: {
        if (!has_arg || !arg.contains("name") || !arg["name"].is_string())
          return error_frame(req.op, req.seq, EINVAL, name + ": the payload must be {\"name\": \"USER\"}");
        if (Op(req.op) == Op::kUserDelete) {
          r = handler_.user_delete(arg["name"].get<std::string>());
          break;
        }
        int unguided = 0;
        if (arg.contains("unguided")) {
          const auto& u = arg["unguided"];
          // A JSON integer only (not 12.5, "12", true). An unsigned one beyond INT64_MAX reads back
          // negative, so the one range check refuses every value out of bounds.
          const int64_t v = u.is_number_integer() ? u.get<int64_t>() : -1;
          if (v < 0 || v > kMaxUnguidedFrames)
            return error_frame(req.op, req.seq, EINVAL,
                               name + ": unguided: must be a whole number of frames from 0 to " +
                                   std::to_string(kMaxUnguidedFrames) + " (0: the prompts), not " + u.dump());
          unguided = int(v);
        }
        r = handler_.calibrate_begin(arg["name"].get<std::string>(), unguided);
        break;
      }
      case Op::kCalibrateStatus: r = handler_.calibrate_status(); break;
      case Op::kCalibrateCancel: r = handler_.calibrate_cancel(); break;
      case Op::kUsersList: r = handler_.users_list(); break;
      default: break;
    }
  }
  if (!r) return error_frame(req.op, req.seq, r.error().code, r.error().message);
  Frame f;
  f.op = uint8_t(req.op | kResponseBit);
  f.seq = req.seq;
  f.payload = r->dump();
  last_seq_ = req.seq;
  last_op_ = req.op;
  last_payload_ = req.payload;
  last_response_ = encode_frame(f);
  return last_response_;
}

Result<nlohmann::json> ControlServer::update_request(const Frame& req) {
  if (Op(req.op) == Op::kUpdateStatus) return handler_.update_status();
  StreamingInstall* inst = handler_.installer();
  const std::string name = op_name(req.op);
  if (!inst) return fail(EOPNOTSUPP, name + ": this device takes no updates (the board has no update slots)");
  auto end_session = [&](Error e) -> Result<nlohmann::json> {
    if (update_open_) inst->abort();
    update_open_ = false;
    return unexpected<Error>(std::move(e));
  };
  switch (Op(req.op)) {
    case Op::kUpdateBegin: {
      auto arg = nlohmann::json::parse(req.payload, nullptr, false);
      if (arg.is_discarded() || !arg.is_object() || !arg.contains("size") || !arg["size"].is_number_unsigned() ||
          arg["size"].get<uint64_t>() == 0)
        return fail(EINVAL, "update-begin: the payload must be {\"size\": <image bytes, > 0>}");
      if (update_open_) inst->abort();
      update_open_ = false;
      if (auto r = inst->begin(arg["size"].get<uint64_t>()); !r) return unexpected<Error>(r.error());
      update_open_ = true;
      update_received_ = 0;
      return nlohmann::json::object();
    }
    case Op::kUpdateData: {
      if (!update_open_) return fail(EPROTO, "update-data: no update-begin before it");
      if (req.payload.size() < 8) return end_session(Error(EPROTO, "update-data: the payload has no 8-byte offset"));
      uint64_t off = 0;
      for (int i = 7; i >= 0; --i) off = off << 8 | uint8_t(req.payload[size_t(i)]);
      if (off != update_received_)
        return end_session(Error(EPROTO, "update-data: offset " + std::to_string(off) + " out of order (expected " +
                                             std::to_string(update_received_) + ")"));
      const auto* p = reinterpret_cast<const uint8_t*>(req.payload.data()) + 8;
      if (auto r = inst->write({p, req.payload.size() - 8}); !r) return end_session(r.error());
      update_received_ += req.payload.size() - 8;
      return nlohmann::json{{"received", update_received_}};
    }
    case Op::kUpdateEnd: {
      if (!update_open_) return fail(EPROTO, "update-end: no update-begin before it");
      update_open_ = false;
      auto r = inst->finish();
      if (!r) return unexpected<Error>(r.error());
      return nlohmann::json{{"result", *r}};
    }
    default: return fail(EOPNOTSUPP, name);
  }
}

void ControlServer::drain(int64_t now_ns, std::vector<std::vector<uint8_t>>& out) {
  for (;;) {
    FrameParser::Event ev = parser_.next(now_ns);
    if (ev.kind == FrameParser::Event::Kind::kNone) return;
    if (ev.kind == FrameParser::Event::Kind::kError) {
      if (ev.error == EPROTO) ++counters_.resyncs;
      out.push_back(error_frame(ev.op, ev.seq, ev.error, ev.what));
      continue;
    }
    out.push_back(handle(ev.frame));
  }
}

std::vector<std::vector<uint8_t>> ControlServer::feed(std::span<const uint8_t> bytes, int64_t now_ns) {
  std::vector<std::vector<uint8_t>> out;
  drain(now_ns, out);  // a stale partial frame expires before new bytes could be read as its rest
  while (!bytes.empty()) {
    size_t took = parser_.push(bytes, now_ns);
    bytes = bytes.subspan(took);
    drain(now_ns, out);
    if (took == 0 && parser_.buffered() == kMaxFrame) break;  // cannot happen: a full buffer parses
  }
  drain(now_ns, out);
  return out;
}

std::vector<std::vector<uint8_t>> ControlServer::poll(int64_t now_ns) {
  std::vector<std::vector<uint8_t>> out;
  drain(now_ns, out);
  return out;
}

void ControlServer::reset() {
  if (update_open_ && handler_.installer()) handler_.installer()->abort();
  update_open_ = false;
  parser_ = FrameParser();
  last_seq_.reset();
  last_payload_.clear();
  last_response_.clear();
}

}  // namespace facet::output::usb
