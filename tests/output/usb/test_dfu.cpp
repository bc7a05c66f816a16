// The DFU 1.1 state machine (usb/dfu.h) over a fake install, the DFU interface in the FunctionFS
// descriptors, and the control channel's update requests: well-formed, malformed, truncated and
// out-of-order traffic.
#include <gtest/gtest.h>

#include <cstring>

#include "facet/output/usb/control.h"
#include "facet/output/usb/dfu.h"
#include "facet/output/usb/ffs.h"

using namespace facet;
using namespace facet::output::usb;

namespace {

// Collects the bytes; refuses with `fail_code` once `fail_at` bytes have come (0 = never), and
// finishes with ENODATA unless exactly `expect` bytes came.
class FakeInstall final : public StreamingInstall {
 public:
  Result<void> begin(uint64_t declared) override {
    ++begins;
    this->declared = declared;
    bytes.clear();
    open = true;
    return {};
  }
  Result<void> write(std::span<const uint8_t> b) override {
    if (!open) return fail(EINVAL, "no session");
    bytes.insert(bytes.end(), b.begin(), b.end());
    if (fail_at && bytes.size() >= fail_at) {
      open = false;
      return fail(fail_code, "refused at byte " + std::to_string(fail_at));
    }
    return {};
  }
  Result<std::string> finish() override {
    open = false;
    ++finishes;
    if (bytes.size() != expect) return fail(ENODATA, "ended after " + std::to_string(bytes.size()) + " bytes");
    return std::string("installed ") + std::to_string(bytes.size()) + " bytes";
  }
  void abort() override {
    ++aborts;
    open = false;
  }
  std::vector<uint8_t> bytes;
  uint64_t declared = 0;
  size_t expect = 0, fail_at = 0;
  int fail_code = EKEYREJECTED;
  int begins = 0, finishes = 0, aborts = 0;
  bool open = false;
};

constexpr uint8_t kIn = 0xA1, kOut = 0x21;  // class, interface

SetupPacket setup(uint8_t type, DfuRequest r, uint16_t value, uint16_t length) {
  SetupPacket s;
  s.request_type = type;
  s.request = uint8_t(r);
  s.value = value;
  s.index = 2;
  s.length = length;
  return s;
}

struct Dfu {
  FakeInstall inst;
  std::vector<bool> modes;
  DfuHandler h{inst, {}, [this](bool dfu) { modes.push_back(dfu); }};
  int64_t now = 0;

  std::vector<uint8_t> status() {
    std::vector<uint8_t> r;
    EXPECT_TRUE(h.in_request(setup(kIn, DfuRequest::kGetStatus, 0, 6), r, now));
    EXPECT_EQ(r.size(), 6u);
    return r;
  }
  DfuState state_after_status() { return DfuState(status()[4]); }
  bool dnload(uint16_t block, std::vector<uint8_t> data) {
    auto s = setup(kOut, DfuRequest::kDnload, block, uint16_t(data.size()));
    if (!h.accept_out(s, now)) return false;
    h.out_data(s, data, now);
    return true;
  }
  bool out(DfuRequest r, uint16_t value = 0) { return h.accept_out(setup(kOut, r, value, 0), now); }
};

std::vector<uint8_t> block(size_t n, uint8_t seed) {
  std::vector<uint8_t> b(n);
  for (size_t i = 0; i < n; ++i) b[i] = uint8_t(seed + i * 7);
  return b;
}

}  // namespace

