#pragma once
// A StreamingInstall (usb/install.h) for the USB fuzz targets that checks its callers keep the
// session contract, and refuses when the input tells it to:
//   begin() only with no session open and no finish() running (a transport ends the old session
//   first); write() and finish() only inside a session; abort() never while finish() runs (it may
//   come after a session already ended: a no-op).
// finish() can be held (hold_finish) until release() so a target can send requests while a
// manifest is in progress; it runs on the DFU handler's worker thread, so the state is locked.

#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <span>
#include <string>

#include "facet/output/usb/install.h"
#include "fuzz_check.h"

namespace facet::fuzz {

class CheckedInstall final : public output::usb::StreamingInstall {
 public:
  // Knobs (set between calls, from the input).
  struct Faults {
    int begin_code = 0;         // begin() fails with this errno (0 = succeeds)
    uint32_t write_after = 0;   // write() fails once the session holds more bytes (0 = never)
    int write_code = EKEYREJECTED;
    int finish_code = 0;        // finish() fails with this errno (0 = succeeds)
    bool hold_finish = false;   // finish() waits for release()
  };

  Result<void> begin(uint64_t declared) override {
    std::lock_guard l(mu_);
    FUZZ_CHECK(!open_);
    FUZZ_CHECK(!finishing_);
    ++begins_;
    if (faults_.begin_code) return fail(faults_.begin_code, "begin refused");
    open_ = true;
    bytes_ = 0;
    declared_ = declared;
    return {};
  }
  Result<void> write(std::span<const uint8_t> b) override {
    std::lock_guard l(mu_);
    FUZZ_CHECK(open_);
    FUZZ_CHECK(!finishing_);
    bytes_ += b.size();
    if (declared_ && bytes_ > declared_) {
      open_ = false;
      return fail(E2BIG, "bytes past the declared size");
    }
    if (faults_.write_after && bytes_ > faults_.write_after) {
      open_ = false;
      return fail(faults_.write_code, "write refused");
    }
    return {};
  }
  Result<std::string> finish() override {
    std::unique_lock l(mu_);
    FUZZ_CHECK(open_);
    FUZZ_CHECK(!finishing_);
    open_ = false;
    finishing_ = true;
    cv_.wait(l, [this] { return !faults_.hold_finish || released_; });
    released_ = false;
    finishing_ = false;
    ++finishes_;
    if (faults_.finish_code) return fail(faults_.finish_code, "finish refused");
    return std::string("installed ") + std::to_string(bytes_) + " bytes";
  }
  void abort() override {
    std::lock_guard l(mu_);
    FUZZ_CHECK(!finishing_);
    open_ = false;
  }

  // Lets a held finish() return; with none waiting, the next one returns at once.
  void release() {
    std::lock_guard l(mu_);
    released_ = true;
    cv_.notify_all();
  }
  void set_faults(const Faults& f) {
    std::lock_guard l(mu_);
    faults_ = f;
    cv_.notify_all();
  }
  bool open() const {
    std::lock_guard l(mu_);
    return open_;
  }
  bool finishing() const {
    std::lock_guard l(mu_);
    return finishing_;
  }
  uint64_t bytes() const {
    std::lock_guard l(mu_);
    return bytes_;
  }
  uint64_t finishes() const {
    std::lock_guard l(mu_);
    return finishes_;
  }

 private:
  mutable std::mutex mu_;
  std::condition_variable cv_;
  Faults faults_;
  bool open_ = false, finishing_ = false, released_ = false;
  uint64_t bytes_ = 0, declared_ = 0, begins_ = 0, finishes_ = 0;
};

}  // namespace facet::fuzz
