#include <time.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <optional>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "facet/hal/clock.h"
#include "facet/output/osf.h"
#include "net_sink.h"

namespace facet::output {
namespace osf {

const std::array<int, 68> kOsfToIbug = [] {
  std::array<int, 68> m{};
  for (int i = 0; i < 48; ++i) m[size_t(i)] = i;
  const int mouth[18] = {49, 50, 51, 52, 53, 55, 56, 57, 58, 59, 48, 61, 62, 63, 54, 65, 66, 67};
  for (int i = 0; i < 18; ++i) m[size_t(48 + i)] = mouth[i];
  m[66] = kPupilRight;
  m[67] = kPupilLeft;
  return m;
}();

namespace {

constexpr double kMmPerUnit = 90.0 / 0.6318;  // OSF model eye-corner span taken as 90 mm
constexpr double kNoseBelowEyes = 0.2983, kNoseInFront = 0.2851;  // OSF model units

class Writer {
 public:
  explicit Writer(Record& r) : r_(r) {}
  void f64(double v) { put(&v, 8); }
  void f32(double v) {
    float f = std::isfinite(v) ? float(v) : 0.0f;
    put(&f, 4);
  }
  void i32(int32_t v) { put(&v, 4); }
  void u8(uint8_t v) { put(&v, 1); }
  size_t pos() const { return pos_; }

