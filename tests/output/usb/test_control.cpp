// The control protocol's state machine: a golden exchange and every kind of bad input.
#include <gtest/gtest.h>

#include <fstream>
#include <random>
#include <sstream>

#include "facet/hal/crc32.h"
#include "facet/output/usb/control.h"

using namespace facet;
using namespace facet::output::usb;
using nlohmann::json;

namespace {

// Answers like facetd would, from fixed data; counts what it was asked.
class TestHandler final : public ControlHandler {
 public:
  Result<json> status() override { return json{{"protocol", 1}, {"board", "qemu"}}; }
  Result<json> config_get() override { return json{{"config", running}, {"staged", staged.has_value()}}; }
  Result<json> config_set(const json& patch) override {
    if (patch.contains("log_level")) {
      const json& l = patch["log_level"];
      if (!l.is_string() || (l != "error" && l != "warn" && l != "info" && l != "debug"))
        return fail(EINVAL, "log_level: '" + (l.is_string() ? l.get<std::string>() : l.dump()) +
                                "' is not one of error, warn, info, debug");
    }
    json next = running;
    next.merge_patch(patch);
    staged = next;
    return json{{"config", next}};
  }
  Result<json> config_apply(const json* doc) override {
    ++applies;
    if (!doc && !staged) return fail(ENOENT, "config-apply: nothing staged (config-set first)");
    running = doc ? *doc : *staged;
    staged.reset();
    return json{{"saved", "/var/lib/facet/config.json"}, {"restart", true}};
  }
  Result<json> stats() override { return json{{"frames", 7}}; }
  Result<void> recenter() override {
    ++recenters;
    return {};
  }
  Result<void> reboot() override { return fail(EPERM, "reboot: this board is not rebooted by facet"); }

  json running = {{"schema_version", 1}};
  std::optional<json> staged;
  int applies = 0, recenters = 0;
};

std::vector<uint8_t> from_hex(const std::string& h) {
  std::vector<uint8_t> b;
  for (size_t i = 0; i + 1 < h.size(); i += 2) b.push_back(uint8_t(std::stoi(h.substr(i, 2), nullptr, 16)));
  return b;
}

Frame decode(const std::vector<uint8_t>& bytes) {
  FrameParser p;
  EXPECT_EQ(p.push(bytes, 0), bytes.size());
  auto ev = p.next(0);
  EXPECT_EQ(ev.kind, FrameParser::Event::Kind::kFrame) << ev.what;
  return ev.frame;
}

std::vector<uint8_t> request(Op op, uint16_t seq, const std::string& payload = "") {
  Frame f;
  f.op = uint8_t(op);
  f.seq = seq;
  f.payload = payload;
  return encode_frame(f);
}

json body(const std::vector<uint8_t>& response) { return json::parse(decode(response).payload); }

}  // namespace

TEST(ControlProtocol, GoldenExchange) {
  std::ifstream in(std::string(FACET_USB_GOLDEN_DIR) + "/control_exchange.txt");
  ASSERT_TRUE(in) << "golden/control_exchange.txt";
  TestHandler h;
  ControlServer s(h);
  std::string line, pending;
  int pairs = 0;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ls(line);
    std::string kind, hex;
    ls >> kind >> hex;
    if (kind == "request") {
      pending = hex;
      // The encoder gives the same bytes as the independent one.
      auto f = decode(from_hex(hex));
      EXPECT_EQ(encode_frame(f), from_hex(hex));
      continue;
    }
    ASSERT_EQ(kind, "response");
    auto out = s.feed(from_hex(pending), 1000);
    ASSERT_EQ(out.size(), 1u);
    EXPECT_EQ(out[0], from_hex(hex)) << "request " << pending;
    ++pairs;
  }
  EXPECT_EQ(pairs, 4);
}

TEST(ControlProtocol, AnyChunkingGivesTheSameResponses) {
  std::vector<uint8_t> stream;
  for (uint16_t seq = 1; seq <= 5; ++seq) {
    auto r = request(seq % 2 ? Op::kStatus : Op::kStats, seq);
    stream.insert(stream.end(), r.begin(), r.end());
  }
  TestHandler h1;
  ControlServer whole(h1);
  auto want = whole.feed(stream, 0);
  ASSERT_EQ(want.size(), 5u);
  std::mt19937 rng(7);
  for (int trial = 0; trial < 50; ++trial) {
    TestHandler h;
    ControlServer s(h);
    std::vector<std::vector<uint8_t>> got;
    size_t at = 0;
    while (at < stream.size()) {
      size_t n = std::min<size_t>(stream.size() - at, 1 + rng() % 40);
      for (auto& r : s.feed(std::span(stream).subspan(at, n), 0)) got.push_back(r);
      at += n;
    }
    EXPECT_EQ(got, want) << "trial " << trial;
  }
}

