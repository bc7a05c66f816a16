#pragma once
// Installer: the streaming install into the inactive slot (DESIGN §7), behind the USB transports'
// StreamingInstall (output/usb/install.h, its error codes).
//
// Order of work, and what a power cut at each point leaves (facet-powercut checks every one):
//   1. header + manifest buffered (≤ 1 MiB), signature, board and version checked — nothing written
//      anywhere before these pass (a rejected image leaves every byte of the slots and the state).
//   2. boot state: the target slot is marked empty (one record write), unless it already is.
//   3. each payload chunk buffered, its SHA-256 compared with the manifest, then written.
//   4. sync, read the whole payload back, re-hash every chunk and the payload (EILSEQ on mismatch).
//   5. boot state: target slot installed (version, size, SHA-256), made active, `trial_boots` trial
//      boots — one atomic record write. Cut before it: the old slot boots; after it: the new one
//      boots on trial and falls back if it never comes up healthy.
// An install is refused with EBUSY while the running slot is itself on trial (the other slot is
// then the only known-good one). When the target is the active slot (an install that has not been
// booted yet), step 2 also makes the running slot active again.
// Thread safety: every call locks; one session at a time (begin() while one runs: EBUSY unless
// the same owner restarts it).

#include <cstdint>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "facet/firmware/update/boot_state.h"
#include "facet/firmware/update/image.h"
#include "facet/output/usb/install.h"

namespace facet::firmware::update {

struct Policy {
  std::string board;                  // images must name it
  std::vector<PublicKey> trusted_keys;
  bool allow_downgrade = false;       // else the image's version must be ≥ the running slot's
  uint8_t trial_boots = 3;            // boots a new slot gets to be marked good (1..255)
};

// What an install did (for the log, status and tests).
struct InstallReport {
  int slot = -1;
  Version version;
  uint64_t payload_bytes = 0;
  bool slot_touched = false;  // a byte of the target slot (or the state) was written
};

class Installer {
 public:
  Installer(Slots slots, Policy policy) : slots_(slots), policy_(std::move(policy)) {}  // borrows the I/O

  // The slot this boot runs (from select_boot; −1 = unknown: the record's active slot is taken
  // as the running one). An install goes into the other slot; a second install before the reboot
  // replaces the pending one (which stops being active first).
  void set_booted(int slot);
  Result<void> begin(const std::string& owner = "", uint64_t declared_size = 0);
  Result<void> write(std::span<const uint8_t> bytes);
  Result<InstallReport> finish();
  void abort();

  // Whether the current/last session wrote anything (rejection-before-write checks).
  bool touched() const;
  bool active() const;
  std::string owner() const;
  std::optional<Error> last_error() const;
  std::optional<InstallReport> last_install() const;

 private:
  enum class Phase { kIdle, kHeader, kPayload, kDone, kFailed };
  Result<void> on_manifest();
  Result<void> flush_chunk();
  Result<void> fail_session(Error e);

  Slots slots_;
  Policy policy_;
  mutable std::mutex mu_;
  Phase phase_ = Phase::kIdle;
  std::string owner_;
  std::vector<uint8_t> buf_;
  std::optional<Manifest> manifest_;
  std::optional<ImageHeader> header_;
  int target_ = -1;
  int booted_ = -1;
  uint32_t chunk_ = 0;       // next chunk index
  uint64_t written_ = 0;     // payload bytes written
  uint64_t declared_ = 0;    // the size the transport announced (0 = unknown)
  bool touched_ = false;
  std::optional<Error> last_error_;
  std::optional<InstallReport> last_install_;
};

// The adapter the USB transports use: one per transport (its owner name), all on one Installer.
class InstallPort final : public output::usb::StreamingInstall {
 public:
  InstallPort(Installer& installer, std::string owner) : inst_(installer), owner_(std::move(owner)) {}
  Result<void> begin(uint64_t declared_size) override { return inst_.begin(owner_, declared_size); }
  Result<void> write(std::span<const uint8_t> bytes) override;
  Result<std::string> finish() override;
  void abort() override;

 private:
  Installer& inst_;
  std::string owner_;
};

}  // namespace facet::firmware::update
