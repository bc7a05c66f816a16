#include "facet/output/usb/dfu.h"

#include <cerrno>

namespace facet::output::usb {
namespace {

constexpr uint8_t kTypeMask = 0x60, kTypeClass = 0x20;

}  // namespace

const char* dfu_state_name(DfuState s) {
  switch (s) {
    case DfuState::kAppIdle: return "appIDLE";
    case DfuState::kAppDetach: return "appDETACH";
    case DfuState::kIdle: return "dfuIDLE";
    case DfuState::kDnloadSync: return "dfuDNLOAD-SYNC";
    case DfuState::kDnBusy: return "dfuDNBUSY";
    case DfuState::kDnloadIdle: return "dfuDNLOAD-IDLE";
    case DfuState::kManifestSync: return "dfuMANIFEST-SYNC";
    case DfuState::kManifest: return "dfuMANIFEST";
    case DfuState::kManifestWaitReset: return "dfuMANIFEST-WAIT-RESET";
    case DfuState::kUploadIdle: return "dfuUPLOAD-IDLE";
    case DfuState::kError: return "dfuERROR";
  }
  return "?";
}

const char* dfu_status_name(DfuStatus s) {
  static const char* const names[] = {"OK",          "errTARGET", "errFILE",     "errWRITE",    "errERASE",  "errCHECK_ERASED",
                                      "errPROG",     "errVERIFY", "errADDRESS",  "errNOTDONE",  "errFIRMWARE", "errVENDOR",
                                      "errUSBR",     "errPOR",    "errUNKNOWN",  "errSTALLEDPKT"};
  const unsigned i = unsigned(s);
  return i < 16 ? names[i] : "?";
}

const char* dfu_status_text(DfuStatus s) {
  switch (s) {
    case DfuStatus::kOk: return "no error";
    case DfuStatus::kErrTarget: return "the file is for this device but fails its verification (signature, downgrade, chunk hash)";
    case DfuStatus::kErrFile: return "the file is not for this device (not a facet image, another board)";
    case DfuStatus::kErrWrite: return "the device cannot write the slot";
    case DfuStatus::kErrErase: return "erase failed";
    case DfuStatus::kErrCheckErased: return "erase check failed";
    case DfuStatus::kErrProg: return "program failed";
    case DfuStatus::kErrVerify: return "the written slot failed read-back verification";
    case DfuStatus::kErrAddress: return "data out of range (a block out of order, or larger than the slot)";
    case DfuStatus::kErrNotDone: return "the download ended before the whole image arrived";
    case DfuStatus::kErrFirmware: return "the device's firmware is corrupt";
    case DfuStatus::kErrVendor: return "vendor-specific error";
    case DfuStatus::kErrUsbr: return "unexpected USB reset";
    case DfuStatus::kErrPor: return "unexpected power-on reset";
    case DfuStatus::kErrUnknown: return "unknown error";
    case DfuStatus::kErrStalledPkt: return "the device stalled an unexpected request";
  }
  return "?";
}

DfuStatus dfu_status_for_error(int code) {
  switch (code) {
    case ENOEXEC:
    case EMEDIUMTYPE:
    case E2BIG: return DfuStatus::kErrFile;
    case EKEYREJECTED:
    case EPERM:
    case EBADMSG:
    case EBUSY: return DfuStatus::kErrTarget;
    case EFBIG: return DfuStatus::kErrAddress;
    case ENODATA: return DfuStatus::kErrNotDone;
    case EILSEQ: return DfuStatus::kErrVerify;
    default: return DfuStatus::kErrWrite;
  }
}

DfuHandler::DfuHandler(StreamingInstall& target, Options options, ModeChange on_mode_change)
    : target_(target), opt_(options), on_mode_change_(std::move(on_mode_change)) {}

DfuHandler::~DfuHandler() { wait_manifest(); }

void DfuHandler::wait_manifest() {
  if (manifest_.joinable()) manifest_.join();
}

bool DfuHandler::stall_locked() {
  ++snap_.stalls;
  // A manifest in progress cannot be taken back: its result decides the state (GETSTATUS). A
  // download in progress ends here (else its session stayed open in dfuERROR and beyond).
  if (snap_.dfu_mode && snap_.state != DfuState::kError && snap_.state != DfuState::kManifest) {
    snap_.state = DfuState::kError;
    snap_.status = DfuStatus::kErrStalledPkt;
    snap_.message = "a request this state does not allow was stalled";
    if (session_) {
      target_.abort();
      session_ = false;
      ++snap_.installs_failed;
      snap_.last_status = DfuStatus::kErrStalledPkt;
      snap_.message += "; the download was aborted";
    }
  }
  return false;
}

void DfuHandler::error_locked(DfuStatus st, std::string message) {
  snap_.state = DfuState::kError;
  snap_.status = st;
  snap_.last_status = st;
  snap_.message = std::move(message);
  if (session_) {
    target_.abort();
    session_ = false;
    ++snap_.installs_failed;
  }
}

std::vector<uint8_t> DfuHandler::status_reply_locked() {
  uint32_t poll = snap_.state == DfuState::kManifest ? opt_.manifest_poll_ms : opt_.dnload_poll_ms;
  if (!snap_.dfu_mode) poll = 0;
  return {uint8_t(snap_.status), uint8_t(poll), uint8_t(poll >> 8), uint8_t(poll >> 16), uint8_t(snap_.state), 0};
}

bool DfuHandler::in_request(const SetupPacket& s, std::vector<uint8_t>& reply, int64_t now_ns) {
  std::unique_lock lock(mu_);
  reply.clear();
  last_request_ns_ = now_ns;
  if ((s.request_type & kTypeMask) != kTypeClass) return stall_locked();
  switch (DfuRequest(s.request)) {
    case DfuRequest::kGetStatus: {
      if (s.length < 6) return stall_locked();
      if (snap_.state == DfuState::kDnloadSync) {
        snap_.state = DfuState::kDnloadIdle;
      } else if (snap_.state == DfuState::kManifestSync && !manifest_running_) {
        // Manifestation: the install's finish() (read-back, slot switch) on a worker thread.
        wait_manifest();
        manifest_running_ = true;
        manifest_done_ = false;
        snap_.state = DfuState::kManifest;
        manifest_ = std::thread([this] {
          auto r = target_.finish();
          std::lock_guard l(mu_);
          manifest_result_ = std::move(r);
          manifest_done_ = true;
        });
      } else if (snap_.state == DfuState::kManifest && manifest_done_) {
        manifest_running_ = false;
        session_ = false;
        if (manifest_result_) {
          snap_.state = DfuState::kIdle;
          snap_.status = DfuStatus::kOk;
          snap_.last_status = DfuStatus::kOk;
          snap_.message = *manifest_result_;
          ++snap_.installs_ok;
          leave_at_reset_ = true;
        } else {
          snap_.state = DfuState::kError;
          snap_.status = dfu_status_for_error(manifest_result_.error().code);
          snap_.last_status = snap_.status;
          snap_.message = manifest_result_.error().message;
          ++snap_.installs_failed;
        }
      }
      reply = status_reply_locked();
      return true;
    }
    case DfuRequest::kGetState:
      if (s.length < 1) return stall_locked();
      reply = {uint8_t(snap_.state)};
      return true;
    default:
      return stall_locked();  // UPLOAD (not offered) and anything unknown
  }
}

bool DfuHandler::accept_out(const SetupPacket& s, int64_t now_ns) {
  {
    std::lock_guard lock(mu_);
    last_request_ns_ = now_ns;
    if ((s.request_type & kTypeMask) != kTypeClass) return stall_locked();
    const DfuRequest r = DfuRequest(s.request);
    if (!snap_.dfu_mode) {
      if (r != DfuRequest::kDetach || s.length != 0 || snap_.state != DfuState::kAppIdle) return stall_locked();
      snap_.state = DfuState::kAppDetach;
      detach_deadline_ns_ = now_ns + int64_t(std::min<uint32_t>(s.value, opt_.max_detach_ms)) * 1'000'000;
      return true;
    }
    switch (r) {
      case DfuRequest::kDnload:
        if (s.length > opt_.transfer_size) return stall_locked();
        if (snap_.state == DfuState::kIdle) {
          // No new session once the device is about to re-enumerate: set_mode would abort it,
          // in the middle of its manifest if the host got that far.
          if (s.length == 0 || mode_requested_ || reset_seen_) return stall_locked();
          return true;  // the session starts in out_data
        }
        if (snap_.state == DfuState::kDnloadIdle) {
          if (s.length == 0) {
            snap_.state = DfuState::kManifestSync;
            return true;
          }
          if (s.value != next_block_) {
            error_locked(DfuStatus::kErrAddress, "DNLOAD block " + std::to_string(s.value) + " out of order (expected " +
                                                     std::to_string(next_block_) + ")");
            return false;
          }
          return true;
        }
        return stall_locked();
      case DfuRequest::kClrStatus:
        if (snap_.state != DfuState::kError || s.length != 0) return stall_locked();
        snap_.state = DfuState::kIdle;
        snap_.status = DfuStatus::kOk;
        return true;
      case DfuRequest::kAbort:
        if (s.length != 0) return stall_locked();
        if (snap_.state == DfuState::kIdle || snap_.state == DfuState::kDnloadIdle || snap_.state == DfuState::kDnloadSync) {
          if (session_) {
            target_.abort();
            session_ = false;
            ++snap_.installs_failed;
            snap_.message = "download aborted by the host";
          }
          snap_.state = DfuState::kIdle;
          return true;
        }
        return stall_locked();
      case DfuRequest::kDetach:
        // dfu-util -R / -e in DFU mode: back to runtime now if idle, else after the reset.
        if (snap_.state != DfuState::kIdle || s.length != 0) return stall_locked();
        leave_at_reset_ = true;
        return true;
      default:
        return stall_locked();
    }
  }
}

void DfuHandler::out_data(const SetupPacket& s, std::span<const uint8_t> data, int64_t) {
  std::lock_guard lock(mu_);
  if (!snap_.dfu_mode || DfuRequest(s.request) != DfuRequest::kDnload || s.length == 0) return;
  if (data.size() != s.length) {
    error_locked(DfuStatus::kErrNotDone, "DNLOAD block " + std::to_string(s.value) + ": " + std::to_string(data.size()) +
                                             " of " + std::to_string(s.length) + " bytes arrived");
    return;
  }
  if (snap_.state == DfuState::kIdle) {
    if (auto r = target_.begin(0); !r) {
      error_locked(dfu_status_for_error(r.error().code), r.error().message);
      ++snap_.installs_failed;
      return;
    }
    session_ = true;
    snap_.bytes = 0;
    snap_.blocks = 0;
    snap_.message.clear();
    next_block_ = s.value;
  } else if (snap_.state != DfuState::kDnloadIdle) {
    return;
  }
  if (auto r = target_.write(data); !r) {
    error_locked(dfu_status_for_error(r.error().code), r.error().message);
    return;
  }
  snap_.bytes += data.size();
  ++snap_.blocks;
  next_block_ = uint16_t(next_block_ + 1);
  snap_.state = DfuState::kDnloadSync;
}

void DfuHandler::request_mode(bool dfu) {
  if (on_mode_change_) on_mode_change_(dfu);
}

void DfuHandler::on_disable(int64_t now_ns) {
  std::lock_guard lock(mu_);
  if (mode_requested_ || reset_seen_) return;
  if (!snap_.dfu_mode && snap_.state == DfuState::kAppDetach) {
    reset_to_dfu_ = true;
  } else if (snap_.dfu_mode && leave_at_reset_ && !manifest_running_ &&
             (snap_.state == DfuState::kIdle || snap_.state == DfuState::kError)) {
    reset_to_dfu_ = false;
  } else {
    return;
  }
  reset_seen_ = true;
  reset_deadline_ns_ = now_ns + 1'000'000'000;
}

void DfuHandler::on_enable(int64_t) {
  bool to_dfu = false;
  {
    std::lock_guard lock(mu_);
    if (!reset_seen_ || mode_requested_) return;
    mode_requested_ = true;
    reset_seen_ = false;
    to_dfu = reset_to_dfu_;
  }
  request_mode(to_dfu);
}

void DfuHandler::tick(int64_t now_ns) {
  bool change = false, to_dfu = true;
  {
    std::lock_guard lock(mu_);
    if (mode_requested_) return;
    if (reset_seen_ && now_ns >= reset_deadline_ns_) {
      change = true;
      to_dfu = reset_to_dfu_;
      reset_seen_ = false;
    } else if (!reset_seen_ && !snap_.dfu_mode && snap_.state == DfuState::kAppDetach && now_ns >= detach_deadline_ns_) {
      change = true;
    } else if (!reset_seen_ && snap_.dfu_mode && !session_ && !manifest_running_) {
      if (last_request_ns_ < 0) last_request_ns_ = now_ns;
      const int64_t quiet = now_ns - last_request_ns_;
      if ((leave_at_reset_ && quiet >= int64_t(opt_.leave_after_ms) * 1'000'000) || quiet >= int64_t(opt_.idle_ms) * 1'000'000) {
        change = true;
        to_dfu = false;
      }
    }
    if (change) mode_requested_ = true;
  }
  if (change) request_mode(to_dfu);
}

void DfuHandler::set_mode(bool dfu_mode) {
  std::lock_guard lock(mu_);
  snap_.dfu_mode = dfu_mode;
  snap_.state = dfu_mode ? DfuState::kIdle : DfuState::kAppIdle;
  if (!dfu_mode) snap_.status = DfuStatus::kOk;
  leave_at_reset_ = false;
  mode_requested_ = false;
  reset_seen_ = false;
  last_request_ns_ = -1;
  if (session_) {
    target_.abort();
    session_ = false;
  }
}

DfuHandler::Snapshot DfuHandler::snapshot() const {
  std::lock_guard lock(mu_);
  return snap_;
}

}  // namespace facet::output::usb
