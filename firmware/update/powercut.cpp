#include "facet/firmware/update/powercut.h"

#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <random>

#include "facet/firmware/config_store.h"
#include "facet/firmware/update/boot_state.h"
#include "facet/firmware/update/installer.h"
#include "facet/firmware/update/sim_disk.h"

namespace facet::firmware::update {
namespace {

constexpr size_t kBlock = 4096;  // what one DFU DNLOAD carries (dfu-util -t 4096)

struct Images {
  PublicKey pub{};
  std::vector<uint8_t> p1, p2, v1, v2, v3;  // payloads 1, 2; images v1, v2, and v3 (payload 2) for the corpus
  std::vector<uint8_t> other_key, other_board;
  Hash sha1{}, sha2{};
};

std::vector<uint8_t> random_bytes(std::mt19937_64& rng, size_t n) {
  std::vector<uint8_t> b(n);
  for (auto& x : b) x = uint8_t(rng());
  return b;
}

Images make_images(const PowercutOptions& o, std::mt19937_64& rng) {
  Images im;
  auto kp = make_key_pair();
  auto other = make_key_pair();
  im.pub = kp->first;
  im.p1 = random_bytes(rng, o.payload_bytes);
  im.p2 = random_bytes(rng, o.payload_bytes + 1234);  // a short last chunk
  im.sha1 = sha256(im.p1);
  im.sha2 = sha256(im.p2);
  auto pack = [&](const std::vector<uint8_t>& p, const char* board, Version v, const SecretKey& k) {
    return *pack_image(p, PackOptions{board, v, o.chunk_size}, k);
  };
  im.v1 = pack(im.p1, "sim", {1, 0, 0}, kp->second);
  im.v2 = pack(im.p2, "sim", {2, 0, 0}, kp->second);
  im.v3 = pack(im.p2, "sim", {3, 0, 0}, kp->second);
  im.other_key = pack(im.p2, "sim", {3, 0, 0}, other->second);
  im.other_board = pack(im.p2, "other", {3, 0, 0}, kp->second);
  return im;
}

BootId id_of(uint64_t n) {
  BootId id{};
  std::memcpy(id.data(), &n, sizeof n);
  id[15] = 0xB0;
  return id;
}

struct Sim {
  PowerSwitch power;
  SimDisk a{"slot-a", power}, b{"slot-b", power}, st{"boot-state", power};
  Slots slots{{&a, &b}, &st};
  Policy policy;
  uint64_t boot_no = 0;