TEST(ControlProtocol, GarbageIsSkippedWithOneErrorThenFramesParse) {
  TestHandler h;
  ControlServer s(h);
  std::vector<uint8_t> in = {0x00, 0x11, 0x66, 0x00, 0x63, 0x66};  // includes a lone 'f'
  auto ok = request(Op::kStatus, 9);
  in.insert(in.end(), ok.begin(), ok.end());
  auto out = s.feed(in, 0);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(decode(out[0]).status, EPROTO);
  EXPECT_EQ(decode(out[1]).status, 0);
  EXPECT_EQ(decode(out[1]).seq, 9);
  EXPECT_EQ(s.counters().resyncs, 1u);
}

TEST(ControlProtocol, BadCrcVersionAndSize) {
  TestHandler h;
  ControlServer s(h);
  auto bad_crc = request(Op::kRecenter, 1);
  bad_crc.back() ^= 0xFF;
  auto out = s.feed(bad_crc, 0);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(decode(out[0]).status, EBADMSG);
  EXPECT_EQ(h.recenters, 0);  // not executed

  auto v2 = request(Op::kRecenter, 2);
  v2[2] = 2;
  out = s.feed(v2, 0);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(decode(out[0]).status, EPROTONOSUPPORT);
  EXPECT_EQ(decode(out[0]).seq, 2);

  // A header claiming 1 MiB: refused at once, nothing waits for the megabyte.
  std::vector<uint8_t> huge = {0x66, 0x63, 1, 0x01, 3, 0, 0, 0, 0x00, 0x00, 0x10, 0x00};
  out = s.feed(huge, 0);
  ASSERT_EQ(out.size(), 2u);  // EMSGSIZE, then the remaining header bytes as garbage
  EXPECT_EQ(decode(out[0]).status, EMSGSIZE);
  EXPECT_EQ(decode(out[0]).seq, 3);
  // The channel still works.
  out = s.feed(request(Op::kRecenter, 4), 0);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(decode(out[0]).status, 0);
  EXPECT_EQ(h.recenters, 1);
}

