// The update engine (firmware/update, DESIGN §7): image format, boot state, the streaming install
// and its refusals (compared byte for byte with the slot), boot selection, health, factory reset,
// and the bounded power-cut harness.
#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <random>

#include "facet/firmware/update/boot_state.h"
#include "facet/firmware/update/device.h"
#include "facet/firmware/update/health.h"
#include "facet/firmware/update/image.h"
#include "facet/firmware/update/installer.h"
#include "facet/firmware/update/powercut.h"
#include "facet/firmware/update/sim_disk.h"

using namespace facet;
using namespace facet::firmware::update;
namespace fs = std::filesystem;

namespace {

std::vector<uint8_t> bytes(size_t n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::vector<uint8_t> b(n);
  for (auto& x : b) x = uint8_t(rng());
  return b;
}

struct Keys {
  PublicKey pub;
  SecretKey sec;
  Keys() {
    auto kp = *make_key_pair();
    pub = kp.first;
    sec = kp.second;
  }
};

std::vector<uint8_t> image(const Keys& k, std::span<const uint8_t> payload, Version v = {2, 0, 0},
                           const std::string& board = "test", uint32_t chunk = 4096) {
  auto r = pack_image(payload, PackOptions{board, v, chunk}, k.sec);
  EXPECT_TRUE(r) << (r ? "" : r.error().message);
  return *r;
}

std::string temp_dir() {
  std::string t = (fs::temp_directory_path() / "facet-update-XXXXXX").string();
  return ::mkdtemp(t.data());
}

std::vector<uint8_t> file_bytes(const std::string& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// A device whose slots and boot state are files, slot a holding v1 (good).
struct FileDevice {
  std::string dir = temp_dir();
  std::unique_ptr<BlockIo> io[3];
  Slots slots;
  Policy policy;
  std::vector<uint8_t> p1 = bytes(20000, 1);
  explicit FileDevice(const Keys& k) {
    const char* names[] = {"/slot-a.img", "/slot-b.img", "/boot-state"};
    for (int i = 0; i < 3; ++i) io[i] = std::move(*open_file_io(dir + names[i], true));
    slots = Slots{{io[0].get(), io[1].get()}, io[2].get()};
    policy = Policy{"test", {k.pub}, false, 3};
    EXPECT_TRUE(io[0]->write(0, p1));
    EXPECT_TRUE(io[1]->write(0, bytes(30000, 9)));  // whatever an older install left
    BootRecord r = factory_record();
    r.slots[0] = {SlotState::kGood, {1, 0, 0}, p1.size(), sha256(p1)};
    EXPECT_TRUE(BootStateStore(*io[2]).save(r));
  }
  ~FileDevice() { fs::remove_all(dir); }
  std::string path(int i) const { return dir + (i == 0 ? "/slot-a.img" : i == 1 ? "/slot-b.img" : "/boot-state"); }
  Result<InstallReport> install(std::span<const uint8_t> img, size_t block = 4096, uint64_t declared = 0) {
    Installer inst(slots, policy);
    if (auto r = inst.begin("test", declared); !r) return unexpected<Error>(r.error());
    for (size_t off = 0; off < img.size(); off += block) {
      if (auto r = inst.write(img.subspan(off, std::min(block, img.size() - off))); !r) return unexpected<Error>(r.error());
    }
    return inst.finish();
  }
  BootRecord record() { return **BootStateStore(*io[2]).load(); }
};

BootId boot(uint8_t n) {
  BootId id{};
  id[0] = n;
  return id;
}

}  // namespace

TEST(UpdateImage, PacksAndVerifies) {
  Keys k;
  auto p = bytes(10000, 3);
  auto img = image(k, p, {1, 2, 3});
  auto m = verify_image(img, std::vector{k.pub});
  ASSERT_TRUE(m) << m.error().message;
  EXPECT_EQ(m->header.board, "test");
  EXPECT_EQ(m->header.version, (Version{1, 2, 3}));
  EXPECT_EQ(m->header.chunk_count, 3u);
  EXPECT_EQ(m->header.payload_size, 10000u);
  EXPECT_EQ(m->header.key_id, key_id_of(k.pub));
  EXPECT_EQ(img.size(), 128u + 3 * 32 + 64 + 10000);
  EXPECT_EQ(std::vector<uint8_t>(img.begin(), img.begin() + 8), std::vector<uint8_t>({'F', 'A', 'C', 'E', 'T', 'I', 'M', 'G'}));
}

TEST(UpdateImage, RefusesEveryBadHeaderFieldByName) {
  Keys k;
  const auto img = image(k, bytes(10000, 3));
  struct Case {
    size_t at;
    uint8_t value;
    const char* names;
  } cases[] = {{0, 'X', "magic"},        {8, 2, "format version"},  {10, 64, "header size"}, {12, 1, "manifest size"},
               {22, 1, "flags"},         {33, 0x30, "chunk size"},     {36, 9, "chunk count"},  {48, 'A', "board"},
               {60, 'x', "board"},       {112, 1, "reserved"},      {25, 0, "chunk count"}};
  for (const auto& c : cases) {
    auto t = img;
    t[c.at] = c.value;
    auto h = parse_header(t);
    ASSERT_FALSE(h) << c.names;
    EXPECT_EQ(h.error().code, ENOEXEC);
    EXPECT_NE(h.error().message.find(c.names), std::string::npos) << h.error().message;
  }
}

TEST(UpdateImage, SignatureCoversTheManifestAndNamesTheKey) {
  Keys k, other;
  const auto img = image(k, bytes(10000, 3));
  auto wrong = verify_image(img, std::vector{other.pub});
  ASSERT_FALSE(wrong);
  EXPECT_EQ(wrong.error().code, EKEYREJECTED);
  EXPECT_NE(wrong.error().message.find(hex(key_id_of(k.pub))), std::string::npos);
  auto t = img;
  t[128 + 5] ^= 1;  // a chunk hash
  EXPECT_EQ(verify_image(t, std::vector{k.pub}).error().code, EKEYREJECTED);
  t = img;
  t[img.size() - 1] ^= 1;  // the payload: the signature holds, its chunk does not
  EXPECT_EQ(verify_image(t, std::vector{k.pub}).error().code, EBADMSG);
  EXPECT_EQ(verify_image({img.data(), img.size() - 1}, std::vector{k.pub}).error().code, ENOEXEC);
}

TEST(UpdateImage, VersionText) {
  EXPECT_EQ(parse_version("1.22.333")->to_string(), "1.22.333");
  for (const char* bad : {"", "1", "1.2", "1.2.3.4", "1.2.x", "-1.2.3", "1.2.70000", " 1.2.3"})
    EXPECT_FALSE(parse_version(bad)) << bad;
}

TEST(BootState, NewestValidCopyWinsAndATornCopyIsIgnored) {
  PowerSwitch power;
  SimDisk disk("state", power);
  BootStateStore store(disk);
  EXPECT_FALSE(*store.load());
  BootRecord r = factory_record();
  auto first = store.save(r);
  ASSERT_TRUE(first);
  EXPECT_EQ(first->sequence, 1u);
  r.tries_left = 2;
  auto second = store.save(r);
  EXPECT_EQ(second->sequence, 2u);
  EXPECT_EQ((*store.load())->tries_left, 2);
  // A cut in the middle of the third save tears the copy it writes: the second record stays.
  r.tries_left = 1;
  power.arm(1, false, 0);
  EXPECT_FALSE(store.save(r));
  power.power_on();
  auto now = store.load();
  ASSERT_TRUE(now && *now);
  EXPECT_EQ((*now)->sequence, 2u);
  EXPECT_EQ((*now)->tries_left, 2);
  auto enc = encode_boot_record(**now);
  EXPECT_EQ(decode_boot_record(enc), **now);
  enc[40] ^= 1;
  EXPECT_FALSE(decode_boot_record(enc));
}

TEST(BootState, SequenceWrapsAsASerialNumber) {
  PowerSwitch power;
  SimDisk disk("state", power);
  BootRecord r = factory_record();
  r.sequence = 0xFFFFFFFF;
  ASSERT_TRUE(disk.write(kBootCopyStride, encode_boot_record(r)));
  r.sequence = 0;
  r.tries_left = 7;
  ASSERT_TRUE(disk.write(0, encode_boot_record(r)));
  EXPECT_EQ((*BootStateStore(disk).load())->tries_left, 7);
}

TEST(Installer, InstallsIntoTheInactiveSlotAndSwitchesOnTrial) {
  Keys k;
  FileDevice d(k);
  const auto p2 = bytes(50000, 2);
  auto rep = d.install(image(k, p2), 1000);  // blocks that do not line up with the chunks
  ASSERT_TRUE(rep) << rep.error().message;
  EXPECT_EQ(rep->slot, 1);
  auto b = file_bytes(d.path(1));
  EXPECT_EQ(std::vector<uint8_t>(b.begin(), b.begin() + long(p2.size())), p2);
  BootRecord r = d.record();
  EXPECT_EQ(r.active, 1);
  EXPECT_EQ(r.tries_left, 3);
  EXPECT_EQ(r.slots[1].state, SlotState::kInstalled);
  EXPECT_EQ(r.slots[1].sha256, sha256(p2));
  EXPECT_EQ(r.slots[0].state, SlotState::kGood);
  // While slot b is on trial, a further install is refused: slot a is the only good one.
  auto again = d.install(image(k, p2, {3, 0, 0}));
  ASSERT_FALSE(again);
  EXPECT_EQ(again.error().code, EBUSY);
}

TEST(Installer, RefusesBadImagesBeforeWritingAByte) {
  Keys k, other;
  FileDevice d(k);
  const auto p2 = bytes(50000, 2);
  const auto good = image(k, p2);
  const size_t signed_end = parse_header(good)->manifest_size + kSignatureSize;
  struct Case {
    std::string what;
    std::vector<uint8_t> img;
    int code;
    uint64_t declared = 0;
  };
  std::vector<Case> cases;
  auto flipped = [&](size_t at) {
    auto t = good;
    t[at] ^= 0x10;
    return t;
  };
  cases.push_back({"signature byte flipped", flipped(signed_end - 3), EKEYREJECTED});
  cases.push_back({"chunk table byte flipped", flipped(140), EKEYREJECTED});
  cases.push_back({"version byte flipped", flipped(16), EKEYREJECTED});
  cases.push_back({"truncated in the manifest", std::vector<uint8_t>(good.begin(), good.begin() + 200), ENODATA});
  cases.push_back({"truncated, size announced", std::vector<uint8_t>(good.begin(), good.end() - 10), ENODATA, good.size() - 10});
  cases.push_back({"wrong key", image(other, p2), EKEYREJECTED});
  cases.push_back({"wrong board", image(k, p2, {2, 0, 0}, "other"), EMEDIUMTYPE});
  cases.push_back({"downgrade", image(k, p2, {0, 9, 0}), EPERM});
  cases.push_back({"not an image", bytes(5000, 5), ENOEXEC});
  for (const auto& c : cases) {
    const auto slot_before = file_bytes(d.path(1));
    const auto state_before = file_bytes(d.path(2));
    auto r = d.install(c.img, 4096, c.declared);
    ASSERT_FALSE(r) << c.what;
    EXPECT_EQ(r.error().code, c.code) << c.what << ": " << r.error().to_string();
    EXPECT_EQ(file_bytes(d.path(1)), slot_before) << c.what;
    EXPECT_EQ(file_bytes(d.path(2)), state_before) << c.what;
  }
}

TEST(Installer, ATamperedChunkIsNeverWritten) {
  Keys k;
  FileDevice d(k);
  const auto p2 = bytes(50000, 2);
  auto t = image(k, p2);
  const size_t payload_at = parse_header(t)->manifest_size + kSignatureSize;
  t[payload_at + 3 * 4096 + 17] ^= 0x01;  // chunk 3
  const auto before = file_bytes(d.path(1));
  auto r = d.install(t);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, EBADMSG);
  EXPECT_NE(r.error().message.find("chunk 3"), std::string::npos);
  const auto after = file_bytes(d.path(1));
  EXPECT_TRUE(std::equal(before.begin() + 3 * 4096, before.begin() + 4 * 4096, after.begin() + 3 * 4096));
  EXPECT_EQ(d.record().active, 0);
  EXPECT_EQ(d.record().slots[1].state, SlotState::kEmpty);
}