 private:
  void put(const void* p, size_t n) {  // the host is little-endian (x86-64, aarch64)
    std::memcpy(&r_[pos_], p, n);
    pos_ += n;
  }
  Record& r_;
  size_t pos_ = 0;
};

// OpenSeeFace's matrix → quaternion (x, y, z, w), reproduced: the quaternion of mᵀ.
std::array<double, 4> osf_quaternion(const Mat3& m) {
  double t;
  std::array<double, 4> q;
  if (m[2][2] < 0) {
    if (m[0][0] > m[1][1]) {
      t = 1 + m[0][0] - m[1][1] - m[2][2];
      q = {t, m[0][1] + m[1][0], m[2][0] + m[0][2], m[1][2] - m[2][1]};
    } else {
      t = 1 - m[0][0] + m[1][1] - m[2][2];
      q = {m[0][1] + m[1][0], t, m[1][2] + m[2][1], m[2][0] - m[0][2]};
    }
  } else if (m[0][0] < -m[1][1]) {
    t = 1 - m[0][0] - m[1][1] + m[2][2];
    q = {m[2][0] + m[0][2], m[1][2] + m[2][1], t, m[0][1] - m[1][0]};
  } else {
    t = 1 + m[0][0] + m[1][1] + m[2][2];
    q = {m[1][2] - m[2][1], m[2][0] - m[0][2], m[0][1] - m[1][0], t};
  }
  double s = 0.5 / std::sqrt(t);
  for (auto& v : q) v *= s;
  return q;
}

Mat3 mul(const Mat3& a, const Mat3& b) {
  Mat3 c{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k) c[size_t(i)][size_t(j)] += a[size_t(i)][size_t(k)] * b[size_t(k)][size_t(j)];
  return c;
}

tracker::Point2f point(const tracker::TrackResult& r, int osf_index) {
  int k = kOsfToIbug[size_t(osf_index)];
  if (k >= 0) return r.landmarks[size_t(k)];
  // The tracked pupil (TrackResult::eyes, [0] right); when it was not seen, the eye's landmark centre.
  if (const tracker::EyeGaze& g = r.eyes[k == kPupilRight ? 0 : 1]; g.seen) return g.pupil;
  int first = k == kPupilRight ? 36 : 42;  // iBUG 36–41 right eye, 42–47 left eye
  tracker::Point2f p;
  for (int i = 0; i < 6; ++i) {
    p.x += r.landmarks[size_t(first + i)].x / 6.0f;
    p.y += r.landmarks[size_t(first + i)].y / 6.0f;
  }
  return p;
}

double shape(const HeadPose& p, const char* name) {
  return p.blendshapes[size_t(tracker::arkit_index(name))];
}
double clamp1(double v) { return std::clamp(v, -1.0, 1.0); }

}  // namespace

Vec3 mm_per_unit(const ModelLandmarks& n) {
  // normalize_pts3d's scales: the mean ratio of the sent spans to the base model's.
  const int a[3] = {0, 36, 42}, b[3] = {16, 39, 45};
  double sx = 0, sy = 0;
  for (int i = 0; i < 3; ++i) {
    sx += std::fabs(n[size_t(a[i])].x - n[size_t(b[i])].x) / kBaseWidths[i] / 3;
    sy += (n[size_t(27 + i)].y - n[size_t(28 + i)].y) / kBaseNoseSteps[i] / 3;
  }
  return {sx, sy, (sx + sy) / 2};
}

Points3D points_3d(const ModelLandmarks& lm, const Vec3& k,
                   const std::array<float, tracker::kNumBlendshapes>& bs) {
  auto w = [&](const char* n) { return double(bs[size_t(tracker::arkit_index(n))]); };
  const Vec3& nose = lm[30];
  // OSF model frame (x = subject's right, y up, z out of the face, nose tip at 0, OSF units),
  // then packed as facetracker.py does: (x, −y, −z).
  auto sent = [&](const Vec3& p) {
    return Vec3{-(p.x - nose.x) / k.x, -(p.y - nose.y) / k.y, -(p.z - nose.z) / k.z};
  };
  Points3D pts{};
  for (int i = 0; i < 66; ++i) pts[size_t(i)] = sent(lm[size_t(kOsfToIbug[size_t(i)])]);
  // Eyes: 66/68 right (iBUG 36–39), 67/69 left (42–45).
  auto eye = [&](int c0, int c1, double down, double up, double toward_left, double toward_right, Vec3* pupil,
                 Vec3* centre) {
    const Vec3 a = sent(lm[size_t(c0)]), b = sent(lm[size_t(c1)]);
    const double d = std::sqrt((a.x - b.x) * (a.x - b.x) + (a.y - b.y) * (a.y - b.y) + (a.z - b.z) * (a.z - b.z));
    const double r = 0.385 * d;
    *centre = {(a.x + b.x) / 2, (a.y + b.y) / 2, (a.z + b.z) / 2 + r};  // sent +z = into the face
    // Gaze (the iFacialMocap eye formula): pitch + = down, yaw + = toward the subject's left,
    // which is sent −x.
    const double pitch = 25.0 * (down - up) * M_PI / 180, yaw = 30.0 * (toward_left - toward_right) * M_PI / 180;
    *pupil = {centre->x - r * std::cos(pitch) * std::sin(yaw), centre->y + r * std::sin(pitch),
              centre->z - r * std::cos(pitch) * std::cos(yaw)};
  };
  eye(36, 39, w("eyeLookDownRight"), w("eyeLookUpRight"), w("eyeLookInRight"), w("eyeLookOutRight"), &pts[66], &pts[68]);
  eye(42, 45, w("eyeLookDownLeft"), w("eyeLookUpLeft"), w("eyeLookOutLeft"), w("eyeLookInLeft"), &pts[67], &pts[69]);
  return pts;
}

Record encode(const tracker::TrackResult& r, const HeadPose& pose, double unix_time, int face_id,
              const Points3D& points) {
  Record rec{};
  Writer w(rec);
  w.f64(unix_time);
  w.i32(face_id);
  w.f32(r.frame_width);
  w.f32(r.frame_height);
  w.f32(1.0 - shape(pose, "eyeBlinkRight"));
  w.f32(1.0 - shape(pose, "eyeBlinkLeft"));
  w.u8(r.state == tracker::TrackState::kTracking ? 1 : 0);
  w.f32(0.0);

  const Mat3 R = to_matrix(pose.camera_rotation);
  const Mat3 P{{{0, 1, 0}, {1, 0, 0}, {0, 0, 1}}};
  const Mat3 S{{{-1, 0, 0}, {0, 1, 0}, {0, 0, 1}}};
  const Mat3 M = mul(mul(P, R), S);
  auto q = osf_quaternion(M);
  for (double v : q) w.f32(v);
  cv::Matx33d m(M[0][0], M[0][1], M[0][2], M[1][0], M[1][1], M[1][2], M[2][0], M[2][1], M[2][2]);
  cv::Matx33d rq_r, rq_q;
  cv::Vec3d euler = cv::RQDecomp3x3(m, rq_r, rq_q);
  for (int i = 0; i < 3; ++i) w.f32(euler[i]);
  const Vec3 o{0, -kNoseBelowEyes * kMmPerUnit, kNoseInFront * kMmPerUnit};  // nose tip, head frame
  const Vec3 ro = rotate(pose.camera_rotation, o);
  const Vec3& t = pose.translation_mm;
  const Vec3 nose{t.x + ro.x, t.y + ro.y, t.z + ro.z};
  w.f32(nose.y / kMmPerUnit);  // P swaps camera x and y
  w.f32(nose.x / kMmPerUnit);
  w.f32(nose.z / kMmPerUnit);

  for (int i = 0; i < 68; ++i) w.f32(std::clamp(double(r.confidence), 0.0, 1.0));
  for (int i = 0; i < 68; ++i) {
    tracker::Point2f p = point(r, i);
    w.f32(p.x);
    w.f32(p.y);
  }

  for (const Vec3& p : points) {
    w.f32(p.x);
    w.f32(p.y);
    w.f32(p.z);
  }

  // Features (facet's mapping from the blendshapes; OSF measures them from landmarks).
  const double feats[14] = {
      clamp1(shape(pose, "eyeWideLeft") - shape(pose, "eyeBlinkLeft")),
      clamp1(shape(pose, "eyeWideRight") - shape(pose, "eyeBlinkRight")),
      clamp1(shape(pose, "browInnerUp") - shape(pose, "browOuterUpLeft")),
      clamp1(std::max(shape(pose, "browInnerUp"), shape(pose, "browOuterUpLeft")) - shape(pose, "browDownLeft")),
      clamp1(shape(pose, "browOuterUpLeft") - shape(pose, "browOuterUpRight")),
      clamp1(shape(pose, "browInnerUp") - shape(pose, "browOuterUpRight")),
      clamp1(std::max(shape(pose, "browInnerUp"), shape(pose, "browOuterUpRight")) - shape(pose, "browDownRight")),
      clamp1(shape(pose, "browOuterUpRight") - shape(pose, "browOuterUpLeft")),
      clamp1(shape(pose, "mouthSmileLeft") - shape(pose, "mouthFrownLeft")),
      clamp1(shape(pose, "mouthStretchLeft") - shape(pose, "mouthPucker")),
      clamp1(shape(pose, "mouthSmileRight") - shape(pose, "mouthFrownRight")),
      clamp1(shape(pose, "mouthStretchRight") - shape(pose, "mouthPucker")),
      clamp1(shape(pose, "jawOpen")),
      clamp1((shape(pose, "mouthStretchLeft") + shape(pose, "mouthStretchRight")) / 2 +
             (shape(pose, "mouthSmileLeft") + shape(pose, "mouthSmileRight")) / 2 -
             std::max(shape(pose, "mouthPucker"), shape(pose, "mouthFunnel"))),
  };
  for (double v : feats) w.f32(v);
  return rec;
}

}  // namespace osf

namespace osf {

Result<FaceShape> FaceShape::load(const std::string& path) {
  auto m = tracker::FaceModel::load(path.empty() ? tracker::default_face_model_path() : path);
  if (!m) return unexpected<Error>(m.error());
  FaceShape f(std::move(*m));
  f.scale_ = osf::mm_per_unit(f.landmarks({}));
  return f;
}

ModelLandmarks FaceShape::landmarks(const std::array<float, tracker::kNumBlendshapes>& arkit) const {
  Eigen::VectorXd e = Eigen::VectorXd::Zero(tracker::kNumIctExpressions);
  for (int k = 0; k < tracker::kNumBlendshapes; ++k) {
    const tracker::ArkitSource src = tracker::kArkitFromIct[size_t(k)];
    if (src.a >= 0) e[src.a] = arkit[size_t(k)];
    if (src.b >= 0) e[src.b] = arkit[size_t(k)];
  }
  const Eigen::VectorXd v = model_.landmarks(Eigen::VectorXd(), e);
  ModelLandmarks out{};
  for (int i = 0; i < tracker::kNumLandmarks; ++i) out[size_t(i)] = {v[3 * i], v[3 * i + 1], v[3 * i + 2]};
  return out;
}

}  // namespace osf

namespace {

class OsfSink final : public NetSink {
 public:
  OsfSink(NetOptions o, int face_id, std::string face_model)
      : NetSink("osf", std::move(o)), face_id_(face_id), face_model_path_(std::move(face_model)) {}

