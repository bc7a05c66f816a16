// Network sinks: golden packets, sign conventions, liblo as the independent OSC parser, real UDP
// on 127.0.0.1 only, option errors by field name.
#include <lo/lo.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <map>
#include <nlohmann/json.hpp>

#include "facet/output/ifm.h"
#include "facet/output/opentrack.h"
#include "facet/output/osf.h"
#include "facet/output/sink.h"
#include "facet/output/vmc.h"
#include "golden.h"
#include "net_test_util.h"
#include "pose_fixtures.h"
#include "test_data.h"

using namespace facet;
using namespace facet::output;
using nlohmann::json;

namespace {

// The built-in sinks, registered before any test runs.
const bool kRegistered = (register_builtin_sinks(), true);

HeadPose golden_pose() {
  PoseConverter c;
  return c.convert(test::golden_result());
}

double le_double(const std::vector<uint8_t>& b, size_t off) {
  double d;
  std::memcpy(&d, &b[off], 8);
  return d;
}

std::vector<uint8_t> as_vec(const auto& a) { return std::vector<uint8_t>(a.begin(), a.end()); }

// ─── liblo: the independent OSC parser ───

struct OscMessage {
  std::string path, types;
  std::vector<std::string> s;
  std::vector<float> f;
  std::vector<int> i;
};

int collect(const char* path, const char* types, lo_arg** argv, int argc, lo_message, void* user) {
  auto* out = static_cast<std::vector<OscMessage>*>(user);
  OscMessage m{path, types, {}, {}, {}};
  // OSC arguments are 4-byte aligned and lo_arg (a union with 64-bit members) wants 8: read the
  // bytes, not the union's members (UBSan: misaligned member access).
  for (int k = 0; k < argc; ++k) {
    const char* a = reinterpret_cast<const char*>(argv[k]);
    float f = 0;
    int32_t i = 0;
    switch (types[k]) {
      case 's': m.s.push_back(a); break;
      case 'f':
        std::memcpy(&f, a, sizeof f);
        m.f.push_back(f);
        break;
      case 'i':
        std::memcpy(&i, a, sizeof i);
        m.i.push_back(i);
        break;
      default: ADD_FAILURE() << "unexpected OSC type " << types[k];
    }
  }
  out->push_back(m);
  return 0;
}

// Feeds datagrams to a liblo server (a UNIX-socket server: no network port is opened) and
// returns the messages its dispatcher delivered, in order.
std::vector<OscMessage> liblo_parse(const std::vector<std::vector<uint8_t>>& datagrams) {
  std::string sock = test::scratch_dir("liblo") + "/s";
  lo_server s = lo_server_new_with_proto(sock.c_str(), LO_UNIX, nullptr);
  EXPECT_NE(s, nullptr);
  std::vector<OscMessage> out;
  if (!s) return out;
  lo_server_add_method(s, nullptr, nullptr, collect, &out);
  for (auto d : datagrams) {
    int n = lo_server_dispatch_data(s, d.data(), d.size());
    EXPECT_GT(n, 0) << "liblo refused a bundle of " << d.size() << " bytes";
  }
  lo_server_free(s);
  return out;
}

}  // namespace

// ─── opentrack ───

TEST(Opentrack, SignsFollowOpentrackConventions) {
  PoseConverter c;
  c.convert(test::result_with(test::turned_left(0), 0, 0, 600));  // translation reference
  auto left = opentrack::to_opentrack(c.convert(test::result_with(test::turned_left(30), 0, 0, 600)));
  EXPECT_NEAR(left.yaw_deg, -30, 1e-3);  // opentrack: + = turn right
  auto up = opentrack::to_opentrack(c.convert(test::result_with(test::chin_up(10), 0, 0, 600)));
  EXPECT_NEAR(up.pitch_deg, 10, 1e-3);
  auto tilt = opentrack::to_opentrack(c.convert(test::result_with(test::tilted_left(8), 0, 0, 600)));
  EXPECT_NEAR(tilt.roll_deg, 8, 1e-3);
  // Subject moves 50 mm to their left (camera +x), 20 mm up (camera −y), 100 mm away.
  auto moved = opentrack::to_opentrack(c.convert(test::result_with(test::turned_left(0), 50, -20, 700)));
  EXPECT_NEAR(moved.x_cm, 5, 1e-4);
  EXPECT_NEAR(moved.y_cm, 2, 1e-4);
  EXPECT_NEAR(moved.z_cm, 10, 1e-4);
}