TEST(Dfu, RuntimeModeAnswersStatusAndDetachesOnTheNextReset) {
  Dfu d;
  auto st = d.status();
  EXPECT_EQ(st, (std::vector<uint8_t>{0, 0, 0, 0, uint8_t(DfuState::kAppIdle), 0}));
  EXPECT_FALSE(d.dnload(0, block(16, 1)));  // no download in runtime mode
  EXPECT_EQ(d.state_after_status(), DfuState::kAppIdle);
  EXPECT_TRUE(d.out(DfuRequest::kDetach, 1000));
  EXPECT_EQ(d.state_after_status(), DfuState::kAppDetach);
  EXPECT_TRUE(d.modes.empty());
  d.h.on_disable(d.now);  // the host's bus reset begins ...
  EXPECT_TRUE(d.modes.empty());
  d.h.on_enable(d.now);  // ... and is over: the host configured the device again
  ASSERT_EQ(d.modes, (std::vector<bool>{true}));
  d.h.on_disable(d.now);  // more resets before the owner re-enumerated ask nothing more
  d.h.on_enable(d.now);
  d.h.tick(d.now + 5'000'000'000);
  EXPECT_EQ(d.modes.size(), 1u);
  d.h.set_mode(true);
  EXPECT_EQ(d.state_after_status(), DfuState::kIdle);
}

TEST(Dfu, DetachWithoutAResetSwitchesAfterItsTimeout) {
  Dfu d;
  EXPECT_TRUE(d.out(DfuRequest::kDetach, 200));
  d.h.tick(199'000'000);
  EXPECT_TRUE(d.modes.empty());
  d.h.tick(200'000'000);
  EXPECT_EQ(d.modes, (std::vector<bool>{true}));
}

TEST(Dfu, DownloadManifestAndBackToRuntime) {
  Dfu d;
  d.h.set_mode(true);
  std::vector<uint8_t> all;
  for (uint16_t b = 0; b < 5; ++b) {
    auto data = block(b < 4 ? 4096 : 1000, uint8_t(b));
    all.insert(all.end(), data.begin(), data.end());
    ASSERT_TRUE(d.dnload(b, data));
    EXPECT_EQ(d.state_after_status(), DfuState::kDnloadIdle);
  }
  d.inst.expect = all.size();
  ASSERT_TRUE(d.dnload(5, {}));  // wLength 0: the end
  auto st = d.status();
  EXPECT_EQ(DfuState(st[4]), DfuState::kManifest);
  EXPECT_EQ(st[1] | st[2] << 8, 100);  // poll again in 100 ms
  d.h.wait_manifest();
  st = d.status();
  EXPECT_EQ(DfuState(st[4]), DfuState::kIdle);
  EXPECT_EQ(DfuStatus(st[0]), DfuStatus::kOk);
  EXPECT_EQ(d.inst.bytes, all);
  EXPECT_EQ(d.inst.declared, 0u);  // DFU does not know the size
  auto snap = d.h.snapshot();
  EXPECT_EQ(snap.installs_ok, 1u);
  EXPECT_EQ(snap.bytes, all.size());
  EXPECT_NE(snap.message.find("installed"), std::string::npos);
  d.h.on_disable(d.now);  // dfu-util -R, or the host resetting: runtime again
  d.h.on_enable(d.now);
  EXPECT_EQ(d.modes, (std::vector<bool>{false}));
}

TEST(Dfu, AfterAManifestWithoutResetTheDeviceReturnsToRuntimeOnItsOwn) {
  Dfu d;
  d.h.set_mode(true);
  d.inst.expect = 100;
  ASSERT_TRUE(d.dnload(0, block(100, 1)));
  EXPECT_EQ(d.state_after_status(), DfuState::kDnloadIdle);
  ASSERT_TRUE(d.dnload(1, {}));
  EXPECT_EQ(d.state_after_status(), DfuState::kManifest);
  d.h.wait_manifest();
  d.now = 5'000'000'000;
  EXPECT_EQ(d.state_after_status(), DfuState::kIdle);  // dfu-util's last request
  d.h.tick(d.now + 999'000'000);
  EXPECT_TRUE(d.modes.empty());
  d.h.tick(d.now + 1'000'000'000);
  EXPECT_EQ(d.modes, (std::vector<bool>{false}));
}

TEST(Dfu, AnIdleDfuModeReturnsToRuntimeButNotDuringADownload) {
  Dfu d;
  d.h.set_mode(true);
  d.h.tick(0);
  d.h.tick(9'000'000'000);
  EXPECT_TRUE(d.modes.empty());
  d.h.tick(10'000'000'000);
  EXPECT_EQ(d.modes, (std::vector<bool>{false}));
  Dfu e;
  e.h.set_mode(true);
  ASSERT_TRUE(e.dnload(0, block(100, 1)));  // a session is open: a slow host is waited for
  e.h.tick(60'000'000'000);
  EXPECT_TRUE(e.modes.empty());
}

TEST(Dfu, AResetWithoutTheHostConfiguringAgainSwitchesAfterASecond) {
  Dfu d;
  EXPECT_TRUE(d.out(DfuRequest::kDetach, 1000));
  d.h.on_disable(0);
  d.h.tick(999'000'000);
  EXPECT_TRUE(d.modes.empty());
  d.h.tick(1'000'000'000);
  EXPECT_EQ(d.modes, (std::vector<bool>{true}));
}

TEST(Dfu, AResetWithoutDetachChangesNothing) {
  Dfu d;
  d.h.on_disable(0);
  d.h.on_enable(0);
  d.h.tick(10'000'000'000);
  d.h.set_mode(true);
  d.h.on_disable(0);  // DFU mode, nothing downloaded yet: stays
  d.h.on_enable(0);
  EXPECT_TRUE(d.modes.empty());
  EXPECT_EQ(d.state_after_status(), DfuState::kIdle);
}

TEST(Dfu, TruncatedDownloadEndsInErrNotDone) {
  Dfu d;
  d.h.set_mode(true);
  d.inst.expect = 9000;
  ASSERT_TRUE(d.dnload(0, block(4096, 1)));
  EXPECT_EQ(d.state_after_status(), DfuState::kDnloadIdle);
  ASSERT_TRUE(d.dnload(1, {}));
  EXPECT_EQ(d.state_after_status(), DfuState::kManifest);
  d.h.wait_manifest();
  auto st = d.status();
  EXPECT_EQ(DfuState(st[4]), DfuState::kError);
  EXPECT_EQ(DfuStatus(st[0]), DfuStatus::kErrNotDone);
  EXPECT_EQ(d.h.snapshot().installs_failed, 1u);
  // CLRSTATUS, and a new download starts a new session.
  EXPECT_TRUE(d.out(DfuRequest::kClrStatus));
  EXPECT_EQ(d.state_after_status(), DfuState::kIdle);
  ASSERT_TRUE(d.dnload(0, block(100, 2)));
  EXPECT_EQ(d.inst.begins, 2);
}

TEST(Dfu, ARefusedImageIsReportedWithTheMappedStatus) {
  Dfu d;
  d.h.set_mode(true);
  d.inst.fail_at = 5000;  // the install refuses inside the second block (a bad signature)
  ASSERT_TRUE(d.dnload(0, block(4096, 1)));
  EXPECT_EQ(d.state_after_status(), DfuState::kDnloadIdle);
  ASSERT_TRUE(d.dnload(1, block(4096, 2)));
  auto st = d.status();
  EXPECT_EQ(DfuState(st[4]), DfuState::kError);
  EXPECT_EQ(DfuStatus(st[0]), DfuStatus::kErrTarget);
  EXPECT_NE(d.h.snapshot().message.find("refused"), std::string::npos);
  EXPECT_EQ(d.h.snapshot().last_status, DfuStatus::kErrTarget);
  EXPECT_FALSE(d.dnload(2, block(4096, 3)));  // no DNLOAD in dfuERROR
  EXPECT_EQ(d.inst.bytes.size(), 8192u);
}

TEST(Dfu, OutOfOrderBlocksAreErrAddress) {
  Dfu d;
  d.h.set_mode(true);
  ASSERT_TRUE(d.dnload(7, block(64, 1)));  // the first block's number is the host's choice
  EXPECT_EQ(d.state_after_status(), DfuState::kDnloadIdle);
  EXPECT_FALSE(d.dnload(9, block(64, 2)));  // 8 skipped
  auto st = d.status();
  EXPECT_EQ(DfuState(st[4]), DfuState::kError);
  EXPECT_EQ(DfuStatus(st[0]), DfuStatus::kErrAddress);
  EXPECT_EQ(d.inst.aborts, 1);
  EXPECT_EQ(d.inst.bytes.size(), 64u);
}

TEST(Dfu, MalformedRequestsStallIntoErrStalledPkt) {
  struct Case {
    const char* what;
    std::function<bool(Dfu&)> send;
  } cases[] = {
      {"DNLOAD longer than the transfer size", [](Dfu& d) { return d.dnload(0, block(4097, 1)); }},
      {"DNLOAD of zero bytes in dfuIDLE", [](Dfu& d) { return d.dnload(0, {}); }},
      {"UPLOAD", [](Dfu& d) {
         std::vector<uint8_t> r;
         return d.h.in_request(setup(kIn, DfuRequest::kUpload, 0, 64), r, 0);
       }},
      {"GETSTATUS with wLength 5", [](Dfu& d) {
         std::vector<uint8_t> r;
         return d.h.in_request(setup(kIn, DfuRequest::kGetStatus, 0, 5), r, 0);
       }},
      {"a standard request", [](Dfu& d) {
         std::vector<uint8_t> r;
         return d.h.in_request(setup(0x81, DfuRequest(6), 0x2100, 9), r, 0);
       }},
      {"an unknown class request", [](Dfu& d) { return d.h.accept_out(setup(kOut, DfuRequest(0x42), 0, 0), 0); }},
      {"CLRSTATUS outside dfuERROR", [](Dfu& d) { return d.out(DfuRequest::kClrStatus); }},
      {"ABORT with data", [](Dfu& d) { return d.h.accept_out(setup(kOut, DfuRequest::kAbort, 0, 4), 0); }},
  };
  for (const auto& c : cases) {
    Dfu d;
    d.h.set_mode(true);
    EXPECT_FALSE(c.send(d)) << c.what;
    auto st = d.status();
    EXPECT_EQ(DfuState(st[4]), DfuState::kError) << c.what;
    EXPECT_EQ(DfuStatus(st[0]), DfuStatus::kErrStalledPkt) << c.what;
    EXPECT_EQ(d.h.snapshot().stalls, 1u) << c.what;
    EXPECT_TRUE(d.out(DfuRequest::kClrStatus)) << c.what;
    EXPECT_EQ(d.state_after_status(), DfuState::kIdle) << c.what;
  }
}

TEST(Dfu, AShortDataStageIsErrNotDoneAndAbortEndsTheSession) {
  Dfu d;
  d.h.set_mode(true);
  auto s = setup(kOut, DfuRequest::kDnload, 0, 100);
  ASSERT_TRUE(d.h.accept_out(s, 0));
  d.h.out_data(s, block(60, 1), 0);  // the host sent 60 of 100 bytes
  EXPECT_EQ(DfuStatus(d.status()[0]), DfuStatus::kErrNotDone);
  Dfu e;
  e.h.set_mode(true);
  ASSERT_TRUE(e.dnload(0, block(100, 1)));
  EXPECT_EQ(e.state_after_status(), DfuState::kDnloadIdle);
  EXPECT_TRUE(e.out(DfuRequest::kAbort));
  EXPECT_EQ(e.state_after_status(), DfuState::kIdle);
  EXPECT_EQ(e.inst.aborts, 1);
  EXPECT_EQ(e.h.snapshot().installs_failed, 1u);
}

// Found by fuzz_dfu: a stall in the middle of a download (here a second DNLOAD before the
// GETSTATUS that DNLOAD-SYNC waits for) entered dfuERROR with the install's session still open:
// it was never aborted, the next download began over it, and DFU mode never timed out.
TEST(Dfu, AStallDuringADownloadAbortsItsSession) {
  Dfu d;
  d.h.set_mode(true);
  ASSERT_TRUE(d.dnload(0, block(100, 1)));
  EXPECT_FALSE(d.dnload(1, block(100, 2)));  // still dfuDNLOAD-SYNC: stalled
  auto st = d.status();
  EXPECT_EQ(DfuState(st[4]), DfuState::kError);
  EXPECT_EQ(DfuStatus(st[0]), DfuStatus::kErrStalledPkt);
  EXPECT_EQ(d.inst.aborts, 1);
  EXPECT_FALSE(d.inst.open);
  auto snap = d.h.snapshot();
  EXPECT_EQ(snap.installs_failed, 1u);
  EXPECT_EQ(snap.last_status, DfuStatus::kErrStalledPkt);
  EXPECT_NE(snap.message.find("aborted"), std::string::npos);
  // A host that goes on: a clean new session.
  EXPECT_TRUE(d.out(DfuRequest::kClrStatus));
  ASSERT_TRUE(d.dnload(0, block(50, 3)));
  EXPECT_EQ(d.state_after_status(), DfuState::kDnloadIdle);
  EXPECT_EQ(d.inst.begins, 2);
  EXPECT_EQ(d.inst.bytes.size(), 50u);
  // A host that gives up: DFU mode ends after idle_ms (it never did with the session open).
  Dfu e;
  e.h.set_mode(true);
  ASSERT_TRUE(e.dnload(0, block(100, 1)));
  EXPECT_FALSE(e.dnload(1, block(100, 2)));
  e.h.tick(0);
  e.h.tick(10'000'000'000);
  EXPECT_EQ(e.modes, (std::vector<bool>{false}));
}

// Found by fuzz_dfu: a stalled request during dfuMANIFEST (here ABORT) entered dfuERROR while
// finish() ran on: the result was never collected, and the next download's manifest never began
// (GETSTATUS answered dfuMANIFEST-SYNC for ever).
TEST(Dfu, AStallDuringAManifestLeavesItsResultToDecide) {
  Dfu d;
  d.h.set_mode(true);
  d.inst.expect = 100;
  ASSERT_TRUE(d.dnload(0, block(100, 1)));
  EXPECT_EQ(d.state_after_status(), DfuState::kDnloadIdle);
  ASSERT_TRUE(d.dnload(1, {}));
  EXPECT_EQ(d.state_after_status(), DfuState::kManifest);
  EXPECT_FALSE(d.out(DfuRequest::kAbort));  // stalled: a manifest cannot be aborted
  d.h.wait_manifest();
  auto st = d.status();
  EXPECT_EQ(DfuState(st[4]), DfuState::kIdle);
  EXPECT_EQ(DfuStatus(st[0]), DfuStatus::kOk);
  EXPECT_EQ(d.h.snapshot().installs_ok, 1u);
  EXPECT_EQ(d.h.snapshot().stalls, 1u);
  // A second download manifests too.
  d.inst.expect = 30;
  ASSERT_TRUE(d.dnload(0, block(30, 2)));
  EXPECT_EQ(d.state_after_status(), DfuState::kDnloadIdle);
  ASSERT_TRUE(d.dnload(1, {}));
  EXPECT_EQ(d.state_after_status(), DfuState::kManifest);
  d.h.wait_manifest();
  EXPECT_EQ(d.state_after_status(), DfuState::kIdle);
  EXPECT_EQ(d.h.snapshot().installs_ok, 2u);
}

// Found by fuzz_dfu: after DFU mode had asked to return to runtime (idle for idle_ms), a host
// could still begin a download; the owner's set_mode then aborted it, and when the host had got
// as far as the manifest, abort() ran while finish() was installing.
TEST(Dfu, NoDownloadBeginsOnceTheDeviceIsLeavingDfuMode) {
  Dfu d;
  d.h.set_mode(true);
  d.h.tick(0);
  d.h.tick(10'000'000'000);
  ASSERT_EQ(d.modes, (std::vector<bool>{false}));
  EXPECT_FALSE(d.dnload(0, block(100, 1)));  // the owner has not re-enumerated yet
  EXPECT_EQ(d.inst.begins, 0);
  EXPECT_EQ(d.state_after_status(), DfuState::kError);
  d.h.set_mode(false);
  EXPECT_EQ(d.inst.aborts, 0);
  d.h.set_mode(true);  // back in DFU mode (a later DETACH): downloads begin again
  EXPECT_TRUE(d.dnload(0, block(100, 1)));
  EXPECT_EQ(d.inst.begins, 1);
}

TEST(Dfu, StatusNamesAndTheErrorMapping) {
  EXPECT_STREQ(dfu_status_name(DfuStatus::kErrCheckErased), "errCHECK_ERASED");
  EXPECT_STREQ(dfu_status_name(DfuStatus::kErrVerify), "errVERIFY");
  EXPECT_STREQ(dfu_status_name(DfuStatus::kErrStalledPkt), "errSTALLEDPKT");
  EXPECT_STREQ(dfu_state_name(DfuState::kManifestWaitReset), "dfuMANIFEST-WAIT-RESET");
  for (int i = 0; i < 16; ++i) EXPECT_STRNE(dfu_status_text(DfuStatus(i)), "?");
  EXPECT_EQ(dfu_status_for_error(ENOEXEC), DfuStatus::kErrFile);
  EXPECT_EQ(dfu_status_for_error(EMEDIUMTYPE), DfuStatus::kErrFile);
  EXPECT_EQ(dfu_status_for_error(EKEYREJECTED), DfuStatus::kErrTarget);
  EXPECT_EQ(dfu_status_for_error(EPERM), DfuStatus::kErrTarget);
  EXPECT_EQ(dfu_status_for_error(EBADMSG), DfuStatus::kErrTarget);
  EXPECT_EQ(dfu_status_for_error(EFBIG), DfuStatus::kErrAddress);
  EXPECT_EQ(dfu_status_for_error(ENODATA), DfuStatus::kErrNotDone);
  EXPECT_EQ(dfu_status_for_error(EILSEQ), DfuStatus::kErrVerify);
  EXPECT_EQ(dfu_status_for_error(EIO), DfuStatus::kErrWrite);
}

TEST(Dfu, TheInterfaceIsInTheFunctionFsDescriptorsAfterTheOthers) {
  FfsLayout l;
  l.dfu = true;
  EXPECT_EQ(l.dfu_interface(), 2);
  auto b = ffs_descriptors(l);
  const uint8_t runtime[] = {9, 4, 2, 0, 0, 0xFE, 0x01, 0x01, 3};
  auto at = std::search(b.begin(), b.end(), std::begin(runtime), std::end(runtime));
  ASSERT_NE(at, b.end());
  EXPECT_NE(std::search(at + 1, b.end(), std::begin(runtime), std::end(runtime)), b.end());  // FS and HS
  l.dfu_mode = true;
  auto m = ffs_descriptors(l);
  const uint8_t dfu_mode[] = {9, 4, 2, 0, 0, 0xFE, 0x01, 0x02, 3};
  EXPECT_NE(std::search(m.begin(), m.end(), std::begin(dfu_mode), std::end(dfu_mode)), m.end());
  auto s = ffs_strings(l);
  const std::string text(s.begin(), s.end());
  EXPECT_NE(text.find(std::string("facet DFU\0", 10)), std::string::npos);
  FfsLayout alone;
  alone.head_tracker = alone.control = false;
  alone.dfu = true;
  EXPECT_EQ(alone.dfu_interface(), 0);
}

TEST(Dfu, Ep0RoutesDfuRequestsAndResets) {
  // An ep0 whose reads return one SETUP event batch and the OUT data, as FunctionFS does.
  struct Ep0 final : Ep0Io {
    std::vector<std::vector<uint8_t>> reads, writes;
    ssize_t read(void* buf, size_t n) override {
      if (reads.empty()) {
        errno = EAGAIN;
        return -1;
      }
      auto r = reads.front();
      reads.erase(reads.begin());
      size_t k = std::min(n, r.size());
      std::memcpy(buf, r.data(), k);
      return ssize_t(k);
    }
    ssize_t write(const void* buf, size_t n) override {
      const auto* p = static_cast<const uint8_t*>(buf);
      writes.emplace_back(p, p + n);
      return ssize_t(n);
    }
  } ep0;
  FakeInstall inst;
  std::vector<bool> modes;
  DfuHandler dfu(inst, {}, [&](bool m) { modes.push_back(m); });
  FfsLayout l;
  l.dfu = true;
  Ep0Handler h(ep0, l, nullptr, &dfu);
  ep0.reads.push_back({0xA1, 3, 0, 0, 2, 0, 6, 0, 4, 0, 0, 0});  // GETSTATUS to interface 2
  ASSERT_TRUE(h.handle_once());
  ASSERT_EQ(ep0.writes.size(), 1u);
  EXPECT_EQ(ep0.writes[0], (std::vector<uint8_t>{0, 0, 0, 0, 0, 0}));
  ep0.reads.push_back({0x21, 0, 0xE8, 0x03, 2, 0, 0, 0, 4, 0, 0, 0});  // DETACH 1000 ms
  ep0.reads.push_back({});  // the zero-length status stage read
  ASSERT_TRUE(h.handle_once());
  ep0.reads.push_back({0, 0, 0, 0, 0, 0, 0, 0, uint8_t(Ep0Event::kDisable), 0, 0, 0,
                       0, 0, 0, 0, 0, 0, 0, 0, uint8_t(Ep0Event::kEnable), 0, 0, 0});  // a reset, in one read
  ASSERT_TRUE(h.handle_once());
  EXPECT_EQ(modes, (std::vector<bool>{true}));
}

namespace {
class UpdateHandler final : public ControlHandler {
 public:
  Result<nlohmann::json> status() override { return nlohmann::json::object(); }
  Result<nlohmann::json> config_get() override { return nlohmann::json::object(); }
  Result<nlohmann::json> config_set(const nlohmann::json&) override { return nlohmann::json::object(); }
  Result<nlohmann::json> config_apply(const nlohmann::json*) override { return nlohmann::json::object(); }
  Result<nlohmann::json> stats() override { return nlohmann::json::object(); }
  Result<void> recenter() override { return {}; }
  Result<void> reboot() override { return {}; }
  StreamingInstall* installer() override { return with_installer ? &inst : nullptr; }
  FakeInstall inst;
  bool with_installer = true;
};

std::vector<uint8_t> frame(Op op, uint16_t seq, std::string payload) {
  Frame f;
  f.op = uint8_t(op);
  f.seq = seq;
  f.payload = std::move(payload);
  return encode_frame(f);
}
std::string data_payload(uint64_t off, const std::vector<uint8_t>& b) {
  std::string p(8, '\0');
  for (int i = 0; i < 8; ++i) p[size_t(i)] = char(off >> (8 * i));
  return p + std::string(b.begin(), b.end());
}
Frame answer(ControlServer& s, const std::vector<uint8_t>& req) {
  auto out = s.feed(req, 0);
  EXPECT_EQ(out.size(), 1u);
  FrameParser p;
  p.push(out.at(0), 0);
  return p.next(0).frame;
}
}  // namespace

TEST(ControlUpdate, BeginDataEndStreamsTheImage) {
  UpdateHandler h;
  ControlServer s(h);
  h.inst.expect = 300;
  EXPECT_EQ(answer(s, frame(Op::kUpdateBegin, 1, R"({"size":300})")).status, 0);
  EXPECT_EQ(h.inst.declared, 300u);
  auto a = block(200, 1), b = block(100, 2);
  auto r1 = answer(s, frame(Op::kUpdateData, 2, data_payload(0, a)));
  EXPECT_EQ(nlohmann::json::parse(r1.payload)["received"], 200);
  // A retry of the same request (lost response) is answered again, not written twice.
  answer(s, frame(Op::kUpdateData, 2, data_payload(0, a)));
  EXPECT_EQ(h.inst.bytes.size(), 200u);
  EXPECT_EQ(answer(s, frame(Op::kUpdateData, 3, data_payload(200, b))).status, 0);
  auto end = answer(s, frame(Op::kUpdateEnd, 4, ""));
  EXPECT_EQ(end.status, 0) << end.payload;
  EXPECT_NE(end.payload.find("installed 300 bytes"), std::string::npos);
}

TEST(ControlUpdate, OutOfOrderAndMalformedRequestsAreRefused) {
  UpdateHandler h;
  ControlServer s(h);
  EXPECT_EQ(answer(s, frame(Op::kUpdateData, 1, data_payload(0, block(10, 1)))).status, EPROTO);  // no begin
  EXPECT_EQ(answer(s, frame(Op::kUpdateEnd, 2, "")).status, EPROTO);
  EXPECT_EQ(answer(s, frame(Op::kUpdateBegin, 3, R"({"size":-1})")).status, EINVAL);
  EXPECT_EQ(answer(s, frame(Op::kUpdateBegin, 4, "not json")).status, EINVAL);
  ASSERT_EQ(answer(s, frame(Op::kUpdateBegin, 5, R"({"size":100})")).status, 0);
  EXPECT_EQ(answer(s, frame(Op::kUpdateData, 6, "abc")).status, EPROTO);  // no offset: session ends
  EXPECT_EQ(h.inst.aborts, 1);
  ASSERT_EQ(answer(s, frame(Op::kUpdateBegin, 7, R"({"size":100})")).status, 0);
  EXPECT_EQ(answer(s, frame(Op::kUpdateData, 8, data_payload(50, block(10, 1)))).status, EPROTO);  // a gap
  EXPECT_EQ(answer(s, frame(Op::kUpdateData, 9, data_payload(0, block(10, 1)))).status, EPROTO);  // session over
  ASSERT_EQ(answer(s, frame(Op::kUpdateBegin, 10, R"({"size":100})")).status, 0);
  h.inst.fail_at = 5;
  auto refused = answer(s, frame(Op::kUpdateData, 11, data_payload(0, block(10, 1))));
  EXPECT_EQ(refused.status, EKEYREJECTED);
  EXPECT_NE(refused.payload.find("refused at byte 5"), std::string::npos);
  h.with_installer = false;
  EXPECT_EQ(answer(s, frame(Op::kUpdateBegin, 12, R"({"size":100})")).status, EOPNOTSUPP);
  EXPECT_EQ(answer(s, frame(Op::kUpdateStatus, 13, "")).status, EOPNOTSUPP);
}