TEST(ControlProtocol, TruncatedFrameTimesOut) {
  TestHandler h;
  ControlServer s(h);
  auto r = request(Op::kConfigSet, 5, R"({"log_level":"warn"})");
  auto out = s.feed(std::span(r).first(r.size() - 3), 1'000'000);
  EXPECT_TRUE(out.empty());
  EXPECT_TRUE(s.poll(1'000'000 + kPartialTimeoutNs).empty());  // not yet older than the timeout
  out = s.poll(1'000'001 + kPartialTimeoutNs);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(decode(out[0]).status, ETIMEDOUT);
  EXPECT_EQ(decode(out[0]).seq, 5);
  EXPECT_FALSE(h.staged);
  // A header cut short also times out.
  out = s.feed(std::span(r).first(5), 2'000'000'000);
  EXPECT_TRUE(out.empty());
  out = s.poll(3'000'000'000);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(decode(out[0]).status, ETIMEDOUT);
  // And then a whole frame is served.
  out = s.feed(r, 3'100'000'000);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(decode(out[0]).status, 0);
  EXPECT_EQ((*h.staged)["log_level"], "warn");
}

TEST(ControlProtocol, UnknownResponseOpcodesAndBadPayloads) {
  TestHandler h;
  ControlServer s(h);
  Frame f;
  f.op = 0x81;  // a response sent as a request
  f.seq = 1;
  auto out = s.feed(encode_frame(f), 0);
  EXPECT_EQ(decode(out.at(0)).status, EOPNOTSUPP);
  out = s.feed(request(Op(0x7f), 2), 0);
  EXPECT_EQ(decode(out.at(0)).status, EOPNOTSUPP);
  EXPECT_EQ(body(out.at(0))["error"], "unknown opcode 0x7f");
  out = s.feed(request(Op::kConfigSet, 3, "{not json"), 0);
  EXPECT_EQ(decode(out.at(0)).status, EINVAL);
  out = s.feed(request(Op::kConfigSet, 4, "[1,2]"), 0);
  EXPECT_EQ(decode(out.at(0)).status, EINVAL);
  out = s.feed(request(Op::kConfigSet, 5), 0);  // no patch
  EXPECT_EQ(decode(out.at(0)).status, EINVAL);
  out = s.feed(request(Op::kReboot, 6), 0);
  EXPECT_EQ(decode(out.at(0)).status, EPERM);
  EXPECT_NE(body(out.at(0))["error"].get<std::string>().find("reboot"), std::string::npos);
  EXPECT_EQ(s.counters().errors, 6u);
}

TEST(ControlProtocol, OutOfOrderApplyAndRetries) {
  TestHandler h;
  ControlServer s(h);
  auto out = s.feed(request(Op::kConfigApply, 1), 0);  // nothing staged
  EXPECT_EQ(decode(out.at(0)).status, ENOENT);
  out = s.feed(request(Op::kConfigSet, 2, R"({"log_level":"debug"})"), 0);
  EXPECT_EQ(decode(out.at(0)).status, 0);
  auto apply = request(Op::kConfigApply, 3);
  auto first = s.feed(apply, 0);
  EXPECT_EQ(decode(first.at(0)).status, 0);
  // The host lost the response and sends the same request again: same answer, applied once.
  auto again = s.feed(apply, 0);
  EXPECT_EQ(again, first);
  EXPECT_EQ(h.applies, 2);  // the ENOENT one and the real one
  EXPECT_EQ(s.counters().retries, 1u);
  EXPECT_EQ(h.running["log_level"], "debug");
  // A new sequence runs again (and now nothing is staged).
  out = s.feed(request(Op::kConfigApply, 4), 0);
  EXPECT_EQ(decode(out.at(0)).status, ENOENT);
}

// Found by fuzz_control: a request that reused the previous one's sequence with another opcode
// or payload got the previous response (a stats request answered as a recenter) and did not run.
TEST(ControlProtocol, OnlyTheSameRequestIsARetry) {
  TestHandler h;
  ControlServer s(h);
  auto first = s.feed(request(Op::kRecenter, 7), 0);
  EXPECT_EQ(decode(first.at(0)).op, uint8_t(Op::kRecenter) | kResponseBit);
  auto other = s.feed(request(Op::kStats, 7), 0);  // same sequence, another request
  ASSERT_EQ(other.size(), 1u);
  EXPECT_EQ(decode(other[0]).op, uint8_t(Op::kStats) | kResponseBit);
  EXPECT_EQ(body(other[0])["frames"], 7);
  auto set1 = s.feed(request(Op::kConfigSet, 8, R"({"log_level":"debug"})"), 0);
  auto set2 = s.feed(request(Op::kConfigSet, 8, R"({"log_level":"warn"})"), 0);  // another payload
  EXPECT_EQ(body(set2.at(0))["config"]["log_level"], "warn");
  EXPECT_EQ(h.staged.value()["log_level"], "warn");
  EXPECT_EQ(s.counters().retries, 0u);
  // The same bytes again are a retry: not run twice.
  auto again = s.feed(request(Op::kConfigSet, 8, R"({"log_level":"warn"})"), 0);
  EXPECT_EQ(again, set2);
  EXPECT_EQ(s.counters().retries, 1u);
  EXPECT_EQ(h.recenters, 1);
}

TEST(ControlProtocol, RandomBytesNeverCrashOrHang) {
  TestHandler h;
  ControlServer s(h);
  std::mt19937 rng(26);
  size_t responses = 0;
  for (int i = 0; i < 2000; ++i) {
    std::vector<uint8_t> b(1 + rng() % 64);
    for (auto& x : b) x = uint8_t(rng());
    if (i % 7 == 0 && b.size() >= 2) b[0] = 0x66, b[1] = 0x63;  // plausible starts
    responses += s.feed(b, int64_t(i) * 1'000'000).size();
  }
  responses += s.poll(int64_t(1) << 40).size();
  EXPECT_GT(responses, 0u);
  // Still serves a good request afterwards.
  auto out = s.feed(request(Op::kStats, 60000), int64_t(1) << 41);
  ASSERT_FALSE(out.empty());
  EXPECT_EQ(decode(out.back()).status, 0);
  EXPECT_EQ(body(out.back())["frames"], 7);
}

TEST(ControlProtocol, EncoderLayout) {
  Frame f;
  f.op = 0x85;
  f.seq = 0xBEEF;
  f.status = 22;
  f.payload = "{}";
  auto b = encode_frame(f);
  ASSERT_EQ(b.size(), 12u + 2 + 4);
  EXPECT_EQ(std::vector<uint8_t>(b.begin(), b.begin() + 12),
            (std::vector<uint8_t>{0x66, 0x63, 1, 0x85, 0xEF, 0xBE, 22, 0, 2, 0, 0, 0}));
  uint32_t crc = facet::hal::crc32({b.data(), 14});
  EXPECT_EQ(b[14] | b[15] << 8 | b[16] << 16 | uint32_t(b[17]) << 24, crc);
}

// The per-user mode's requests: a handler without it answers EOPNOTSUPP naming the request; a
// name-taking request without {"name": string} is refused before the handler (EINVAL).
TEST(ControlProtocol, PerUserRequestsWithoutThePerUserMode) {
  TestHandler h;
  ControlServer s(h);
  uint16_t seq = 0;
  for (Op op : {Op::kCalibrateBegin, Op::kCalibrateStatus, Op::kCalibrateCancel, Op::kUsersList, Op::kUserDelete}) {
    const bool named = op == Op::kCalibrateBegin || op == Op::kUserDelete;
    auto out = s.feed(request(op, ++seq, named ? R"({"name":"alice"})" : ""), 0);
    EXPECT_EQ(decode(out.at(0)).status, EOPNOTSUPP) << op_name(uint8_t(op));
    EXPECT_NE(body(out.at(0))["error"].get<std::string>().find(op_name(uint8_t(op))), std::string::npos);
    if (!named) continue;
    for (const char* bad : {"", R"({"name":3})", R"({"user":"alice"})"}) {
      out = s.feed(request(op, ++seq, bad), 0);
      EXPECT_EQ(decode(out.at(0)).status, EINVAL) << op_name(uint8_t(op)) << " " << bad;
    }
  }
}
