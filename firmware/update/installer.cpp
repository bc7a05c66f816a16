#include "facet/firmware/update/installer.h"

#include <algorithm>

namespace facet::firmware::update {

Result<void> Installer::fail_session(Error e) {
  phase_ = Phase::kFailed;
  buf_.clear();
  buf_.shrink_to_fit();
  last_error_ = e;
  return unexpected<Error>(std::move(e));
}

void Installer::set_booted(int slot) {
  std::lock_guard lock(mu_);
  booted_ = slot;
}

Result<void> Installer::begin(const std::string& owner, uint64_t declared_size) {
  std::lock_guard lock(mu_);
  const bool in_progress = phase_ == Phase::kHeader || phase_ == Phase::kPayload;
  if (in_progress && owner != owner_)
    return fail(EBUSY, "update: an install from " + (owner_.empty() ? std::string("another client") : owner_) +
                           " is in progress");
  BootStateStore store(*slots_.state);
  auto loaded = store.load();
  if (!loaded) return unexpected<Error>(loaded.error());
  const BootRecord r = *loaded ? **loaded : factory_record();
  const int running = booted_ >= 0 ? booted_ : r.active;
  if (r.slots[running].state == SlotState::kInstalled)
    return fail(EBUSY, std::string("update: the running slot ") + slot_letter(running) +
                           " is on trial (not yet marked good); its fallback must not be overwritten");
  owner_ = owner;
  phase_ = Phase::kHeader;
  buf_.clear();
  manifest_.reset();
  header_.reset();
  target_ = 1 - running;
  chunk_ = 0;
  written_ = 0;
  declared_ = declared_size;
  touched_ = false;
  last_error_.reset();
  return {};
}

Result<void> Installer::on_manifest() {
  auto m = parse_manifest(buf_, policy_.trusted_keys);
  if (!m) return fail_session(m.error());
  const ImageHeader& h = m->header;
  if (declared_ != 0 && declared_ != h.image_size())
    return fail_session(Error(declared_ < h.image_size() ? ENODATA : E2BIG,
                              "update: the client sends " + std::to_string(declared_) + " bytes but the image is " +
                                  std::to_string(h.image_size()) + (declared_ < h.image_size() ? " (truncated)" : "")));
  if (h.board != policy_.board)
    return fail_session(Error(EMEDIUMTYPE, "update: the image is for board '" + h.board + "', this is '" + policy_.board + "'"));
  BootStateStore store(*slots_.state);
  auto loaded = store.load();
  if (!loaded) return fail_session(loaded.error());
  BootRecord r = *loaded ? **loaded : factory_record();
  const Version running = r.slots[1 - target_].version;
  if (h.version < running && !policy_.allow_downgrade)
    return fail_session(Error(EPERM, "update: version " + h.version.to_string() + " is older than the running " +
                                         running.to_string() + " (this board allows no downgrade)"));
  BlockIo* slot = slots_.slot[target_];
  if (h.payload_size > slot->capacity())
    return fail_session(Error(EFBIG, "update: the payload (" + std::to_string(h.payload_size) + " bytes) is larger than slot '" +
                                         slot->name() + "' (" + std::to_string(slot->capacity()) + ")"));
  // Verified: from here on the target slot may be written. First it stops claiming anything.
  if (r.slots[target_].state != SlotState::kEmpty || r.active == target_ || !*loaded) {
    r.slots[target_] = SlotRecord{};
    if (r.active == target_) {  // a pending install being replaced: the running slot boots next
      r.active = uint8_t(1 - target_);
      r.tries_left = 0;
    }
    touched_ = true;
    if (auto s = store.save(r); !s) return fail_session(s.error());
  }
  buf_.erase(buf_.begin(), buf_.begin() + long(h.manifest_size + kSignatureSize));
  manifest_ = std::move(*m);
  phase_ = Phase::kPayload;
  return {};
}

Result<void> Installer::flush_chunk() {
  const ImageHeader& h = manifest_->header;
  const uint32_t n = h.chunk_bytes(chunk_);
  if (sha256({buf_.data(), n}) != manifest_->chunks[chunk_])
    return fail_session(Error(EBADMSG, "update: chunk " + std::to_string(chunk_) + " (bytes " +
                                           std::to_string(uint64_t(chunk_) * h.chunk_size) + "..) does not match its signed SHA-256"));
  touched_ = true;
  if (auto w = slots_.slot[target_]->write(uint64_t(chunk_) * h.chunk_size, {buf_.data(), n}); !w) return fail_session(w.error());
  buf_.erase(buf_.begin(), buf_.begin() + n);
  written_ += n;
  ++chunk_;
  return {};
}

Result<void> Installer::write(std::span<const uint8_t> bytes) {
  std::lock_guard lock(mu_);
  if (phase_ == Phase::kFailed) return unexpected<Error>(*last_error_);
  if (phase_ != Phase::kHeader && phase_ != Phase::kPayload)
    return fail(EINVAL, "update: write without begin (no install in progress)");
  while (!bytes.empty()) {
    if (phase_ == Phase::kHeader) {
      // Only what the header and manifest need is taken; the rest is payload.
      size_t want = kImageHeaderSize;
      if (buf_.size() >= kImageHeaderSize) {
        if (!header_) {
          auto h = parse_header(buf_);
          if (!h) return fail_session(h.error());
          header_ = *h;
        }
        want = header_->manifest_size + kSignatureSize;
      }
      const size_t take = std::min(bytes.size(), want - buf_.size());
      buf_.insert(buf_.end(), bytes.begin(), bytes.begin() + long(take));
      bytes = bytes.subspan(take);
      if (buf_.size() == kImageHeaderSize && !header_) {
        auto h = parse_header(buf_);
        if (!h) return fail_session(h.error());
        header_ = *h;
      }
      if (header_ && buf_.size() == header_->manifest_size + kSignatureSize) {
        if (auto r = on_manifest(); !r) return r;
      }
      continue;
    }
    const ImageHeader& h = manifest_->header;
    if (chunk_ >= h.chunk_count)
      return fail_session(Error(E2BIG, "update: bytes past the end of the image (" + std::to_string(h.image_size()) + " bytes)"));
    const uint32_t n = h.chunk_bytes(chunk_);
    const size_t take = std::min(bytes.size(), size_t(n) - buf_.size());
    buf_.insert(buf_.end(), bytes.begin(), bytes.begin() + long(take));
    bytes = bytes.subspan(take);
    if (buf_.size() == n) {
      if (auto r = flush_chunk(); !r) return r;
    }
  }
  return {};
}

Result<InstallReport> Installer::finish() {
  std::lock_guard lock(mu_);
  if (phase_ == Phase::kFailed) return unexpected<Error>(*last_error_);
  if (phase_ != Phase::kHeader && phase_ != Phase::kPayload) return fail(EINVAL, "update: finish without begin");
  auto failed = [&](Error e) -> Result<InstallReport> {
    (void)fail_session(e);
    return unexpected<Error>(std::move(e));
  };
  if (phase_ == Phase::kHeader || chunk_ < manifest_->header.chunk_count) {
    const uint64_t total = header_ ? header_->image_size() : 0;
    const uint64_t got = phase_ == Phase::kHeader ? buf_.size() : header_->manifest_size + kSignatureSize + written_ + buf_.size();
    return failed(Error(ENODATA, "update: the image ended after " + std::to_string(got) + " bytes" +
                                     (total ? " of " + std::to_string(total) : std::string(" (no complete manifest)"))));
  }
  const ImageHeader& h = manifest_->header;
  BlockIo& slot = *slots_.slot[target_];
  if (auto s = slot.sync(); !s) return failed(s.error());
  // Read back and re-hash: the bytes the next boot will find.
  // One pass: the slot's bytes must hash to the signed payload SHA-256 (which the boot selection
  // checks again). Only on a mismatch are the chunks re-hashed, to name the first bad one.
  std::vector<uint8_t> back(h.chunk_size);
  Sha256 whole;
  for (uint32_t i = 0; i < h.chunk_count; ++i) {
    const uint32_t n = h.chunk_bytes(i);
    if (auto r = slot.read(uint64_t(i) * h.chunk_size, {back.data(), n}); !r) return failed(r.error());
    whole.update({back.data(), n});
  }
  if (whole.final() != h.payload_sha256) {
    std::string which = "a payload whose SHA-256 is not the signed one";
    for (uint32_t i = 0; i < h.chunk_count; ++i) {
      const uint32_t n = h.chunk_bytes(i);
      if (slot.read(uint64_t(i) * h.chunk_size, {back.data(), n}) && sha256({back.data(), n}) != manifest_->chunks[i]) {
        which = "chunk " + std::to_string(i) + " differently";
        break;
      }
    }
    return failed(Error(EILSEQ, "update: slot '" + slot.name() + "' reads back " + which));
  }
  BootStateStore store(*slots_.state);
  auto loaded = store.load();
  if (!loaded) return failed(loaded.error());
  BootRecord r = *loaded ? **loaded : factory_record();
  r.slots[target_] = SlotRecord{SlotState::kInstalled, h.version, h.payload_size, h.payload_sha256};
  r.active = uint8_t(target_);
  r.tries_left = policy_.trial_boots;
  if (auto s = store.save(r); !s) return failed(s.error());
  InstallReport rep{target_, h.version, h.payload_size, true};
  last_install_ = rep;
  phase_ = Phase::kDone;
  buf_.clear();
  buf_.shrink_to_fit();
  return rep;
}

void Installer::abort() {
  std::lock_guard lock(mu_);
  if (phase_ == Phase::kHeader || phase_ == Phase::kPayload) {
    last_error_ = Error(ECANCELED, "update: aborted by " + (owner_.empty() ? std::string("the client") : owner_));
    phase_ = Phase::kIdle;
  }
  buf_.clear();
  buf_.shrink_to_fit();
}

bool Installer::touched() const {
  std::lock_guard lock(mu_);
  return touched_;
}
bool Installer::active() const {
  std::lock_guard lock(mu_);
  return phase_ == Phase::kHeader || phase_ == Phase::kPayload;
}
std::string Installer::owner() const {
  std::lock_guard lock(mu_);
  return owner_;
}
std::optional<Error> Installer::last_error() const {
  std::lock_guard lock(mu_);
  return last_error_;
}
std::optional<InstallReport> Installer::last_install() const {
  std::lock_guard lock(mu_);
  return last_install_;
}

Result<void> InstallPort::write(std::span<const uint8_t> bytes) { return inst_.write(bytes); }

Result<std::string> InstallPort::finish() {
  auto r = inst_.finish();
  if (!r) return unexpected<Error>(r.error());
  return std::string("installed version ") + r->version.to_string() + " (" + std::to_string(r->payload_bytes) +
         " bytes) into slot " + slot_letter(r->slot) + "; it boots on trial at the next boot";
}

void InstallPort::abort() {
  if (inst_.owner() == owner_) inst_.abort();
}

}  // namespace facet::firmware::update
