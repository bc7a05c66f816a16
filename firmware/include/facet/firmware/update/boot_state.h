#pragma once
// The boot-state record and the A/B boot selection (DESIGN §7; docs/updates.md "Boot state").
//
// Record (132 bytes, little-endian), stored twice in the boot-state area, copy c at c × 4096:
//   0  4  magic "FBST"            16 16  boot id of the boot that last ran selection
//   4  2  format (1)              32 48  slot A: state u8, 0 u8, version u16 × 3, size u64 @+8,
//   6  2  record size (132)                    payload SHA-256 @+16
//   8  4  sequence                80 48  slot B (same)
//  12  1  active slot (0 A, 1 B) 128  4  CRC-32 of bytes 0..127
//  13  1  trial boots left
//  14  2  reserved
// A save writes sequence+1 into the copy the newest record is not in, then syncs: a cut during
// the write leaves that copy torn (bad CRC) and the other one, the previous record, wins. The
// newest valid copy wins (sequence compared as serial numbers, RFC 1982).
//
// Slot states: empty (nothing verified there; also while an install writes it), installed (written,
// read back and verified, booting on trial), good (marked healthy by facetd, or the factory
// slot), bad (its trials ran out, or its bytes no longer match its hash).
// Boot selection (select_boot): once per boot (the boot id; facetd restarting in the same boot
// does not count):
//   active slot installed: trial boots left > 0 → count one down and boot it;
//                           0 → mark it bad and fall back to the other slot
//   active slot good: boot it, no counter (a cut never rolls back a healthy slot)
//   the slot to boot is re-hashed (its size and SHA-256 from the record); when it fails, the other
//   slot if good and intact; when neither is, Recovery (docs/updates.md "When both slots fail").
// Thread safety: none; one thread (facetd start-up, the install, the health mark) at a time.

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "facet/firmware/update/image.h"
#include "facet/firmware/update/storage.h"

namespace facet::firmware::update {

enum class SlotState : uint8_t { kEmpty = 0, kInstalled = 1, kGood = 2, kBad = 3 };
std::string_view to_string(SlotState s);
inline char slot_letter(int slot) { return slot == 0 ? 'a' : 'b'; }

using BootId = std::array<uint8_t, 16>;

struct SlotRecord {
  SlotState state = SlotState::kEmpty;
  Version version;
  uint64_t size = 0;  // payload bytes; 0 for a factory slot that is not hashed
  Hash sha256{};
  bool operator==(const SlotRecord&) const = default;
};

struct BootRecord {
  uint32_t sequence = 0;
  uint8_t active = 0;
  uint8_t tries_left = 0;
  BootId boot_id{};
  SlotRecord slots[2];
  bool operator==(const BootRecord&) const = default;
};

inline constexpr size_t kBootRecordSize = 132, kBootCopyStride = 4096;
std::array<uint8_t, kBootRecordSize> encode_boot_record(const BootRecord& r);
// nullopt when the bytes are not a valid record (magic, format, size, CRC).
std::optional<BootRecord> decode_boot_record(std::span<const uint8_t> bytes);

class BootStateStore {
 public:
  explicit BootStateStore(BlockIo& io) : io_(io) {}  // borrows io
  // The newest valid copy; nullopt when neither is valid (a new device). I/O errors name the area.
  Result<std::optional<BootRecord>> load();
  // Writes `r` with sequence = the newest valid one's + 1 into the other copy, then syncs.
  Result<BootRecord> save(BootRecord r);

 private:
  BlockIo& io_;
};

struct Slots {
  BlockIo* slot[2] = {nullptr, nullptr};
  BlockIo* state = nullptr;
};

// The record a device without one starts from: slot A good (the factory system, not hashed),
// slot B empty.
BootRecord factory_record();

// Re-hashes the slot's first `rec.size` bytes against rec.sha256 (size 0: nothing to check).
Result<void> verify_slot(BlockIo& slot, const SlotRecord& rec);

struct BootChoice {
  int slot = -1;            // 0 or 1; −1 = recovery (no slot can boot)
  bool trial = false;       // the slot boots on trial (installed, not yet marked good)
  bool rolled_back = false; // this selection fell back from the active slot
  bool selected_now = false;  // false: this boot had already selected (facetd restarted)
  std::string why;          // for the log: what was decided and why
  BootRecord record;        // as saved
};
Result<BootChoice> select_boot(const Slots& slots, const BootId& boot_id, bool verify = true);

// facetd reports the booted slot healthy: an installed active slot becomes good (no-op otherwise).
// Returns true when it changed the record.
Result<bool> mark_good(const Slots& slots);

// The kernel's boot id (/proc/sys/kernel/random/boot_id), or $FACET_BOOT_ID when set (a test
// standing for a reboot): 32 hex digits with or without dashes.
Result<BootId> current_boot_id();

}  // namespace facet::firmware::update