TEST(Opentrack, NeverNanAndGolden) {
  HeadPose p = golden_pose();
  auto b = opentrack::encode(p);
  EXPECT_EQ(as_vec(b), test::read_golden("opentrack.bin"));
  EXPECT_NEAR(le_double(as_vec(b), 24), -20, 1e-3);  // yaw
  EXPECT_NEAR(le_double(as_vec(b), 32), 10, 1e-3);   // pitch
  p.euler.yaw = NAN;
  p.offset_mm.x = INFINITY;
  auto n = as_vec(opentrack::encode(p));
  for (size_t k = 0; k < 48; k += 8) EXPECT_TRUE(std::isfinite(le_double(n, k))) << k;
}

TEST(Opentrack, RealUdpOnLoopback) {
  test::LoopbackReceiver rx;
  auto s = create_sink("opentrack", {{"host", "127.0.0.1"}, {"port", rx.port()}});
  ASSERT_TRUE(s) << s.error().message;
  ASSERT_TRUE((*s)->open());
  tracker::TrackResult r = test::golden_result();
  ASSERT_TRUE((*s)->publish(r, nullptr));
  auto got = rx.receive();
  ASSERT_EQ(got.size(), 48u);
  EXPECT_NEAR(le_double(got, 24), -20, 1e-3);
  EXPECT_EQ((*s)->counters().published, 1u);
  // Not tracking: nothing is sent.
  r.state = tracker::TrackState::kLost;
  ASSERT_TRUE((*s)->publish(r, nullptr));
  EXPECT_TRUE(rx.receive(200).empty());
}

TEST(Opentrack, RateLimitDropsByCaptureTime) {
  test::LoopbackReceiver rx;
  auto s = create_sink("opentrack", {{"port", rx.port()}, {"rate_hz", 10}});
  ASSERT_TRUE(s);
  ASSERT_TRUE((*s)->open());
  tracker::TrackResult r = test::golden_result();
  for (int k = 0; k < 10; ++k) {  // 10 results 33 ms apart = 0.3 s: 10 Hz lets 4 through
    r.capture_ns = 1'000'000'000 + int64_t(k) * 33'333'333;
    ASSERT_TRUE((*s)->publish(r, nullptr));
  }
  EXPECT_EQ((*s)->counters().published, 4u);
  EXPECT_EQ((*s)->counters().dropped, 6u);
  int received = 0;
  while (!rx.receive(200).empty()) ++received;
  EXPECT_EQ(received, 4);
}

// ─── OpenSeeFace ───

TEST(Osf, GoldenRecord) {
  auto rec = osf::encode(test::golden_result(), golden_pose(), test::kGoldenUnixTime, 0);
  EXPECT_EQ(as_vec(rec), test::read_golden("osf.bin"));
}

TEST(Osf, PointMappingFollowsTheReference) {
  EXPECT_EQ(osf::kOsfToIbug[47], 47);
  EXPECT_EQ(osf::kOsfToIbug[48], 49);
  EXPECT_EQ(osf::kOsfToIbug[58], 48);  // right mouth corner
  EXPECT_EQ(osf::kOsfToIbug[62], 54);  // left mouth corner
  EXPECT_EQ(osf::kOsfToIbug[59], 61);
  EXPECT_EQ(osf::kOsfToIbug[65], 67);
  EXPECT_EQ(osf::kOsfToIbug[66], osf::kPupilRight);
  // Every iBUG point except the inner corners 60 and 64 appears once.
  std::map<int, int> seen;
  for (int k : osf::kOsfToIbug) ++seen[k];
  for (int i = 0; i < 68; ++i) EXPECT_EQ(seen[i], (i == 60 || i == 64) ? 0 : 1) << i;
}

