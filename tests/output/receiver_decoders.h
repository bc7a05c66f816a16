#pragma once
// Test-only decoders that read facet's datagrams the way the receivers read them. Each is written
// from the receiver's own source (read, not copied; the file and function are named at each one)
// and shares no code with output/net/: OSC bytes go through liblo, the other formats are parsed
// here from the bytes.
//
//   EVMC4U (gpsnmeajp/EasyVirtualMotionCaptureForUnity, EVMC4U/ExternalReceiver.cs):
//     ProcessMessage caches /VMC/Ext/Bone/Pos per HumanBodyBones name; BoneSynchronizeSingle
//     then sets localPosition (BonePositionSynchronize, default true) and localRotation;
//     /VMC/Ext/Root/Pos sets the model root's localPosition/localRotation; SetBlend lower-cases the
//     name, looks it up among the avatar's clips and falls back to the VRM 0 ↔ 1 alias table.
//   VMagicMirror (malaybaku/VMagicMirror, iFacialMocapReceiver.cs,
//     DeserializeMessageWithLessGcAlloc): spaces removed, exactly one '='; each blendshape section
//     ends at '|', the name is what precedes the first '-', the value an integer × 0.01; a "head#"
//     section with more than 5 numbers gives rotation (rx, ry, rz) and position, applied as
//     Quaternion.Euler(rx, ry, rz) (ApplyDeserializeResult); the eye rotations are not read.
//   OpenSeeFace (emilianavt/OpenSeeFace, Unity/OpenSee.cs, OpenSeeData.readFromPacket): packet
//     size a multiple of 1785; readVector3 = (x, −y, z); rotation = rawEuler with z − 90 and
//     −(x + 180); translation = (−y, x, −z); 68 points, 70 3D points, gaze = LookRotation of
//     swapX(pupil) − swapX(eyeball centre) · 180° about x · 180° about z; 14 features.
//   opentrack (opentrack/opentrack, tracker-udp/ftnoir_tracker_udp.cpp, FTNoIR_Tracker::run): each
//     datagram read into double[6] (x, y, z, yaw, pitch, roll), the pose kept only if no value is
//     NaN; data() adds the user's 0/±90/180 offsets (0 here).

#include <lo/lo.h>

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "test_data.h"