TEST(Installer, BytesPastTheImageAndFinishingEarlyAreErrors) {
  Keys k;
  FileDevice d(k);
  auto img = image(k, bytes(9000, 2));
  img.push_back(0);
  EXPECT_EQ(d.install(img).error().code, E2BIG);
  img.pop_back();
  img.resize(img.size() - 100);
  EXPECT_EQ(d.install(img).error().code, ENODATA);
  EXPECT_EQ(d.record().active, 0);
}

TEST(BootSelection, TrialCountsDownThenRollsBack) {
  Keys k;
  FileDevice d(k);
  ASSERT_TRUE(d.install(image(k, bytes(20000, 2))));
  for (int i = 0; i < 3; ++i) {
    auto c = select_boot(d.slots, boot(uint8_t(10 + i)));
    ASSERT_TRUE(c);
    EXPECT_EQ(c->slot, 1);
    EXPECT_TRUE(c->trial);
    EXPECT_EQ(c->record.tries_left, 2 - i);
  }
  auto c = select_boot(d.slots, boot(20));
  ASSERT_TRUE(c);
  EXPECT_EQ(c->slot, 0);
  EXPECT_TRUE(c->rolled_back);
  EXPECT_EQ(c->record.slots[1].state, SlotState::kBad);
}

TEST(BootSelection, SameBootCountsOnceAndAGoodSlotHasNoCounter) {
  Keys k;
  FileDevice d(k);
  ASSERT_TRUE(d.install(image(k, bytes(20000, 2))));
  auto c1 = select_boot(d.slots, boot(1));
  auto c2 = select_boot(d.slots, boot(1));  // facetd restarted in the same boot
  EXPECT_EQ(c1->record.tries_left, 2);
  EXPECT_FALSE(c2->selected_now);
  EXPECT_EQ(d.record().tries_left, 2);
  ASSERT_TRUE(*mark_good(d.slots));
  EXPECT_FALSE(*mark_good(d.slots));  // already good
  for (uint8_t i = 2; i < 12; ++i) EXPECT_EQ(select_boot(d.slots, boot(i))->slot, 1);
  EXPECT_EQ(d.record().slots[1].state, SlotState::kGood);
}