TEST(Osf, NeutralPoseMatchesTheReferenceFrame) {
  // Looking into the camera: OSF's M = [[0,−1,0],[−1,0,0],[0,0,−1]], quaternion of Mᵀ.
  PoseConverter c;
  tracker::TrackResult r = test::result_with(kLookingIntoCamera);
  r.frame_width = 640;
  r.frame_height = 480;
  auto rec = osf::encode(r, c.convert(r), 0, 0);
  float q[4];
  std::memcpy(q, &rec[33], 16);
  // M is 180° about (1, −1, 0)/√2; it is symmetric, so Mᵀ = M: q = ±(0.7071, −0.7071, 0, 0).
  EXPECT_NEAR(std::fabs(q[0]), M_SQRT1_2, 1e-6);
  EXPECT_NEAR(q[0], -q[1], 1e-6);
  EXPECT_NEAR(q[2], 0, 1e-6);
  EXPECT_NEAR(q[3], 0, 1e-6);
}

TEST(Osf, RealUdpOnLoopback) {
  test::LoopbackReceiver rx;
  auto s = create_sink("osf", {{"port", rx.port()}, {"face_id", 3}});
  ASSERT_TRUE(s) << s.error().message;
  ASSERT_TRUE((*s)->open());
  ASSERT_TRUE((*s)->publish(test::golden_result(), nullptr));
  auto got = rx.receive();
  ASSERT_EQ(got.size(), 1785u);
  int32_t id;
  std::memcpy(&id, &got[8], 4);
  EXPECT_EQ(id, 3);
  // Everything after the time stamp equals the golden record but for the face id.
  auto golden = test::read_golden("osf.bin");
  ASSERT_EQ(golden.size(), 1785u);
  EXPECT_TRUE(std::equal(got.begin() + 12, got.end(), golden.begin() + 12));
}

// ─── VMC ───

TEST(Vmc, BundlesFitAndMatchGolden) {
  auto bundles = vmc::encode(test::golden_result(), golden_pose(), vmc::Options{});
  ASSERT_GE(bundles.size(), 2u);
  for (size_t k = 0; k < bundles.size(); ++k) {
    EXPECT_LE(bundles[k].size(), vmc::kMaxBundleBytes);
    EXPECT_EQ(bundles[k], test::read_golden("vmc_" + std::to_string(k) + ".bin")) << k;
  }
  EXPECT_TRUE(test::read_golden("vmc_" + std::to_string(bundles.size()) + ".bin").empty());
}

TEST(Vmc, LibloParsesEveryMessage) {
  auto msgs = liblo_parse(vmc::encode(test::golden_result(), golden_pose(), vmc::Options{}));
  ASSERT_EQ(msgs.size(), 2u + 3u + 52u + 12u + 1u);
  EXPECT_EQ(msgs[0].path, "/VMC/Ext/OK");
  EXPECT_EQ(msgs[0].types, "iiii");
  EXPECT_EQ(msgs[0].i, (std::vector<int>{1, 3, 0, 1}));
  EXPECT_EQ(msgs[1].path, "/VMC/Ext/T");
  EXPECT_NEAR(msgs[1].f[0], 5000.123456789, 1e-3);
  EXPECT_EQ(msgs[2].path, "/VMC/Ext/Root/Pos");
  EXPECT_EQ(msgs[2].types, "sfffffff");
  EXPECT_EQ(msgs[2].s[0], "root");
  EXPECT_EQ(msgs[3].s[0], "Neck");
  EXPECT_EQ(msgs[4].s[0], "Head");
  std::map<std::string, float> blend;
  for (const auto& m : msgs)
    if (m.path == "/VMC/Ext/Blend/Val") {
      EXPECT_EQ(m.types, "sf");
      blend[m.s[0]] = m.f[0];
    }
  EXPECT_EQ(blend.size(), 64u);
  EXPECT_NEAR(blend.at("JawOpen"), 24 / 51.0, 1e-6);
  EXPECT_NEAR(blend.at("EyeBlinkLeft"), 8 / 51.0, 1e-6);
  EXPECT_NEAR(blend.at("TongueOut"), 0, 1e-6);
  EXPECT_NEAR(blend.at("Blink_L"), 8 / 51.0, 1e-6);
  EXPECT_EQ(msgs.back().path, "/VMC/Ext/Blend/Apply");
  EXPECT_EQ(msgs.back().types, "");
}