namespace facet::test::receivers {

// ─── Unity math (left-handed, quaternion x y z w), as the receivers compute it ───

struct V3 {
  double x = 0, y = 0, z = 0;
};
struct Q4 {
  double x = 0, y = 0, z = 0, w = 1;
};
inline Q4 mul(const Q4& a, const Q4& b) {
  return {a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y, a.w * b.y - a.x * b.z + a.y * b.w + a.z * b.x,
          a.w * b.z + a.x * b.y - a.y * b.x + a.z * b.w, a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z};
}
inline V3 rotate(const Q4& q, const V3& v) {
  // q · (v, 0) · q*
  const Q4 p{v.x, v.y, v.z, 0}, c{-q.x, -q.y, -q.z, q.w};
  const Q4 r = mul(mul(q, p), c);
  return {r.x, r.y, r.z};
}
inline Q4 angle_axis(double deg, const V3& axis) {
  const double h = deg * M_PI / 360, s = std::sin(h);
  return {axis.x * s, axis.y * s, axis.z * s, std::cos(h)};
}
// UnityEngine.Quaternion.Euler(x, y, z): rotations about z, then x, then y (q = qy · qx · qz).
inline Q4 unity_euler(double x, double y, double z) {
  return mul(angle_axis(y, {0, 1, 0}), mul(angle_axis(x, {1, 0, 0}), angle_axis(z, {0, 0, 1})));
}

// ─── OSC through liblo (an independent parser) ───

struct OscMessage {
  std::string path, types;
  std::vector<std::string> s;
  std::vector<float> f;
  std::vector<int> i;
};

inline int collect_osc(const char* path, const char* types, lo_arg** argv, int argc, lo_message, void* user) {
  auto* out = static_cast<std::vector<OscMessage>*>(user);
  OscMessage m{path, types, {}, {}, {}};
  // OSC arguments are 4-byte aligned; lo_arg wants 8: read the bytes, not the union's members.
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

// Dispatches datagrams through a liblo server (a UNIX-socket server: no network port) and returns
// the messages in order.
inline std::vector<OscMessage> liblo_parse(const std::vector<std::vector<uint8_t>>& datagrams) {
  std::string sock = test::scratch_dir("liblo") + "/s";
  lo_server s = lo_server_new_with_proto(sock.c_str(), LO_UNIX, nullptr);
  EXPECT_NE(s, nullptr);
  std::vector<OscMessage> out;
  if (!s) return out;
  lo_server_add_method(s, nullptr, nullptr, collect_osc, &out);
  for (auto d : datagrams) {
    int n = lo_server_dispatch_data(s, d.data(), d.size());
    EXPECT_GT(n, 0) << "liblo refused a bundle of " << d.size() << " bytes";
  }
  lo_server_free(s);
  return out;
}

// ─── EVMC4U ───

// A humanoid avatar as Unity holds it: each bone's parent and rest local position (metres). The
// proportions are those of a ~1.6 m VRM (hips at 0.9 m); a VRM's rest rotations are identity.
struct Avatar {
  struct Bone {
    std::string parent;
    V3 local_position;
    Q4 local_rotation;
  };
  std::map<std::string, Bone> bones{
      {"Hips", {"", {0, 0.90, 0}, {}}},          {"Spine", {"Hips", {0, 0.08, 0}, {}}},
      {"Chest", {"Spine", {0, 0.10, 0}, {}}},    {"UpperChest", {"Chest", {0, 0.12, 0}, {}}},
      {"Neck", {"UpperChest", {0, 0.11, 0}, {}}}, {"Head", {"Neck", {0, 0.07, 0}, {}}},
  };
  V3 root_position;
  Q4 root_rotation;
  // Clip names, lower-cased as ExternalReceiver's table holds them.
  std::map<std::string, float> clips;

  V3 world_position(const std::string& name) const {
    const Bone& b = bones.at(name);
    if (b.parent.empty()) {
      V3 p = rotate(root_rotation, b.local_position);
      return {root_position.x + p.x, root_position.y + p.y, root_position.z + p.z};
    }
    const V3 pp = world_position(b.parent);
    const V3 d = rotate(world_rotation(b.parent), b.local_position);
    return {pp.x + d.x, pp.y + d.y, pp.z + d.z};
  }
  Q4 world_rotation(const std::string& name) const {
    const Bone& b = bones.at(name);
    return b.parent.empty() ? mul(root_rotation, b.local_rotation) : mul(world_rotation(b.parent), b.local_rotation);
  }
};

inline std::string lower(std::string s) {
  for (char& c : s) c = char(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// ExternalReceiver.ProcessMessage + BoneSynchronizeByTable, for the messages facet sends.
struct Evmc4u {
  bool bone_position_synchronize = true;  // ExternalReceiver's default
  int available = -1;
  int tracking = -1;
  float remote_time = -1;
  std::map<std::string, std::pair<V3, Q4>> bone_table;  // HumanBodyBonesPositionTable/RotationTable
  std::map<std::string, float> pending;                 // BlendShapeToValueDictionary
  int applies = 0;

  void process(const OscMessage& m, Avatar& a) {
    if (m.path == "/VMC/Ext/OK" && !m.i.empty()) {
      available = m.i[0];
      if (m.i.size() >= 4) tracking = m.i[3];
    } else if (m.path == "/VMC/Ext/T" && !m.f.empty()) {
      remote_time = m.f[0];
    } else if (m.path == "/VMC/Ext/Root/Pos" && m.s.size() == 1 && m.f.size() >= 7) {
      a.root_position = {m.f[0], m.f[1], m.f[2]};  // RootPositionSynchronize (default true)
      a.root_rotation = {m.f[3], m.f[4], m.f[5], m.f[6]};
    } else if (m.path == "/VMC/Ext/Bone/Pos" && m.s.size() == 1 && m.f.size() >= 7) {
      if (a.bones.count(m.s[0]))  // HumanBodyBonesTryParse: only HumanBodyBones names
        bone_table[m.s[0]] = {{m.f[0], m.f[1], m.f[2]}, {m.f[3], m.f[4], m.f[5], m.f[6]}};
    } else if (m.path == "/VMC/Ext/Blend/Val" && m.s.size() == 1 && m.f.size() == 1) {
      std::string k = lower(m.s[0]);
      if (!a.clips.count(k)) {  // the VRM 1.x → 0.x fallback of SetBlend
        static const std::map<std::string, std::string> alias{
            {"happy", "joy"}, {"sad", "sorrow"}, {"relaxed", "fun"}, {"aa", "a"},           {"ih", "i"},
            {"ou", "u"},      {"ee", "e"},       {"oh", "o"},        {"blinkleft", "blink_l"}, {"blinkright", "blink_r"}};
        auto it = alias.find(k);
        if (it != alias.end()) k = it->second;
      }
      if (a.clips.count(k)) pending[k] = m.f[0];
    } else if (m.path == "/VMC/Ext/Blend/Apply") {
      for (const auto& [k, v] : pending) a.clips[k] = v;
      ++applies;
    }
  }
  // BoneSynchronizeSingle for every cached bone.
  void synchronize(Avatar& a) const {
    for (const auto& [name, pr] : bone_table) {
      if (bone_position_synchronize) a.bones[name].local_position = pr.first;
      a.bones[name].local_rotation = pr.second;
    }
  }
};

// ─── VMagicMirror's iFacialMocap parser ───

struct IfmFrame {
  bool valid = false;  // exactly one '=' and something after it
  std::map<std::string, float> blendshapes;
  bool has_head = false, has_position = false;
  V3 head_euler, position;
  Q4 head_rotation;  // Quaternion.Euler(head_euler)
};

inline IfmFrame vmagicmirror_parse(const std::string& msg) {
  IfmFrame f;
  std::string sb;
  for (char c : msg)
    if (c != ' ') sb += c;
  size_t eq = sb.find('=');
  if (eq == std::string::npos || sb.find('=', eq + 1) != std::string::npos || eq == sb.size() - 1) return f;
  f.valid = true;
  size_t start = 0;
  for (size_t i = 0; i < eq; ++i) {
    if (sb[i] != '|') continue;
    const std::string section = sb.substr(start, i - start);
    start = i + 1;
    const size_t dash = section.find('-');
    if (dash == std::string::npos) continue;
    try {
      size_t used = 0;
      const int v = std::stoi(section.substr(dash + 1), &used);
      if (used == section.size() - dash - 1) f.blendshapes[section.substr(0, dash)] = float(v) * 0.01f;
    } catch (...) {
    }
  }
  start = eq + 1;
  for (size_t i = eq + 1; i < sb.size(); ++i) {
    if (sb[i] != '|') continue;
    const std::string section = sb.substr(start, i - start);
    start = i + 1;
    if (section.rfind("head#", 0) != 0) continue;
    std::vector<double> v;
    size_t p = 5;
    while (p <= section.size()) {
      size_t c = section.find(',', p);
      if (c == std::string::npos) c = section.size();
      v.push_back(std::stod(section.substr(p, c - p)));
      p = c + 1;
    }
    if (v.size() > 5) {
      f.has_head = f.has_position = true;
      f.head_euler = {v[0], v[1], v[2]};
      f.position = {v[3], v[4], v[5]};
    } else if (v.size() > 2) {
      f.has_head = true;
      f.head_euler = {v[0], v[1], v[2]};
    }
  }
  f.head_rotation = unity_euler(f.head_euler.x, f.head_euler.y, f.head_euler.z);
  return f;
}

// ─── OpenSee.cs ───

struct OpenSeeData {
  double time = 0;
  int id = 0;
  float width = 0, height = 0, right_eye_open = 0, left_eye_open = 0;
  bool got_3d_points = false;
  float fit_error = 0;
  Q4 raw_quaternion;
  V3 raw_euler, rotation, translation;
  std::array<float, 68> confidence{};
  std::array<V3, 68> points{};
  std::array<V3, 70> points3d{};
  V3 right_gaze_dir, left_gaze_dir;  // LookRotation's forward, before the two 180° turns
  std::array<float, 14> features{};
};

inline constexpr size_t kOpenSeePacketFrameSize =
    8 + 4 + 2 * 4 + 2 * 4 + 1 + 4 + 3 * 4 + 3 * 4 + 4 * 4 + 4 * 68 + 4 * 2 * 68 + 4 * 3 * 70 + 4 * 14;

// C#'s % keeps the dividend's sign.
inline double cs_mod(double a, double b) { return std::fmod(a, b); }

inline std::vector<OpenSeeData> opensee_read(const std::vector<uint8_t>& b) {
  std::vector<OpenSeeData> out;
  if (b.empty() || b.size() % kOpenSeePacketFrameSize != 0) return out;  // performReception drops it
  for (size_t o = 0; o < b.size(); o += kOpenSeePacketFrameSize) {
    size_t p = o;
    auto f32 = [&] {
      float v;
      std::memcpy(&v, &b[p], 4);
      p += 4;
      return double(v);
    };
    auto vec3 = [&] {  // readVector3
      double x = f32(), y = f32(), z = f32();
      return V3{x, -y, z};
    };
    OpenSeeData d;
    std::memcpy(&d.time, &b[p], 8);
    p += 8;
    std::memcpy(&d.id, &b[p], 4);
    p += 4;
    d.width = float(f32());
    d.height = float(f32());
    d.right_eye_open = float(f32());
    d.left_eye_open = float(f32());
    d.got_3d_points = b[p++] != 0;
    d.fit_error = float(f32());
    d.raw_quaternion.x = f32();
    d.raw_quaternion.y = f32();
    d.raw_quaternion.z = f32();
    d.raw_quaternion.w = f32();
    d.raw_euler = vec3();
    d.rotation = d.raw_euler;
    d.rotation.z = cs_mod(d.rotation.z - 90, 360);
    d.rotation.x = -cs_mod(d.rotation.x + 180, 360);
    const double x = f32(), y = f32(), z = f32();
    d.translation = {-y, x, -z};
    for (auto& c : d.confidence) c = float(f32());
    for (auto& pt : d.points) {
      double px = f32(), py = f32();
      pt = {px, py, 0};
    }
    for (auto& pt : d.points3d) pt = vec3();
    auto swap_x = [](V3 v) {
      v.x = -v.x;
      return v;
    };
    auto dir = [&](int pupil, int centre) {
      V3 a = swap_x(d.points3d[size_t(pupil)]), c = swap_x(d.points3d[size_t(centre)]);
      V3 v{a.x - c.x, a.y - c.y, a.z - c.z};
      double n = std::sqrt(v.x * v.x + v.y * v.y + v.z * v.z);
      return n > 0 ? V3{v.x / n, v.y / n, v.z / n} : V3{};
    };
    d.right_gaze_dir = dir(66, 68);
    d.left_gaze_dir = dir(67, 69);
    for (auto& f : d.features) f = float(f32());
    out.push_back(d);
  }
  return out;
}

// ─── opentrack ───

struct OpentrackPose {
  bool accepted = false;
  double v[6] = {0, 0, 0, 0, 0, 0};  // TX, TY, TZ (cm), Yaw, Pitch, Roll (degrees)
};

inline OpentrackPose opentrack_read(const std::vector<uint8_t>& d) {
  OpentrackPose p;
  double buf[6] = {0, 0, 0, 0, 0, 0};
  if (d.empty()) return p;
  std::memcpy(buf, d.data(), std::min(d.size(), sizeof buf));  // readDatagram(…, sizeof(double[6]))
  for (double x : buf)
    if (std::isnan(x)) return p;
  p.accepted = true;
  std::memcpy(p.v, buf, sizeof buf);
  return p;
}

}  // namespace facet::test::receivers