  Sim(const Images& im, int provisioned) {  // slot a good with image 1 or 2
    policy.board = "sim";
    policy.trusted_keys = {im.pub};
    policy.trial_boots = 3;
    const auto& p = provisioned == 1 ? im.p1 : im.p2;
    (void)a.write(0, p);
    (void)a.sync();
    BootRecord r = factory_record();
    r.slots[0] = {SlotState::kGood, provisioned == 1 ? Version{1, 0, 0} : Version{2, 0, 0}, p.size(),
                  provisioned == 1 ? im.sha1 : im.sha2};
    (void)BootStateStore(st).save(r);
  }
  Result<BootChoice> boot() { return select_boot(slots, id_of(++boot_no)); }
};

Result<void> stream(Installer& inst, std::span<const uint8_t> img, uint64_t declared = 0) {
  if (auto r = inst.begin("sim", declared); !r) return r;
  for (size_t off = 0; off < img.size(); off += kBlock) {
    if (auto r = inst.write(img.subspan(off, std::min(kBlock, img.size() - off))); !r) return r;
  }
  auto f = inst.finish();
  if (!f) return unexpected<Error>(f.error());
  return {};
}

// One life (see the header). Returns false when the power was cut; other errors are recorded.
bool life(Sim& s, const Images& im, bool healthy, PowercutReport& rep) {
  auto failed = [&](const Error& e) {
    if (s.power.off()) return false;
    if (rep.failures.size() < 8) rep.failures.push_back("life: " + e.to_string());
    return false;
  };
  auto c = s.boot();
  if (!c) return failed(c.error());
  if (healthy && c->trial) {  // facetd marks every healthy trial boot good
    if (auto m = mark_good(s.slots); !m) return failed(m.error());
  }
  const SlotRecord& running = c->record.slots[c->record.active];
  if (running.sha256 != im.sha2) {
    Installer inst(s.slots, s.policy);
    auto r = stream(inst, im.v2);
    if (!r && r.error().code != EBUSY) return failed(r.error());
  }
  for (int i = 0; i <= s.policy.trial_boots; ++i) {
    auto b = s.boot();
    if (!b) return failed(b.error());
    if (healthy && b->trial) {
      if (auto m = mark_good(s.slots); !m) return failed(m.error());
    }
  }
  return true;
}

// After a cut: reboot and check what the device boots.
void check_reboot(Sim& s, const Images& im, PowercutReport& rep, const std::string& where) {
  s.power.power_on();
  auto before = BootStateStore(s.st).load();
  auto c = s.boot();
  ++rep.reboots;
  auto note = [&](const std::string& m) {
    if (rep.failures.size() < 8) rep.failures.push_back(where + ": " + m);
  };
  if (!c) {
    ++rep.unbootable;
    return note("boot selection failed: " + c.error().to_string());
  }
  if (c->slot < 0) {
    ++rep.unbootable;
    return note("no slot can boot (" + c->why + ")");
  }
  const SlotRecord& rec = c->record.slots[c->slot];
  const bool signed_bytes = (rec.sha256 == im.sha1 && rec.size == im.p1.size()) || (rec.sha256 == im.sha2 && rec.size == im.p2.size());
  if (!signed_bytes || !verify_slot(*s.slots.slot[c->slot], rec)) {
    ++rep.unbootable;
    return note(std::string("slot ") + slot_letter(c->slot) + " boots but does not hold a signed image");
  }
  if (before && *before) {
    const BootRecord& r = **before;
    // The record must never claim bytes the disk does not hold (an install that switched before
    // its slot was durable).
    for (int i = 0; i < 2; ++i) {
      const SlotRecord& sr = r.slots[i];
      if ((sr.state == SlotState::kGood || sr.state == SlotState::kInstalled) && !verify_slot(*s.slots.slot[i], sr)) {
        ++rep.state_lies;
        note(std::string("the boot state calls slot ") + slot_letter(i) + " " + std::string(to_string(sr.state)) +
             " but its bytes do not match");
      }
    }
    if (r.slots[r.active].state == SlotState::kGood && verify_slot(*s.slots.slot[r.active], r.slots[r.active]) &&
        c->slot != r.active) {
      ++rep.healthy_rolled_back;
      note(std::string("good slot ") + slot_letter(r.active) + " was left for slot " + slot_letter(c->slot));
    }
  }
}

void check_final(Sim& s, const Images& im, bool healthy, PowercutReport& rep, const std::string& where) {
  auto r = BootStateStore(s.st).load();
  const Hash& want = healthy ? im.sha2 : im.sha1;
  if (!r || !*r || (*r)->slots[(*r)->active].sha256 != want || (*r)->slots[(*r)->active].state != SlotState::kGood) {
    ++rep.wrong_final;
    if (rep.failures.size() < 8)
      rep.failures.push_back(where + ": the life did not end on " + (healthy ? "v2" : "v1") + ", good");
  }
}

void finish_life(Sim& s, const Images& im, bool healthy, PowercutReport& rep, const std::string& where) {
  s.power.power_on();
  if (!life(s, im, healthy, rep)) {
    if (rep.failures.size() < 8) rep.failures.push_back(where + ": the uncut life after the cut failed");
    return;
  }
  check_final(s, im, healthy, rep, where);
}

void boundary_cuts(const Images& im, PowercutReport& rep) {
  for (bool healthy : {true, false}) {
    uint64_t ops = 0;
    {
      Sim s(im, 1);
      s.power.arm(0, false, 0);
      life(s, im, healthy, rep);
      ops = s.power.operations();
      check_final(s, im, healthy, rep, "uncut life");
      if (healthy) rep.ops_per_life = ops;
    }
    for (uint64_t k = 1; k <= ops; ++k) {
      Sim s(im, 1);
      s.power.arm(k, false, k);
      const bool completed = life(s, im, healthy, rep);
      ++rep.boundaries;
      const std::string where = std::string(healthy ? "healthy" : "unhealthy") + " life, cut at operation " + std::to_string(k);
      if (completed) {
        if (rep.failures.size() < 8) rep.failures.push_back(where + ": the cut did not happen");
        continue;
      }
      check_reboot(s, im, rep, where);
      finish_life(s, im, healthy, rep, where);
    }
  }
}

void random_cuts(const Images& im, const PowercutOptions& o, PowercutReport& rep) {
  std::mt19937_64 rng(o.seed);
  const uint64_t span = std::max<uint64_t>(rep.ops_per_life, 8) + 8;
  for (uint64_t t = 0; t < o.random; ++t) {
    const bool healthy = rng() % 2 == 0;
    Sim s(im, 1);
    const int cuts = 1 + int(rng() % 4);
    const std::string where = "random trial " + std::to_string(t) + " (seed " + std::to_string(o.seed) + ")";
    for (int c = 0; c < cuts; ++c) {
      s.power.arm(1 + rng() % span, true, rng());
      if (life(s, im, healthy, rep)) break;  // the cut fell after the end of this life
      ++rep.random_cuts;
      check_reboot(s, im, rep, where + " cut " + std::to_string(c + 1));
    }
    ++rep.random_trials;
    finish_life(s, im, healthy, rep, where);
  }
}

void bad_images(const Images& im, std::mt19937_64& rng, PowercutReport& rep) {
  auto attempt = [&](std::span<const uint8_t> img, uint64_t declared, const std::string& what) {
    Sim s(im, 2);
    const auto slot_before = s.b.durable();
    const auto state_before = s.st.durable();
    const uint64_t wb = s.b.writes(), ws = s.st.writes();
    Installer inst(s.slots, s.policy);
    auto r = stream(inst, img, declared);
    ++rep.bad_images;
    if (r) {
      if (rep.failures.size() < 8) rep.failures.push_back("bad image accepted: " + what);
      return;
    }
    if (s.b.writes() == wb && s.st.writes() == ws && s.b.durable() == slot_before && s.st.durable() == state_before) {
      ++rep.rejected_before_write;
    } else if (rep.failures.size() < 8) {
      rep.failures.push_back("bad image wrote before it was refused: " + what + " (" + r.error().to_string() + ")");
    }
  };
  const auto h = *parse_header(im.v3);
  const size_t signed_end = h.manifest_size + kSignatureSize;
  for (size_t i = 0; i < signed_end; ++i) {
    auto t = im.v3;
    t[i] ^= uint8_t(1u << (rng() % 8));
    attempt(t, 0, "byte " + std::to_string(i) + " flipped");
  }
  for (size_t n = 0; n < signed_end; ++n) attempt({im.v3.data(), n}, 0, "truncated to " + std::to_string(n) + " bytes");
  for (int i = 0; i < 16; ++i) {
    const size_t n = signed_end + 1 + rng() % (im.v3.size() - signed_end - 1);
    attempt({im.v3.data(), n}, im.v3.size() - 1 - rng() % 1000, "truncated to " + std::to_string(n) + " bytes, size announced");
  }
  attempt(im.other_key, 0, "signed with another key");
  attempt(im.other_board, 0, "for another board");
  attempt(im.v1, 0, "a downgrade (v1 over v2)");
  std::vector<uint8_t> junk(im.v3.size());
  for (auto& x : junk) x = uint8_t(rng());
  attempt(junk, 0, "random bytes");
  // Payload tampering: the chunk carrying the flipped byte is never written.
  for (uint32_t k = 0; k < h.chunk_count; ++k) {
    Sim s(im, 2);
    auto t = im.v3;
    const uint64_t at = signed_end + uint64_t(k) * h.chunk_size + rng() % h.chunk_bytes(k);
    t[at] ^= 0x40;
    const auto before = s.b.durable();
    Installer inst(s.slots, s.policy);
    auto r = stream(inst, t);
    ++rep.tampered_payloads;
    std::vector<uint8_t> chunk(h.chunk_bytes(k));
    (void)s.b.read(uint64_t(k) * h.chunk_size, chunk);
    std::vector<uint8_t> old(chunk.size(), 0);
    for (size_t i = 0; i < old.size() && uint64_t(k) * h.chunk_size + i < before.size(); ++i) old[i] = before[k * h.chunk_size + i];
    auto rec = BootStateStore(s.st).load();
    const bool named = rec && *rec && ((*rec)->active == 1 || (*rec)->slots[1].state != SlotState::kEmpty);
    if (!r && r.error().code == EBADMSG && chunk == old && !named) {
      ++rep.tampered_chunk_unwritten;
    } else if (rep.failures.size() < 8) {
      rep.failures.push_back("tampered chunk " + std::to_string(k) + ": " + (r ? "accepted" : r.error().to_string()));
    }
  }
}

void config_cuts(const PowercutOptions& o, PowercutReport& rep) {
  const SinkValidator any = [](const std::string&, const nlohmann::json&) -> Result<void> { return {}; };
  std::string tmpl = o.temp_dir + "/facet-powercut-XXXXXX";
  std::vector<char> buf(tmpl.begin(), tmpl.end());
  buf.push_back(0);
  if (!::mkdtemp(buf.data())) {
    rep.failures.push_back("config cuts: cannot make a folder in " + o.temp_dir);
    return;
  }
  const std::string dir = buf.data();
  auto doc = [](bool flag) { return nlohmann::json{{"schema_version", 1}, {"tracker", {{"fixed_point", flag}}}}; };
  for (auto step : {SaveFaults::Step::kWriteTemp, SaveFaults::Step::kSyncTemp, SaveFaults::Step::kBackup,
                    SaveFaults::Step::kRename, SaveFaults::Step::kSyncDir}) {
    for (int round = 0; round < 2; ++round) {  // a file with and without a backup before
      const std::string path = dir + "/config-" + std::string(to_string(step)) + "-" + std::to_string(round) + ".json";
      (void)save_config(path, doc(true), any);
      if (round == 1) (void)save_config(path, doc(true), any);
      SaveFaults f;
      f.crash_before = [&](SaveFaults::Step s) { return s == step; };
      (void)save_config(path, doc(false), any, &f);
      ++rep.config_cuts;
      auto l = load_config(path, any);
      if (!l) {
        ++rep.config_lost;
        if (rep.failures.size() < 8) rep.failures.push_back("config cut at " + std::string(to_string(step)) + ": " + l.error().to_string());
      }
    }
  }
  std::error_code ec;
  std::filesystem::remove_all(dir, ec);
}

}  // namespace

PowercutReport run_powercut(const PowercutOptions& o) {
  PowercutReport rep;
  std::mt19937_64 rng(o.seed ^ 0x5eedf00dULL);
  const Images im = make_images(o, rng);
  if (o.boundaries) {
    boundary_cuts(im, rep);
  } else {
    Sim s(im, 1);
    life(s, im, true, rep);
    rep.ops_per_life = s.power.operations();
  }
  random_cuts(im, o, rep);
  bad_images(im, rng, rep);
  config_cuts(o, rep);
  return rep;
}

}  // namespace facet::firmware::update