TEST(Vmc, UnityRotationSigns) {
  // Neck + head compose to the whole rotation; check the composition through liblo's values.
  auto unity = [](const Quat& rel) { return vmc::to_unity(rel); };
  // Turn to the subject's left: Unity yaw about +Y is negative (Unity + = right turn).
  vmc::UnityQuat l = unity(from_euler_deg({30, 0, 0}));
  EXPECT_LT(l.y * l.w, 0);
  EXPECT_NEAR(l.x, 0, 1e-6);
  // Chin up: rotation about Unity X is negative (Unity +X tips the nose down).
  vmc::UnityQuat u = unity(from_euler_deg({0, 15, 0}));
  EXPECT_LT(u.x * u.w, 0);
  // Tilt toward the left shoulder: rotation about Unity Z is positive.
  vmc::UnityQuat t = unity(from_euler_deg({0, 0, 12}));
  EXPECT_GT(t.z * t.w, 0);
  EXPECT_NEAR(2 * std::asin(t.z) * 180 / M_PI, 12, 1e-3);
}

TEST(Vmc, NotTrackingSendsStatusOnly) {
  tracker::TrackResult r = test::golden_result();
  r.state = tracker::TrackState::kSearching;
  auto msgs = liblo_parse(vmc::encode(r, golden_pose(), vmc::Options{}));
  ASSERT_EQ(msgs.size(), 2u);
  EXPECT_EQ(msgs[0].i[3], 0);
}

TEST(Vmc, RealUdpOnLoopbackParsedByLiblo) {
  test::LoopbackReceiver rx;
  auto s = create_sink("vmc", {{"port", rx.port()}, {"vrm_presets", false}});
  ASSERT_TRUE(s) << s.error().message;
  ASSERT_TRUE((*s)->open());
  ASSERT_TRUE((*s)->publish(test::golden_result(), nullptr));
  std::vector<std::vector<uint8_t>> got;
  for (int k = 0; k < 8; ++k) {  // bounded
    auto d = rx.receive(k == 0 ? 2000 : 200);
    if (d.empty()) break;
    got.push_back(d);
  }
  ASSERT_GE(got.size(), 2u);
  auto msgs = liblo_parse(got);
  EXPECT_EQ(msgs.size(), 2u + 3u + 52u + 1u);
  EXPECT_EQ(msgs.back().path, "/VMC/Ext/Blend/Apply");
}

// ─── iFacialMocap ───

TEST(Ifm, RawNames) {
  EXPECT_EQ(ifm::raw_name(tracker::arkit_index("eyeBlinkLeft")), "eyeBlink_L");
  EXPECT_EQ(ifm::raw_name(tracker::arkit_index("mouthSmileRight")), "mouthSmile_R");
  EXPECT_EQ(ifm::raw_name(tracker::arkit_index("mouthLeft")), "mouthLeft");
  EXPECT_EQ(ifm::raw_name(tracker::arkit_index("jawRight")), "jawRight");
  EXPECT_EQ(ifm::raw_name(tracker::arkit_index("browInnerUp")), "browInnerUp");
}

TEST(Ifm, GoldenTextAndStructure) {
  std::string v1 = ifm::encode(golden_pose(), false);
  std::string v2 = ifm::encode(golden_pose(), true);
  auto g1 = test::read_golden("ifm.txt"), g2 = test::read_golden("ifm_v2.txt");
  EXPECT_EQ(v1, std::string(g1.begin(), g1.end()));
  EXPECT_EQ(v2, std::string(g2.begin(), g2.end()));
  EXPECT_EQ(std::count(v1.begin(), v1.end(), '='), 1);
  EXPECT_EQ(v1.back(), '|');
  EXPECT_NE(v1.find("|jawOpen-47|"), std::string::npos);  // 24/51 = 0.4706
  EXPECT_NE(v2.find("|jawOpen&47|"), std::string::npos);
  EXPECT_EQ(v1.rfind("browDown_L-0|", 0), 0u);
  // Yaw +20° (turned left) is ry = +20; chin up 10° is rx = −10.
  EXPECT_NE(v1.find("=head#-10.0000,20.0000,"), std::string::npos) << v1;
}

