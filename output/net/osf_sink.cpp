#include <time.h>

#include <algorithm>
#include <cmath>
#include <cstring>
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

Record encode(const tracker::TrackResult& r, const HeadPose& pose, double unix_time, int face_id) {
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

  // 3D points: back-projection to the head origin's depth, into OSF's sent axes and units.
  const double f = r.focal_px > 0 ? r.focal_px : std::max(1, r.frame_width);
  const double cx = r.frame_width / 2.0, cy = r.frame_height / 2.0, depth = std::max(1.0, t.z);
  const Quat inv = conjugate(pose.camera_rotation);
  std::array<Vec3, 70> pts{};
  for (int i = 0; i < 68; ++i) {
    tracker::Point2f p = point(r, i);
    Vec3 cam{(p.x - cx) / f * depth - t.x, (p.y - cy) / f * depth - t.y, depth - t.z};
    Vec3 h = rotate(inv, cam);  // head frame, mm, origin at the eye-corner midpoint
    // OSF model: x = subject's right, y up, z out of the face, origin at the nose tip; sent as
    // (x, −y, −z).
    pts[size_t(i)] = {-h.x / kMmPerUnit, -(h.y - o.y) / kMmPerUnit, -(h.z - o.z) / kMmPerUnit};
  }
  auto eyeball = [&](int pupil, int c0, int c1) {
    const Vec3& a = pts[size_t(c0)];
    const Vec3& b = pts[size_t(c1)];
    double width = std::sqrt((a.x - b.x) * (a.x - b.x) + (a.y - b.y) * (a.y - b.y) + (a.z - b.z) * (a.z - b.z));
    Vec3 e = pts[size_t(pupil)];
    e.z += 0.385 * width;  // behind the pupil: +z in the sent axes (into the face)
    return e;
  };
  pts[68] = eyeball(66, 36, 39);
  pts[69] = eyeball(67, 42, 45);
  for (const Vec3& p : pts) {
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

namespace {

class OsfSink final : public NetSink {
 public:
  OsfSink(NetOptions o, int face_id) : NetSink("osf", std::move(o)), face_id_(face_id) {}

 protected:
  std::vector<std::vector<uint8_t>> encode(const tracker::TrackResult& r,
                                           const HeadPose& pose) override {
    if (!is_tracking(r)) return {};
    // Map the CLOCK_MONOTONIC capture time to Unix time through the current offset.
    timespec rt{};
    clock_gettime(CLOCK_REALTIME, &rt);
    double now_unix = double(rt.tv_sec) + rt.tv_nsec * 1e-9;
    double unix_time = now_unix - double(hal::monotonic_ns() - r.capture_ns) * 1e-9;
    auto rec = osf::encode(r, pose, unix_time, face_id_);
    return {std::vector<uint8_t>(rec.begin(), rec.end())};
  }

 private:
  int face_id_;
};

}  // namespace

Result<std::unique_ptr<Sink>> make_osf_sink(const nlohmann::json& options) {
  OptionReader r(options, "sinks.osf");
  NetOptions o = read_net_options(r, osf::kDefaultPort);
  int face_id = int(r.get_int("face_id", 0, 0, 1000000));
  if (auto e = r.finish(); !e) return unexpected<Error>(e.error());
  return std::unique_ptr<Sink>(std::make_unique<OsfSink>(o, face_id));
}

}  // namespace facet::output
