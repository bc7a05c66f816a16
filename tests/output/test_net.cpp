// Network sinks: golden packets, sign conventions, liblo as the independent OSC parser, real UDP
// on 127.0.0.1 only, option errors by field name.
#include <lo/lo.h>
#include <sched.h>
#include <sys/wait.h>
#include <unistd.h>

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
#include "receiver_decoders.h"
#include "test_data.h"

using namespace facet;
using namespace facet::output;
using nlohmann::json;

namespace {

// The built-in sinks, registered before any test runs.
const bool kRegistered = (register_builtin_sinks(), true);

// The shipped face model's shape (build/share/facet/models), loaded once.
const osf::FaceShape& face_shape() {
  static const osf::FaceShape s = [] {
    auto r = osf::FaceShape::load("");
    if (!r) {
      ADD_FAILURE() << r.error().message;
      std::abort();
    }
    return std::move(*r);
  }();
  return s;
}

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

// The golden VMC bundles' /VMC/Ext/T: golden_result's capture time as if the sink opened at 0.
const float kGoldenVmcTime = vmc::relative_time_s(test::golden_result().capture_ns);

using test::receivers::OscMessage;
using test::receivers::liblo_parse;
namespace recv = test::receivers;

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
  auto rec = osf::encode(test::golden_result(), golden_pose(), test::kGoldenUnixTime, 0,
                         face_shape().points(golden_pose().blendshapes));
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

// The 2D pupils (OSF points 66, 67 @ 345 + 8·i): the tracked pupil where it was seen, else the
// centre of the eye's six landmarks.
TEST(Osf, PupilsAreTheTrackedOnesWhenSeen) {
  PoseConverter c;
  tracker::TrackResult r = test::result_with(kLookingIntoCamera);
  r.frame_width = 640;
  r.frame_height = 480;
  for (int k = 0; k < 68; ++k) r.landmarks[size_t(k)] = {float(k), float(2 * k)};
  r.eyes[0] = {0, 0, {123.5f, 77.25f}, true};
  r.eyes[1] = {0, 0, {400, 300}, false};
  auto rec = osf::encode(r, c.convert(r), 0, 0, face_shape().points(r.blendshapes));
  float right[2], left[2];
  std::memcpy(right, &rec[345 + 8 * 66], 8);
  std::memcpy(left, &rec[345 + 8 * 67], 8);
  EXPECT_FLOAT_EQ(right[0], 123.5f);
  EXPECT_FLOAT_EQ(right[1], 77.25f);
  EXPECT_FLOAT_EQ(left[0], (42 + 43 + 44 + 45 + 46 + 47) / 6.0f);  // not seen: the landmark centre
  EXPECT_FLOAT_EQ(left[1], 2 * (42 + 43 + 44 + 45 + 46 + 47) / 6.0f);
}

TEST(Osf, NeutralPoseMatchesTheReferenceFrame) {
  // Looking into the camera: OSF's M = [[0,−1,0],[−1,0,0],[0,0,−1]], quaternion of Mᵀ.
  PoseConverter c;
  tracker::TrackResult r = test::result_with(kLookingIntoCamera);
  r.frame_width = 640;
  r.frame_height = 480;
  auto rec = osf::encode(r, c.convert(r), 0, 0, face_shape().points(r.blendshapes));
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


// OpenSee.cs reads the record: size, fields, and 3D points in OSF's model frame with their depth.
TEST(Osf, ReadByOpenSeeCs) {
  auto rec = osf::encode(test::golden_result(), golden_pose(), test::kGoldenUnixTime, 7,
                         face_shape().points(golden_pose().blendshapes));
  auto faces = recv::opensee_read(as_vec(rec));
  ASSERT_EQ(faces.size(), 1u);
  const recv::OpenSeeData& d = faces[0];
  EXPECT_EQ(d.id, 7);
  EXPECT_DOUBLE_EQ(d.time, test::kGoldenUnixTime);
  EXPECT_EQ(d.width, 640.f);
  EXPECT_TRUE(d.got_3d_points);
  // OpenSee.cs's 3D points (Unity: x = subject's right, y up, z into the face after readVector3):
  // nose tip at 0, the outer eye corners ±, the eyes behind the nose tip, the jaw corners further
  // behind — real depth, not one plane.
  const auto& p = d.points3d;
  EXPECT_NEAR(p[30].x, 0, 1e-6);
  EXPECT_NEAR(p[30].y, 0, 1e-6);
  EXPECT_NEAR(p[30].z, 0, 1e-6);
  EXPECT_GT(p[36].x, 0.2);
  EXPECT_LT(p[45].x, -0.2);
  EXPECT_GT(p[36].y, 0.15);  // the eyes above the nose tip
  EXPECT_LT(p[8].y, -0.5);   // the chin below (jaw open 0.47 in the golden result)
  EXPECT_GT(p[36].z, 0.15);  // behind the nose tip
  EXPECT_GT(p[0].z, p[36].z + 0.2);
  // Close to OSF's own base model (tracker.py face_3d, z sent negated): eye corner, jaw corner.
  EXPECT_NEAR(p[36].x, 0.3159, 0.05);
  EXPECT_NEAR(p[36].z, 0.2851, 0.06);
  EXPECT_NEAR(p[0].x, 0.4552, 0.08);
  EXPECT_NEAR(p[0].z, 0.7644, 0.15);
  // The eyeballs behind the pupils.
  EXPECT_GT(p[68].z, p[66].z + 0.03);
  EXPECT_GT(p[69].z, p[67].z + 0.03);
  EXPECT_NEAR(d.features[12], 24 / 51.0, 1e-6);  // mouth_open
}

// A 640×480 result with head rotation `q`, and its record as OpenSee.cs reads it (pose: `pose`,
// or the converted one).
tracker::TrackResult result_640(const Quat& q) {
  tracker::TrackResult r = test::result_with(q);
  r.frame_width = 640;
  r.frame_height = 480;
  return r;
}
std::vector<recv::OpenSeeData> opensee_of(const tracker::TrackResult& r, const HeadPose& pose) {
  return recv::opensee_read(as_vec(osf::encode(r, pose, 0, 0, face_shape().points(pose.blendshapes))));
}

// Straight gaze (eyeLook* 0) reads as straight ahead in OpenSee.cs; a look to the subject's left
// turns both eyes the same way (until issue 33 the shapes are 0 and the gaze stays straight).
TEST(Osf, GazeFromTheEyeLookShapes) {
  tracker::TrackResult r = result_640(kLookingIntoCamera);
  PoseConverter c;
  HeadPose pose = c.convert(r);
  auto straight = opensee_of(r, pose);
  ASSERT_EQ(straight.size(), 1u);
  // LookRotation(d)·180°x·180°z is the identity exactly when d = (0, 0, −1).
  EXPECT_NEAR(straight[0].right_gaze_dir.z, -1, 1e-9);
  EXPECT_NEAR(straight[0].left_gaze_dir.z, -1, 1e-9);
  pose.blendshapes[size_t(tracker::arkit_index("eyeLookInRight"))] = 1;   // right eye toward the nose
  pose.blendshapes[size_t(tracker::arkit_index("eyeLookOutLeft"))] = 1;  // left eye outward
  auto left = opensee_of(r, pose);
  ASSERT_EQ(left.size(), 1u);
  // swapX makes +x the subject's left: both eyes turn 30° toward +x.
  EXPECT_NEAR(left[0].right_gaze_dir.x, std::sin(30 * M_PI / 180), 1e-6);
  EXPECT_NEAR(left[0].left_gaze_dir.x, std::sin(30 * M_PI / 180), 1e-6);
}

// What OpenSee.cs derives from the pose (its `rotation`): each single-axis head motion moves one
// of its angles by the motion's size (the receiver's Unity convention; facet reproduces what
// OpenSeeFace's own solvePnP sends for the same head).
TEST(Osf, OpenSeeCsRotationFollowsEachHeadAxis) {
  auto rotation = [](const Quat& q) {
    tracker::TrackResult r = result_640(q);
    PoseConverter c;
    auto d = opensee_of(r, c.convert(r));
    EXPECT_EQ(d.size(), 1u);
    return d.empty() ? recv::V3{} : d[0].rotation;
  };
  auto wrap = [](double a) { return std::remainder(a, 360.0); };
  const recv::V3 n = rotation(kLookingIntoCamera);
  const recv::V3 left = rotation(test::turned_left(20)), up = rotation(test::chin_up(10)),
                 tilt = rotation(test::tilted_left(10));
  auto delta = [&](const recv::V3& v) { return recv::V3{wrap(v.x - n.x), wrap(v.y - n.y), wrap(v.z - n.z)}; };
  const recv::V3 dl = delta(left), du = delta(up), dt = delta(tilt);
  EXPECT_NEAR(std::fabs(dl.y), 20, 0.5) << dl.x << " " << dl.y << " " << dl.z;
  EXPECT_NEAR(dl.x, 0, 0.5);
  EXPECT_NEAR(dl.z, 0, 0.5);
  EXPECT_NEAR(std::fabs(du.x), 10, 0.5) << du.x << " " << du.y << " " << du.z;
  EXPECT_NEAR(du.y, 0, 0.5);
  EXPECT_NEAR(std::fabs(dt.z), 10, 0.5) << dt.x << " " << dt.y << " " << dt.z;
  EXPECT_NEAR(dt.x, 0, 0.5);
  std::printf("OpenSee.cs rotation: neutral (%.2f, %.2f, %.2f); turn left 20 -> dy %.2f; chin up 10 -> dx %.2f; "
              "tilt left 10 -> dz %.2f\n", n.x, n.y, n.z, dl.y, du.x, dt.z);
}

// ─── VMC ───

TEST(Vmc, BundlesFitAndMatchGolden) {
  auto bundles = vmc::encode(test::golden_result(), golden_pose(), vmc::Options{}, kGoldenVmcTime);
  ASSERT_GE(bundles.size(), 2u);
  for (size_t k = 0; k < bundles.size(); ++k) {
    EXPECT_LE(bundles[k].size(), vmc::kMaxBundleBytes);
    EXPECT_EQ(bundles[k], test::read_golden("vmc_" + std::to_string(k) + ".bin")) << k;
  }
  EXPECT_TRUE(test::read_golden("vmc_" + std::to_string(bundles.size()) + ".bin").empty());
}

TEST(Vmc, LibloParsesEveryMessage) {
  auto msgs = liblo_parse(vmc::encode(test::golden_result(), golden_pose(), vmc::Options{}, kGoldenVmcTime));
  ASSERT_EQ(msgs.size(), 2u + 3u + 52u + 1u);  // one name set by default: Perfect Sync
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
  EXPECT_EQ(blend.size(), 52u);
  EXPECT_NEAR(blend.at("JawOpen"), 24 / 51.0, 1e-6);
  EXPECT_NEAR(blend.at("EyeBlinkLeft"), 8 / 51.0, 1e-6);
  EXPECT_NEAR(blend.at("TongueOut"), 0, 1e-6);
  EXPECT_EQ(blend.count("Blink_L"), 0u);
  // The bones carry the rest positions a receiver applies (Neck 0.10 m, Head 0.08 m up).
  EXPECT_NEAR(msgs[3].f[1], 0.10, 1e-6);
  EXPECT_NEAR(msgs[4].f[1], 0.08, 1e-6);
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
  auto msgs = liblo_parse(vmc::encode(r, golden_pose(), vmc::Options{}, kGoldenVmcTime));
  ASSERT_EQ(msgs.size(), 2u);
  EXPECT_EQ(msgs[0].i[3], 0);
}

TEST(Vmc, RealUdpOnLoopbackParsedByLiblo) {
  test::LoopbackReceiver rx;
  auto s = create_sink("vmc", {{"port", rx.port()}});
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


// EVMC4U applies bone positions by default (ExternalReceiver.BoneSynchronizeSingle sets
// localPosition): with facet's rest positions the head stays above the chest; with the zeros
// facet used to send, the same receiver collapses it into the chest.
TEST(Vmc, Evmc4uBoneApplicationKeepsTheHeadAboveTheChest) {
  auto msgs = liblo_parse(vmc::encode(test::golden_result(), golden_pose(), vmc::Options{}, kGoldenVmcTime));
  recv::Avatar avatar;
  recv::Evmc4u rx;
  for (const auto& m : msgs) rx.process(m, avatar);
  ASSERT_EQ(rx.bone_table.count("Neck"), 1u);
  ASSERT_EQ(rx.bone_table.count("Head"), 1u);
  rx.synchronize(avatar);
  const recv::V3 chest = avatar.world_position("UpperChest"), neck = avatar.world_position("Neck"),
                 head = avatar.world_position("Head");
  EXPECT_GT(neck.y, chest.y + 0.05) << "neck " << neck.y << " chest " << chest.y;
  EXPECT_GT(head.y, neck.y + 0.04) << "head " << head.y << " neck " << neck.y;
  // The head turned (yaw 20°, pitch 10°): the rotation arrived with the position.
  const recv::Q4 hq = avatar.world_rotation("Head");
  EXPECT_LT(std::fabs(hq.w), 0.999);
  EXPECT_EQ(rx.available, 1);
  EXPECT_EQ(rx.tracking, 1);
  // The decoder's own control: zero positions (the old bytes) put the head at the chest.
  recv::Avatar old_avatar;
  recv::Evmc4u old_rx = rx;
  old_rx.bone_table["Neck"].first = {0, 0, 0};
  old_rx.bone_table["Head"].first = {0, 0, 0};
  old_rx.synchronize(old_avatar);
  EXPECT_NEAR(old_avatar.world_position("Head").y, old_avatar.world_position("UpperChest").y, 1e-9);
}

// One name set per receiver type: a Perfect Sync avatar (which has the VRM presets too, as VRoid
// exports do) gets each blink once by default; an avatar without Perfect Sync uses "vrm0".
TEST(Vmc, OneBlendshapeNameSetByDefault) {
  auto clips_of = [](vmc::NameSet set) {
    vmc::Options o;
    o.blendshapes = set;
    recv::Avatar a;
    for (const char* c : {"blink", "blink_l", "blink_r", "a", "i", "u", "e", "o", "joy", "angry", "sorrow", "fun"})
      a.clips[c] = -1;
    for (int i = 0; i < tracker::kNumBlendshapes; ++i) a.clips[recv::lower(vmc::perfect_sync_name(i))] = -1;
    recv::Evmc4u rx;
    for (const auto& m : liblo_parse(vmc::encode(test::golden_result(), golden_pose(), o, kGoldenVmcTime)))
      rx.process(m, a);
    EXPECT_EQ(rx.applies, 1);
    int set_clips = 0;
    for (const auto& [k, v] : a.clips) set_clips += v >= 0;
    return std::make_pair(set_clips, a);
  };
  auto [ps, ps_avatar] = clips_of(vmc::NameSet::kPerfectSync);
  EXPECT_EQ(ps, 52);
  EXPECT_LT(ps_avatar.clips.at("blink"), 0) << "Blink set on top of EyeBlinkLeft/Right";
  EXPECT_NEAR(ps_avatar.clips.at("eyeblinkleft"), 8 / 51.0, 1e-6);
  auto [v0, v0_avatar] = clips_of(vmc::NameSet::kVrm0);
  EXPECT_EQ(v0, 12);
  EXPECT_LT(v0_avatar.clips.at("eyeblinkleft"), 0);
  EXPECT_NEAR(v0_avatar.clips.at("blink_l"), 8 / 51.0, 1e-6);
  auto [both, both_avatar] = clips_of(vmc::NameSet::kBoth);
  EXPECT_EQ(both, 64);
  // The option by name.
  for (auto [name, count] : {std::pair{"perfect_sync", 52u}, {"vrm0", 12u}, {"both", 64u}}) {
    test::LoopbackReceiver udp;
    auto s = create_sink("vmc", {{"port", udp.port()}, {"blendshapes", name}});
    ASSERT_TRUE(s) << s.error().message;
    ASSERT_TRUE((*s)->open());
    ASSERT_TRUE((*s)->publish(test::golden_result(), nullptr));
    std::vector<std::vector<uint8_t>> got;
    for (auto d = udp.receive(); !d.empty() && got.size() < 8; d = udp.receive(200)) got.push_back(d);
    size_t n = 0;
    for (const auto& m : liblo_parse(got)) n += m.path == "/VMC/Ext/Blend/Val";
    EXPECT_EQ(n, count) << name;
  }
}

// /VMC/Ext/T is relative to the sink's first result and wraps, so a float32 keeps ~2 ms steps
// after any uptime (the capture clock of a device up for 30 days here).
TEST(Vmc, RelativeTimeKeepsItsResolution) {
  const int64_t frame_ns = 16'666'667;  // 60 fps
  for (int64_t base : {int64_t(0), int64_t(30) * 86400 * 1'000'000'000, int64_t(16383'990'000'000)}) {
    for (int k = 0; k < 5; ++k) {
      const float a = vmc::relative_time_s(base + k * frame_ns), b = vmc::relative_time_s(base + (k + 1) * frame_ns);
      const double step = double(b) - double(a);
      if (step < 0) {  // the wrap: back near 0
        EXPECT_LT(b, 0.1f);
        continue;
      }
      EXPECT_NEAR(step, 1.0 / 60, 0.002) << base << " " << k;
    }
  }
  EXPECT_LT(vmc::relative_time_s(int64_t(30) * 86400 * 1'000'000'000), float(vmc::kTimeWrapS));
  // The sink: the first result is 0, the next 1/60 s later whatever the capture clock reads.
  test::LoopbackReceiver udp;
  auto s = create_sink("vmc", {{"port", udp.port()}});
  ASSERT_TRUE(s && (*s)->open());
  tracker::TrackResult r = test::golden_result();
  r.capture_ns = int64_t(40) * 86400 * 1'000'000'000;
  std::vector<float> t;
  for (int k = 0; k < 2; ++k) {
    ASSERT_TRUE((*s)->publish(r, nullptr));
    r.capture_ns += frame_ns;
    std::vector<std::vector<uint8_t>> got;
    for (auto d = udp.receive(); !d.empty() && got.size() < 8; d = udp.receive(200)) got.push_back(d);
    for (const auto& m : liblo_parse(got))
      if (m.path == "/VMC/Ext/T") t.push_back(m.f[0]);
  }
  ASSERT_EQ(t.size(), 2u);
  EXPECT_EQ(t[0], 0.0f);
  EXPECT_NEAR(t[1], 1.0 / 60, 1e-6);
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


// VMagicMirror's parser on facet's text: every ARKit shape, the head rotation as Unity's Euler.
TEST(Ifm, ReadByVMagicMirror) {
  const std::string v1 = ifm::encode(golden_pose(), false);
  recv::IfmFrame f = recv::vmagicmirror_parse(v1);
  ASSERT_TRUE(f.valid);
  EXPECT_EQ(f.blendshapes.size(), 52u);
  EXPECT_NEAR(f.blendshapes.at("jawOpen"), 0.47, 1e-6);
  EXPECT_NEAR(f.blendshapes.at("eyeBlink_L"), 0.16, 1e-6);
  EXPECT_NEAR(f.blendshapes.at("mouthSmile_R"), std::round(44 / 51.0 * 100) / 100, 1e-6);
  ASSERT_TRUE(f.has_head);
  ASSERT_TRUE(f.has_position);
  EXPECT_NEAR(f.head_euler.x, -10, 1e-3);
  EXPECT_NEAR(f.head_euler.y, 20, 1e-3);
  EXPECT_NEAR(f.position.z, -0.612, 1e-5);
  // v2 ('&') is not VMagicMirror's: its parser finds no shape in it.
  EXPECT_TRUE(recv::vmagicmirror_parse(ifm::encode(golden_pose(), true)).blendshapes.empty());
  // Each single head motion becomes a rotation about one Unity axis (Quaternion.Euler).
  PoseConverter c;
  auto axis_of = [&](const Quat& q) {
    recv::IfmFrame g = recv::vmagicmirror_parse(ifm::encode(c.convert(test::result_with(q)), false));
    return g.head_rotation;
  };
  recv::Q4 l = axis_of(test::turned_left(20));
  EXPECT_NEAR(l.y, std::sin(10 * M_PI / 180), 1e-6);  // +20° about Unity +Y
  EXPECT_NEAR(l.x, 0, 1e-6);
  recv::Q4 u = axis_of(test::chin_up(10));
  EXPECT_NEAR(u.x, -std::sin(5 * M_PI / 180), 1e-6);  // −10° about Unity +X
  recv::Q4 t = axis_of(test::tilted_left(10));
  EXPECT_NEAR(t.z, -std::sin(5 * M_PI / 180), 1e-6);  // −10° about Unity +Z
  EXPECT_NEAR(t.y, 0, 1e-6);
}

// With a fixed host the sink streams at once and opens no listener, so a receiver on the same
// machine may hold the handshake port; the handshake listener on a port in use fails to open.
TEST(Ifm, FixedHostNeedsNoListenerAndABusyPortFailsOpen) {
  test::LoopbackReceiver busy;  // holds a port, as VMagicMirror holds 49983
  test::LoopbackReceiver receiver;
  auto fixed = create_sink("ifm", {{"host", "127.0.0.1"}, {"port", receiver.port()}, {"listen_port", busy.port()}});
  ASSERT_TRUE(fixed);
  ASSERT_TRUE((*fixed)->open());
  ASSERT_TRUE((*fixed)->publish(test::golden_result(), nullptr));
  auto got = receiver.receive();
  ASSERT_FALSE(got.empty());
  EXPECT_TRUE(recv::vmagicmirror_parse(std::string(got.begin(), got.end())).has_head);
  auto listening = create_sink("ifm", {{"bind", "127.0.0.1"}, {"listen_port", busy.port()}});
  ASSERT_TRUE(listening);
  auto r = (*listening)->open();
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, EADDRINUSE);
  EXPECT_NE(r.error().message.find("sinks.ifm.host"), std::string::npos) << r.error().message;
}

// A host without a route is a start failure (facetd retries it) naming the host; in a network
// namespace of its own (no routes) every address but loopback is unreachable.
TEST(NetSink, NoRouteToTheHostFailsOpen) {
  int pipefd[2];
  ASSERT_EQ(pipe(pipefd), 0);
  pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    close(pipefd[0]);
    std::string msg;
    if (unshare(CLONE_NEWUSER | CLONE_NEWNET) != 0 && unshare(CLONE_NEWNET) != 0) {
      msg = "skip: no network namespace: " + std::string(std::strerror(errno));
    } else {
      auto s = create_sink("opentrack", {{"host", "10.1.2.3"}, {"port", 4242}});
      if (!s) {
        msg = "create: " + s.error().message;
      } else {
        auto r = (*s)->open();
        msg = r ? "opened" : std::to_string(r.error().code) + " " + r.error().message;
      }
    }
    (void)!write(pipefd[1], msg.data(), msg.size());
    _exit(0);
  }
  close(pipefd[1]);
  std::string got;
  char buf[512];
  for (ssize_t n; (n = read(pipefd[0], buf, sizeof buf)) > 0;) got.append(buf, size_t(n));
  close(pipefd[0]);
  int status = 0;
  waitpid(pid, &status, 0);
  if (got.rfind("skip:", 0) == 0) GTEST_SKIP() << got;
  EXPECT_EQ(got.rfind(std::to_string(ENETUNREACH) + " ", 0), 0u) << got;
  EXPECT_NE(got.find("sinks.opentrack: 10.1.2.3:4242: no route"), std::string::npos) << got;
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
      {"vmc", {{"perfect_sync", true}}, "sinks.vmc.perfect_sync: unknown field"},
      {"vmc", {{"blendshapes", "arkit"}}, "sinks.vmc.blendshapes:"},
      {"vmc", {{"head_length_m", -0.1}}, "sinks.vmc.head_length_m: -0.1 is out of range"},
      {"ifm", {{"v2", "yes"}}, "sinks.ifm.v2: expected true or false"},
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