TEST(Ifm, HandshakeThenStreamToTheSender) {
  test::LoopbackReceiver receiver;  // plays VSeeFace: sends the handshake, receives the stream
  int listen = test::free_loopback_port();
  auto s = create_sink("ifm", {{"bind", "127.0.0.1"}, {"listen_port", listen}, {"port", receiver.port()}});
  ASSERT_TRUE(s) << s.error().message;
  ASSERT_TRUE((*s)->open());
  tracker::TrackResult r = test::golden_result();
  ASSERT_TRUE((*s)->publish(r, nullptr));  // no receiver yet: dropped
  EXPECT_EQ((*s)->counters().dropped, 1u);
  EXPECT_TRUE(receiver.receive(200).empty());

  receiver.send_to(listen, std::string(ifm::kHandshake));
  std::vector<uint8_t> got;
  for (int k = 0; k < 50 && got.empty(); ++k) {  // bounded: the handshake arrives asynchronously
    r.capture_ns += 20'000'000;
    ASSERT_TRUE((*s)->publish(r, nullptr));
    got = receiver.receive(100);
  }
  ASSERT_FALSE(got.empty());
  std::string text(got.begin(), got.end());
  EXPECT_NE(text.find("|jawOpen-47|"), std::string::npos);

  receiver.send_to(listen, std::string(ifm::kHandshake) + "|" + std::string(ifm::kVersion2));
  std::string v2;
  for (int k = 0; k < 50 && v2.find('&') == std::string::npos; ++k) {
    r.capture_ns += 20'000'000;
    ASSERT_TRUE((*s)->publish(r, nullptr));
    auto d = receiver.receive(100);
    v2.assign(d.begin(), d.end());
  }
  EXPECT_NE(v2.find("|jawOpen&47|"), std::string::npos);
}

// ─── Options ───

TEST(NetOptions, DefaultsAreAccepted) {
  for (const char* n : {"vmc", "osf", "ifm", "opentrack"}) EXPECT_TRUE(create_sink(n, json::object())) << n;
}

TEST(NetOptions, BadFieldsNameTheField) {
  struct Case {
    const char* sink;
    json options;
    std::string expect;
  };
  const Case cases[] = {
      {"vmc", {{"port", 70000}}, "sinks.vmc.port: 70000 is out of range [1, 65535]"},
      {"vmc", {{"port", "39539"}}, "sinks.vmc.port: expected an integer"},
      {"vmc", {{"host", "localhost"}}, "sinks.vmc.host: \"localhost\" is not a dotted IPv4 address"},
      {"vmc", {{"neck_ratio", 1.5}}, "sinks.vmc.neck_ratio: 1.5 is out of range [0, 1]"},
      {"vmc", {{"perfect_sync", 1}}, "sinks.vmc.perfect_sync: expected true or false"},
      {"vmc", {{"colour", "red"}}, "sinks.vmc.colour: unknown field"},
      {"osf", {{"face_id", -1}}, "sinks.osf.face_id: -1 is out of range"},
      {"osf", {{"rate_hz", -5}}, "sinks.osf.rate_hz: -5 is out of range"},
      {"osf", {{"port", 0}}, "sinks.osf.port: 0 is out of range"},
      {"ifm", {{"listen_port", 65536}}, "sinks.ifm.listen_port: 65536 is out of range [0, 65535]"},
      {"ifm", {{"bind", "::1"}}, "sinks.ifm.bind:"},
      {"ifm", {{"host", 7}}, "sinks.ifm.host: expected a string"},
      {"opentrack", {{"mirror", nullptr}}, "sinks.opentrack.mirror: expected true or false"},
      {"opentrack", {{"port", 4242.5}}, "sinks.opentrack.port: expected an integer"},
  };
  for (const auto& c : cases) {
    auto s = create_sink(c.sink, c.options);
    ASSERT_FALSE(s) << c.sink << " accepted " << c.options.dump();
    EXPECT_EQ(s.error().code, EINVAL);
    EXPECT_NE(s.error().message.find(c.expect), std::string::npos)
        << c.sink << " " << c.options.dump() << " gave '" << s.error().message << "'";
  }
}
