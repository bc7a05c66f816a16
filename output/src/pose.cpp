#include "facet/output/pose.h"

#include <cmath>
#include <string>

namespace facet::output {

Quat operator*(const Quat& a, const Quat& b) {
  return {a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z,
          a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y,
          a.w * b.y - a.x * b.z + a.y * b.w + a.z * b.x,
          a.w * b.z + a.x * b.y - a.y * b.x + a.z * b.w};
}

Quat conjugate(const Quat& q) { return {q.w, -q.x, -q.y, -q.z}; }

Quat normalized(const Quat& q) {
  double n = std::sqrt(q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z);
  if (!(n > 1e-12) || !std::isfinite(n)) return {};
  return {q.w / n, q.x / n, q.y / n, q.z / n};
}

Vec3 rotate(const Quat& q, const Vec3& v) {
  Quat p = q * Quat{0, v.x, v.y, v.z} * conjugate(q);
  return {p.x, p.y, p.z};
}

Mat3 to_matrix(const Quat& q) {
  const double w = q.w, x = q.x, y = q.y, z = q.z;
  return {{{1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)},
           {2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)},
           {2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)}}};
}

Quat from_matrix(const Mat3& m) {
  // Shepperd's method: pick the largest of w, x, y, z to divide by.
  const double tr = m[0][0] + m[1][1] + m[2][2];
  Quat q;
  if (tr > m[0][0] && tr > m[1][1] && tr > m[2][2]) {
    double s = 2 * std::sqrt(1 + tr);
    q = {s / 4, (m[2][1] - m[1][2]) / s, (m[0][2] - m[2][0]) / s, (m[1][0] - m[0][1]) / s};
  } else if (m[0][0] > m[1][1] && m[0][0] > m[2][2]) {
    double s = 2 * std::sqrt(1 + m[0][0] - m[1][1] - m[2][2]);
    q = {(m[2][1] - m[1][2]) / s, s / 4, (m[0][1] + m[1][0]) / s, (m[0][2] + m[2][0]) / s};
  } else if (m[1][1] > m[2][2]) {
    double s = 2 * std::sqrt(1 + m[1][1] - m[0][0] - m[2][2]);
    q = {(m[0][2] - m[2][0]) / s, (m[0][1] + m[1][0]) / s, s / 4, (m[1][2] + m[2][1]) / s};
  } else {
    double s = 2 * std::sqrt(1 + m[2][2] - m[0][0] - m[1][1]);
    q = {(m[1][0] - m[0][1]) / s, (m[0][2] + m[2][0]) / s, (m[1][2] + m[2][1]) / s, s / 4};
  }
  q = normalized(q);
  if (q.w < 0) q = {-q.w, -q.x, -q.y, -q.z};
  return q;
}

Quat from_axis_angle(const Vec3& a, double angle) {
  double n = std::sqrt(a.x * a.x + a.y * a.y + a.z * a.z);
  if (!(n > 1e-15)) return {};
  double s = std::sin(angle / 2) / n;
  return {std::cos(angle / 2), a.x * s, a.y * s, a.z * s};
}

Vec3 to_rotation_vector(const Quat& q_in) {
  Quat q = normalized(q_in);
  if (q.w < 0) q = {-q.w, -q.x, -q.y, -q.z};  // shortest arc: angle in [0, π]
  double s = std::sqrt(q.x * q.x + q.y * q.y + q.z * q.z);
  if (s < 1e-12) return {2 * q.x, 2 * q.y, 2 * q.z};
  double angle = 2 * std::atan2(s, q.w);
  return {q.x / s * angle, q.y / s * angle, q.z / s * angle};
}

namespace {
constexpr double kRadToDeg = 180.0 / M_PI;
double clamp1(double v) { return v < -1 ? -1 : (v > 1 ? 1 : v); }
}  // namespace