  Result<void> open() override {
    if (!shape_) {
      auto m = osf::FaceShape::load(face_model_path_);
      if (!m) return fail(m.error().code, "sinks.osf.face_model: " + m.error().message);
      shape_.emplace(std::move(*m));
    }
    return NetSink::open();
  }

 protected:
  std::vector<std::vector<uint8_t>> encode(const tracker::TrackResult& r,
                                           const HeadPose& pose) override {
    if (!is_tracking(r)) return {};
    // Map the CLOCK_MONOTONIC capture time to Unix time through the current offset.
    timespec rt{};
    clock_gettime(CLOCK_REALTIME, &rt);
    double now_unix = double(rt.tv_sec) + rt.tv_nsec * 1e-9;
    double unix_time = now_unix - double(hal::monotonic_ns() - r.capture_ns) * 1e-9;
    const osf::Points3D pts = shape_->points(pose.blendshapes);
    auto rec = osf::encode(r, pose, unix_time, face_id_, pts);
    return {std::vector<uint8_t>(rec.begin(), rec.end())};
  }

 private:
  int face_id_;
  std::string face_model_path_;
  std::optional<osf::FaceShape> shape_;
};

}  // namespace

Result<std::unique_ptr<Sink>> make_osf_sink(const nlohmann::json& options) {
  OptionReader r(options, "sinks.osf");
  NetOptions o = read_net_options(r, osf::kDefaultPort);
  int face_id = int(r.get_int("face_id", 0, 0, 1000000));
  std::string face_model = r.get_string("face_model", "");
  if (auto e = r.finish(); !e) return unexpected<Error>(e.error());
  return std::unique_ptr<Sink>(std::make_unique<OsfSink>(o, face_id, face_model));
}

}  // namespace facet::output
