#include "facet/firmware/update/boot_state.h"

#include <cstdlib>
#include <cstring>

#include "le.h"
#include <fstream>

#include "facet/hal/crc32.h"

namespace facet::firmware::update {
namespace {

using namespace le;

constexpr char kMagic[4] = {'F', 'B', 'S', 'T'};


// Serial-number order (RFC 1982): a is newer than b.
bool newer(uint32_t a, uint32_t b) { return int32_t(a - b) > 0; }

}  // namespace

std::string_view to_string(SlotState s) {
  switch (s) {
    case SlotState::kEmpty: return "empty";
    case SlotState::kInstalled: return "installed";
    case SlotState::kGood: return "good";
    case SlotState::kBad: return "bad";
  }
  return "?";
}

std::array<uint8_t, kBootRecordSize> encode_boot_record(const BootRecord& r) {
  std::array<uint8_t, kBootRecordSize> b{};
  std::memcpy(&b[0], kMagic, 4);
  put16(&b[4], 1);
  put16(&b[6], uint16_t(kBootRecordSize));
  put32(&b[8], r.sequence);
  b[12] = r.active;
  b[13] = r.tries_left;
  std::memcpy(&b[16], r.boot_id.data(), 16);
  for (int s = 0; s < 2; ++s) {
    uint8_t* p = &b[32 + 48 * s];
    const SlotRecord& sr = r.slots[s];
    p[0] = uint8_t(sr.state);
    put16(p + 2, sr.version.major);
    put16(p + 4, sr.version.minor);
    put16(p + 6, sr.version.patch);
    put32(p + 8, uint32_t(sr.size));
    put32(p + 12, uint32_t(sr.size >> 32));
    std::memcpy(p + 16, sr.sha256.data(), 32);
  }
  put32(&b[128], hal::crc32({b.data(), 128}));
  return b;
}

std::optional<BootRecord> decode_boot_record(std::span<const uint8_t> b) {
  if (b.size() < kBootRecordSize || std::memcmp(b.data(), kMagic, 4) != 0 || get16(&b[4]) != 1 ||
      get16(&b[6]) != kBootRecordSize || get32(&b[128]) != hal::crc32({b.data(), 128}))
    return std::nullopt;
  BootRecord r;
  r.sequence = get32(&b[8]);
  r.active = b[12];
  r.tries_left = b[13];
  if (r.active > 1) return std::nullopt;
  std::memcpy(r.boot_id.data(), &b[16], 16);
  for (int s = 0; s < 2; ++s) {
    const uint8_t* p = &b[32 + 48 * s];
    if (p[0] > uint8_t(SlotState::kBad)) return std::nullopt;
    SlotRecord& sr = r.slots[s];
    sr.state = SlotState(p[0]);
    sr.version = {get16(p + 2), get16(p + 4), get16(p + 6)};
    sr.size = uint64_t(get32(p + 8)) | uint64_t(get32(p + 12)) << 32;
    std::memcpy(sr.sha256.data(), p + 16, 32);
  }
  return r;
}

Result<std::optional<BootRecord>> BootStateStore::load() {
  std::optional<BootRecord> best;
  for (int c = 0; c < 2; ++c) {
    std::array<uint8_t, kBootRecordSize> b{};
    if (auto r = io_.read(uint64_t(c) * kBootCopyStride, b); !r)
      return fail(r.error().code, "boot state: " + r.error().message);
    auto rec = decode_boot_record(b);
    if (rec && (!best || newer(rec->sequence, best->sequence))) best = rec;
  }
  return best;
}

Result<BootRecord> BootStateStore::save(BootRecord r) {
  auto cur = load();
  if (!cur) return unexpected<Error>(cur.error());
  r.sequence = *cur ? (*cur)->sequence + 1 : 1;
  const auto bytes = encode_boot_record(r);
  // The copy that does not hold the newest record (copy = sequence parity).
  const uint64_t at = uint64_t(r.sequence & 1) * kBootCopyStride;
  if (auto w = io_.write(at, bytes); !w) return fail(w.error().code, "boot state: " + w.error().message);
  if (auto s = io_.sync(); !s) return fail(s.error().code, "boot state: " + s.error().message);
  return r;
}

BootRecord factory_record() {
  BootRecord r;
  r.active = 0;
  r.slots[0].state = SlotState::kGood;
  return r;
}

Result<void> verify_slot(BlockIo& slot, const SlotRecord& rec) {
  if (rec.size == 0) return {};
  Sha256 h;
  std::vector<uint8_t> buf(1 << 20);
  for (uint64_t off = 0; off < rec.size;) {
    const size_t n = size_t(std::min<uint64_t>(buf.size(), rec.size - off));
    if (auto r = slot.read(off, {buf.data(), n}); !r) return r;
    h.update({buf.data(), n});
    off += n;
  }
  if (h.final() != rec.sha256)
    return fail(EILSEQ, "slot '" + slot.name() + "': its " + std::to_string(rec.size) +
                            " bytes no longer match the SHA-256 recorded at install");
  return {};
}

Result<BootChoice> select_boot(const Slots& slots, const BootId& boot_id, bool verify) {
  BootStateStore store(*slots.state);
  auto loaded = store.load();
  if (!loaded) return unexpected<Error>(loaded.error());
  BootChoice c;
  BootRecord r = *loaded ? **loaded : factory_record();
  if (*loaded && r.boot_id == boot_id) {
    // This boot already chose (facetd restarted): the same answer, nothing written.
    c.slot = r.active;
    c.trial = r.slots[r.active].state == SlotState::kInstalled;
    if (r.slots[r.active].state == SlotState::kBad || r.slots[r.active].state == SlotState::kEmpty) c.slot = -1;
    c.why = "already selected in this boot";
    c.record = r;
    return c;
  }
  if (!*loaded) c.why = "no valid boot state: factory record (slot a good); ";
  r.boot_id = boot_id;
  int a = r.active;
  if (r.slots[a].state == SlotState::kInstalled) {
    if (r.tries_left == 0) {
      r.slots[a].state = SlotState::kBad;
      c.why += std::string("slot ") + slot_letter(a) + " used up its trial boots without being marked good; ";
      c.rolled_back = true;
      a = 1 - a;
    } else {
      --r.tries_left;
      c.why += std::string("slot ") + slot_letter(a) + " on trial, " + std::to_string(r.tries_left) + " boot(s) left after this one; ";
    }
  }
  auto bootable = [&](int s) -> bool {
    const SlotRecord& sr = r.slots[s];
    if (sr.state != SlotState::kGood && !(s == r.active && sr.state == SlotState::kInstalled)) return false;
    if (!verify || !slots.slot[s]) return true;
    auto v = verify_slot(*slots.slot[s], sr);
    if (!v) {
      c.why += v.error().message + "; ";
      r.slots[s].state = SlotState::kBad;
      return false;
    }
    return true;
  };
  int chosen = -1;
  if (bootable(a)) {
    chosen = a;
  } else if (bootable(1 - a)) {
    chosen = 1 - a;
    c.rolled_back = true;
    c.why += std::string("falling back to slot ") + slot_letter(chosen) + "; ";
  }
  if (chosen >= 0) {
    if (chosen != r.active) r.tries_left = 0;
    r.active = uint8_t(chosen);
  }
  auto saved = store.save(r);
  if (!saved) return unexpected<Error>(saved.error());
  c.record = *saved;
  c.slot = chosen;
  c.trial = chosen >= 0 && r.slots[chosen].state == SlotState::kInstalled;
  c.selected_now = true;
  c.why += chosen >= 0 ? std::string("booting slot ") + slot_letter(chosen) + (c.trial ? " (trial)" : "")
                       : std::string("no slot can boot: recovery");
  return c;
}

Result<bool> mark_good(const Slots& slots) {
  BootStateStore store(*slots.state);
  auto loaded = store.load();
  if (!loaded) return unexpected<Error>(loaded.error());
  if (!*loaded) return false;
  BootRecord r = **loaded;
  if (r.slots[r.active].state != SlotState::kInstalled) return false;
  r.slots[r.active].state = SlotState::kGood;
  r.tries_left = 0;
  auto s = store.save(r);
  if (!s) return unexpected<Error>(s.error());
  return true;
}

Result<BootId> current_boot_id() {
  std::string text;
  if (const char* env = std::getenv("FACET_BOOT_ID"); env && *env) {
    text = env;
  } else {
    std::ifstream in("/proc/sys/kernel/random/boot_id");
    if (!in || !std::getline(in, text)) return fail(ENOENT, "cannot read /proc/sys/kernel/random/boot_id");
  }
  BootId id{};
  std::string h;
  for (char c : text) {
    if (c != '-' && c != '\n') h += c;
  }
  auto digit = [](char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
  };
  bool ok = h.size() == 32;
  for (size_t i = 0; ok && i < 16; ++i) {
    int hi = digit(h[2 * i]), lo = digit(h[2 * i + 1]);
    ok = hi >= 0 && lo >= 0;
    id[i] = uint8_t(hi * 16 + lo);
  }
  if (!ok) return fail(EINVAL, "boot id '" + text + "' is not 32 hex digits (FACET_BOOT_ID or /proc/sys/kernel/random/boot_id)");
  return id;
}

}  // namespace facet::firmware::update