EulerDeg to_euler_deg(const Quat& rel) {
  // R = Ry(a) · Rx(b) · Rz(c):  R12 = −sin b,  (R02, R22) ∝ (sin a, cos a),  (R10, R11) ∝ (sin c, cos c)
  Mat3 m = to_matrix(normalized(rel));
  double a = std::atan2(m[0][2], m[2][2]);
  double b = std::asin(clamp1(-m[1][2]));
  double c = std::atan2(m[1][0], m[1][1]);
  return {a * kRadToDeg, -b * kRadToDeg, -c * kRadToDeg};
}

Quat from_euler_deg(const EulerDeg& e) {
  Quat ry = from_axis_angle({0, 1, 0}, e.yaw / kRadToDeg);
  Quat rx = from_axis_angle({1, 0, 0}, -e.pitch / kRadToDeg);
  Quat rz = from_axis_angle({0, 0, 1}, -e.roll / kRadToDeg);
  return ry * rx * rz;
}

Quat mirror_rotation(const Quat& q) {
  // S·R·S with S = diag(−1, 1, 1): the rotation axis is reflected (x stays, y and z flip sign
  // for an axial vector).
  return {q.w, q.x, -q.y, -q.z};
}

int mirror_blendshape_index(int i) {
  static const std::array<int, tracker::kNumBlendshapes> table = [] {
    std::array<int, tracker::kNumBlendshapes> t{};
    for (int k = 0; k < tracker::kNumBlendshapes; ++k) {
      t[size_t(k)] = k;
      std::string n(tracker::kArkitNames[size_t(k)]);
      std::string other;
      if (n.size() > 4 && n.compare(n.size() - 4, 4, "Left") == 0)
        other = n.substr(0, n.size() - 4) + "Right";
      else if (n.size() > 5 && n.compare(n.size() - 5, 5, "Right") == 0)
        other = n.substr(0, n.size() - 5) + "Left";
      if (!other.empty()) {
        int j = tracker::arkit_index(other);
        if (j >= 0) t[size_t(k)] = j;
      }
    }
    return t;
  }();
  if (i < 0 || i >= tracker::kNumBlendshapes) return i;
  return table[size_t(i)];
}

void PoseConverter::recenter(const tracker::TrackResult& r) {
  const auto& q = r.rotation;
  ref_rotation_ = normalized(Quat{q[0], q[1], q[2], q[3]});
  ref_translation_.set(r);
  recenter_pending_ = false;
  ++recenter_count_;
}

HeadPose PoseConverter::convert(const tracker::TrackResult& r) {
  const bool tracking = r.state == tracker::TrackState::kTracking;
  if (tracking && recenter_pending_) recenter(r);
  if (tracking && !ref_translation_.has()) ref_translation_.set(r);
  const auto& qa = r.rotation;
  Quat cam = normalized(Quat{qa[0], qa[1], qa[2], qa[3]});
  HeadPose p;
  p.rotation = normalized(conjugate(ref_rotation_) * cam);
  if (p.rotation.w < 0) p.rotation = {-p.rotation.w, -p.rotation.x, -p.rotation.y, -p.rotation.z};
  Vec3 t{r.translation_mm[0], r.translation_mm[1], r.translation_mm[2]};
  const std::array<double, 3> d = ref_translation_.offset(r);  // zero without a neutral
  Vec3 off{d[0], d[1], d[2]};
  if (mirror_) {
    p.rotation = mirror_rotation(p.rotation);
    t.x = -t.x;
    off.x = -off.x;
  }
  p.euler = to_euler_deg(p.rotation);
  p.camera_rotation = normalized(kLookingIntoCamera * p.rotation);
  p.translation_mm = t;
  p.offset_mm = off;
  for (int i = 0; i < tracker::kNumBlendshapes; ++i) {
    int src = mirror_ ? mirror_blendshape_index(i) : i;
    float v = r.blendshapes[size_t(src)];
    p.blendshapes[size_t(i)] = std::isfinite(v) ? (v < 0 ? 0.f : (v > 1 ? 1.f : v)) : 0.f;
  }
  return p;
}

}  // namespace facet::output