TEST(BootSelection, ACorruptSlotFallsBackAndBothCorruptIsRecovery) {
  Keys k;
  FileDevice d(k);
  ASSERT_TRUE(d.install(image(k, bytes(20000, 2))));
  ASSERT_TRUE(*mark_good(d.slots));
  ASSERT_TRUE(d.io[1]->write(100, std::vector<uint8_t>{1, 2, 3}));
  auto c = select_boot(d.slots, boot(2));
  EXPECT_EQ(c->slot, 0);
  EXPECT_TRUE(c->rolled_back);
  ASSERT_TRUE(d.io[0]->write(100, std::vector<uint8_t>{1, 2, 3}));
  auto r = select_boot(d.slots, boot(3));
  ASSERT_TRUE(r);
  EXPECT_EQ(r->slot, -1);
  EXPECT_NE(r->why.find("recovery"), std::string::npos);
  // Recovery: an install over USB is still possible, into the slot that is not active.
  auto rep = d.install(image(k, bytes(20000, 4), {3, 0, 0}));
  ASSERT_TRUE(rep) << rep.error().message;
  EXPECT_GE(select_boot(d.slots, boot(4))->slot, 0);
}

TEST(Health, MarksGoodOnlyAfterAContinuousHealthyPeriod) {
  HealthMonitor h(10'000'000'000);  // 10 s on the test's own clock
  HealthSample ok{true, true, true}, no_camera{false, true, true};
  EXPECT_FALSE(h.observe(0, ok));
  EXPECT_FALSE(h.observe(9'000'000'000, ok));
  EXPECT_FALSE(h.observe(9'500'000'000, no_camera));
  EXPECT_EQ(h.missing(), "camera");
  EXPECT_FALSE(h.observe(10'000'000'000, ok));
  EXPECT_FALSE(h.observe(19'900'000'000, ok));
  EXPECT_TRUE(h.observe(20'000'000'000, ok));
  EXPECT_FALSE(h.observe(30'000'000'000, ok));  // once
  EXPECT_TRUE(h.reported());
}

TEST(FactoryReset, RemovesTheUserConfigAndItsCopiesOnly) {
  const std::string dir = temp_dir();
  for (const char* n : {"config.json", "config.json.bak", "config.json.v1", "config.json.tmp", "other.json", "config.json.vx"})
    std::ofstream(dir + "/" + n) << "{}";
  auto r = factory_reset(dir + "/config.json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->size(), 4u);
  EXPECT_TRUE(fs::exists(dir + "/other.json"));
  EXPECT_TRUE(fs::exists(dir + "/config.json.vx"));
  EXPECT_FALSE(fs::exists(dir + "/config.json"));
  fs::remove_all(dir);
}

TEST(PowerCut, EveryBoundaryAndSeededRandomCutsBootAVerifiedSlot) {
  PowercutOptions o;
  o.random = 300;
  o.seed = 29;
  PowercutReport r = run_powercut(o);
  for (const auto& f : r.failures) ADD_FAILURE() << f;
  EXPECT_GT(r.boundaries, 30u);
  EXPECT_GT(r.random_cuts, 250u);
  EXPECT_EQ(r.unbootable, 0u);
  EXPECT_EQ(r.healthy_rolled_back, 0u);
  EXPECT_EQ(r.state_lies, 0u);
  EXPECT_EQ(r.wrong_final, 0u);
  EXPECT_GT(r.bad_images, 500u);
  EXPECT_EQ(r.rejected_before_write, r.bad_images);
  EXPECT_EQ(r.tampered_chunk_unwritten, r.tampered_payloads);
  EXPECT_EQ(r.config_lost, 0u);
  EXPECT_TRUE(r.ok());
}

TEST(PowerCut, TheHarnessSeesADiskThatLosesUnsyncedWrites) {
  // The model itself: a write not synced before the cut may be lost; a synced one never is.
  PowerSwitch power;
  SimDisk d("d", power);
  ASSERT_TRUE(d.write(0, std::vector<uint8_t>(512, 1)));
  ASSERT_TRUE(d.sync());
  ASSERT_TRUE(d.write(0, std::vector<uint8_t>(512, 2)));
  power.arm(1, false, 0);
  EXPECT_FALSE(d.write(512, std::vector<uint8_t>(1024, 3)));  // torn at 512 bytes
  power.power_on();
  std::vector<uint8_t> got(1536);
  ASSERT_TRUE(d.read(0, got));
  EXPECT_EQ(got[0], 1);     // the unsynced overwrite was lost (deterministic mode)
  EXPECT_EQ(got[512], 3);   // the torn write's first sector landed
  EXPECT_EQ(got[1024], 0);  // its rest did not
}

TEST(Installer, ASecondInstallBeforeTheRebootReplacesThePendingOne) {
  Keys k;
  FileDevice d(k);
  const auto a_before = file_bytes(d.path(0));
  ASSERT_TRUE(select_boot(d.slots, boot(1)));  // this boot runs slot a
  Installer inst(d.slots, d.policy);
  inst.set_booted(0);
  auto stream_in = [&](const std::vector<uint8_t>& img) -> Result<InstallReport> {
    if (auto r = inst.begin("t"); !r) return unexpected<Error>(r.error());
    if (auto r = inst.write(img); !r) return unexpected<Error>(r.error());
    return inst.finish();
  };
  ASSERT_TRUE(stream_in(image(k, bytes(20000, 2))));
  EXPECT_EQ(d.record().active, 1);
  auto again = stream_in(image(k, bytes(30000, 3), {2, 1, 0}));
  ASSERT_TRUE(again) << again.error().message;
  EXPECT_EQ(again->slot, 1);  // not the running slot a
  EXPECT_EQ(file_bytes(d.path(0)), a_before);
  EXPECT_EQ(d.record().slots[1].version, (Version{2, 1, 0}));
  // A refused third one (after its manifest passed) leaves slot a active: b no longer claims anything.
  auto t = image(k, bytes(30000, 4), {2, 2, 0});
  t[t.size() - 1] ^= 1;
  EXPECT_FALSE(stream_in(t));
  EXPECT_EQ(d.record().active, 0);
  EXPECT_EQ(d.record().slots[1].state, SlotState::kEmpty);
  EXPECT_EQ(select_boot(d.slots, boot(2))->slot, 0);
}

TEST(Installer, ASlotThatReadsBackDifferentlyIsNotSwitchedTo) {
  // A disk that silently flips one bit of what lands at byte 5000 of slot b.
  struct FlakyDisk final : BlockIo {
    BlockIo& inner;
    explicit FlakyDisk(BlockIo& i) : inner(i) {}
    const std::string& name() const override { return inner.name(); }
    Result<void> read(uint64_t o, std::span<uint8_t> out) override { return inner.read(o, out); }
    Result<void> write(uint64_t o, std::span<const uint8_t> b) override {
      std::vector<uint8_t> c(b.begin(), b.end());
      if (o <= 5000 && 5000 < o + c.size()) c[5000 - o] ^= 0x04;
      return inner.write(o, c);
    }
    Result<void> sync() override { return inner.sync(); }
    uint64_t capacity() override { return inner.capacity(); }
  };
  Keys k;
  FileDevice d(k);
  FlakyDisk flaky(*d.io[1]);
  Installer inst(Slots{{d.io[0].get(), &flaky}, d.io[2].get()}, d.policy);
  ASSERT_TRUE(inst.begin("t"));
  ASSERT_TRUE(inst.write(image(k, bytes(20000, 2))));
  auto r = inst.finish();
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, EILSEQ);
  EXPECT_NE(r.error().message.find("chunk 1"), std::string::npos) << r.error().message;
  EXPECT_EQ(d.record().active, 0);
  EXPECT_EQ(d.record().slots[1].state, SlotState::kEmpty);
}
