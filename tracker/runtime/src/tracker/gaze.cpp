// Gaze: pupil centres, eye rotations and the eyeLook* weights (gaze.h).
#include "facet/tracker/gaze.h"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace facet::tracker {
namespace {

constexpr double kDeg = 180.0 / std::numbers::pi;
constexpr int kW = PupilWorkspace::kW, kH = PupilWorkspace::kH;
// The grid: along the eye line from −10 % to 110 % of the corner distance L, across ±30 % of L.
constexpr double kAlong0 = -0.1, kAlongSpan = 1.2, kAcrossSpan = 0.6;

float bilinear(const hal::LumaView& img, double x, double y) {
  x = std::clamp(x, 0.0, double(img.width - 1));
  y = std::clamp(y, 0.0, double(img.height - 1));
  const int x0 = std::min(int(x), img.width - 2 < 0 ? 0 : img.width - 2);
  const int y0 = std::min(int(y), img.height - 2 < 0 ? 0 : img.height - 2);
  const int x1 = std::min(x0 + 1, img.width - 1), y1 = std::min(y0 + 1, img.height - 1);
  const float fx = float(x - x0), fy = float(y - y0);
  const float a = img.at(x0, y0), b = img.at(x1, y0), c = img.at(x0, y1), d = img.at(x1, y1);
  return (a + (b - a) * fx) * (1 - fy) + (c + (d - c) * fx) * fy;
}

// Even-odd point-in-polygon test.
bool inside_polygon(const std::array<Eigen::Vector2d, 6>& poly, double x, double y) {
  bool in = false;
  for (size_t i = 0, j = poly.size() - 1; i < poly.size(); j = i++) {
    const Eigen::Vector2d& a = poly[i];
    const Eigen::Vector2d& b = poly[j];
    if ((a.y() > y) != (b.y() > y) && x < (b.x() - a.x()) * (y - a.y()) / (b.y() - a.y()) + a.x()) in = !in;
  }
  return in;
}

}  // namespace

EyeballModel::EyeballModel(const FaceModel& model) {
  const auto pos = model.positions();
  const auto parts = model.parts();
  const Eigen::VectorXd u = Eigen::VectorXd::Zero(model.num_identity());
  const Eigen::VectorXd lm = model.landmarks(u, Eigen::VectorXd::Zero(kNumIctExpressions));
  for (int eye = 0; eye < 2; ++eye) {
    const uint8_t tag = uint8_t(eye == 0 ? MeshPart::kEyeballRight : MeshPart::kEyeballLeft);
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    int n = 0;
    for (size_t v = 0; v < parts.size(); ++v)
      if (parts[v] == tag) c += Eigen::Vector3d(pos[3 * v], pos[3 * v + 1], pos[3 * v + 2]), ++n;
    const int k = kEyeFirstLandmark[eye];
    const Eigen::Vector3d mid = 0.5 * (lm.segment<3>(3 * k) + lm.segment<3>(3 * (k + 3)));
    // A model without eyeball vertices: ICT's value (5.3 mm behind the corners' midpoint, 1.5 mm above).
    offset[size_t(eye)] = n > 0 ? Eigen::Vector3d(c / n - mid) : Eigen::Vector3d(0, 1.5, -5.3);
  }
}

std::array<Eigen::Vector3d, 2> EyeballModel::centres(const FaceModel& model, const Eigen::VectorXd& u,
                                                     const ExpressionVector& e) const {
  const PointBasis& b = model.landmark_basis();
  const Eigen::VectorXd& d = model.landmark_offsets();
  const int nu = std::min<int>(int(u.size()), int(b.identity.cols()));
  // B_k(u, e) without a dynamic temporary (the tracker's frames allocate nothing).
  auto point = [&](int k) {
    Eigen::Vector3d p = b.mean.segment<3>(3 * k);
    if (nu > 0) p.noalias() += b.identity.block(3 * k, 0, 3, nu) * u.head(nu);
    p.noalias() += b.expression.middleRows<3>(3 * k) * e;
    if (d.size() == 3 * kNumLandmarks) p += d.segment<3>(3 * k);
    return p;
  };
  std::array<Eigen::Vector3d, 2> out;
  for (int eye = 0; eye < 2; ++eye) {
    const int k0 = kEyeFirstLandmark[eye], k1 = k0 + 3;
    out[size_t(eye)] = 0.5 * (point(k0) + point(k1)) + offset[size_t(eye)];
  }
  return out;
}

PupilFix locate_pupil(const hal::LumaView& img, const Landmarks2d& s, int eye, PupilWorkspace& ws) {
  PupilFix fix;
  const int k0 = kEyeFirstLandmark[eye];
  const Eigen::Vector2d a = s.col(k0), b = s.col(k0 + 3);
  const Eigen::Vector2d along = b - a;
  const double len = along.norm();
  if (!(len > 4) || img.width < 2 || img.height < 2) return fix;
  const Eigen::Vector2d ux = along / len, uy(-ux.y(), ux.x());  // uy: image-down for a level eye
  fix.aperture = 0.5 * ((s.col(k0 + 1) - s.col(k0 + 5)).norm() + (s.col(k0 + 2) - s.col(k0 + 4)).norm()) / len;
  fix.px = Eigen::Vector2d::Zero();
  for (int k = 0; k < 6; ++k) fix.px += s.col(k0 + k) / 6;
  if (fix.aperture < kMinAperture) return fix;
  // Grid cell (i, j) centre ↔ image: origin + (i + 0.5)·step·ux + (j + 0.5)·step·uy.
  const double step = kAlongSpan * len / kW;  // = kAcrossSpan·len / kH: square cells
  const Eigen::Vector2d origin = a + kAlong0 * len * ux - 0.5 * kAcrossSpan * len * uy;
  std::array<Eigen::Vector2d, 6> poly;
  for (int k = 0; k < 6; ++k) {
    const Eigen::Vector2d d = s.col(k0 + k) - origin;
    poly[size_t(k)] = {d.dot(ux) / step - 0.5, d.dot(uy) / step - 0.5};
  }
  int n_inside = 0;
  for (int j = 0; j < kH; ++j)
    for (int i = 0; i < kW; ++i) {
      const Eigen::Vector2d p = origin + (i + 0.5) * step * ux + (j + 0.5) * step * uy;
      ws.grey[size_t(j * kW + i)] = bilinear(img, p.x(), p.y());
      const bool in = inside_polygon(poly, i, j);
      ws.inside[size_t(j * kW + i)] = in;
      n_inside += in;
    }
  if (n_inside < 12) return fix;
  // 3 × 3 binomial smoothing (edges clamped), then central-difference gradients.
  auto g = [&](int i, int j) { return ws.grey[size_t(std::clamp(j, 0, kH - 1) * kW + std::clamp(i, 0, kW - 1))]; };
  for (int j = 0; j < kH; ++j)
    for (int i = 0; i < kW; ++i)
      ws.smooth[size_t(j * kW + i)] =
          (4 * g(i, j) + 2 * (g(i - 1, j) + g(i + 1, j) + g(i, j - 1) + g(i, j + 1)) + g(i - 1, j - 1) + g(i + 1, j - 1) +
           g(i - 1, j + 1) + g(i + 1, j + 1)) /
          16;
  auto sm = [&](int i, int j) { return ws.smooth[size_t(std::clamp(j, 0, kH - 1) * kW + std::clamp(i, 0, kW - 1))]; };
  // Gradient points: inside the opening, magnitude above mean + 0.3 σ (Timm & Barth), unit length.
  double sum = 0, sum2 = 0;
  int n = 0;
  for (int j = 0; j < kH; ++j)
    for (int i = 0; i < kW; ++i) {
      const size_t c = size_t(j * kW + i);
      const float dx = 0.5f * (sm(i + 1, j) - sm(i - 1, j)), dy = 0.5f * (sm(i, j + 1) - sm(i, j - 1));
      ws.gx[c] = dx, ws.gy[c] = dy;
      if (!ws.inside[c]) continue;
      const double m = std::sqrt(double(dx * dx + dy * dy));
      sum += m, sum2 += m * m, ++n;
    }
  const double mean = sum / n, sd = std::sqrt(std::max(0.0, sum2 / n - mean * mean));
  const float threshold = float(mean + 0.3 * sd);
  // Packed gradient points (reusing gx/gy's tail is not possible: keep them in place and mark).
  std::array<int16_t, kW * kH> pts{};
  int np = 0;
  for (int c = 0; c < kW * kH; ++c) {
    if (!ws.inside[size_t(c)]) continue;
    const float m = std::sqrt(ws.gx[size_t(c)] * ws.gx[size_t(c)] + ws.gy[size_t(c)] * ws.gy[size_t(c)]);
    if (m < threshold || m <= 0) continue;
    ws.gx[size_t(c)] /= m, ws.gy[size_t(c)] /= m;
    pts[size_t(np++)] = int16_t(c);
  }
  if (np < 4) return fix;
  // Objective per candidate: darkness × mean over the gradient points of max(0, d̂·ĝ)², d̂ the unit
  // vector from the candidate to the point (a dark disc's edge gradients all point away from its centre).
  float max_dark = 0;
  for (int c = 0; c < kW * kH; ++c)
    if (ws.inside[size_t(c)]) max_dark = std::max(max_dark, 255.0f - ws.smooth[size_t(c)]);
  std::array<float, kW * kH> score{};
  int best = -1;
  for (int c = 0; c < kW * kH; ++c) {
    if (!ws.inside[size_t(c)]) continue;
    const float ci = float(c % kW), cj = float(c / kW);
    float acc = 0;
    for (int q = 0; q < np; ++q) {
      const int p = pts[size_t(q)];
      const float dx = float(p % kW) - ci, dy = float(p / kW) - cj;
      const float d2 = dx * dx + dy * dy;
      if (d2 <= 0) continue;
      const float dot = dx * ws.gx[size_t(p)] + dy * ws.gy[size_t(p)];
      if (dot > 0) acc += dot * dot / d2;
    }
    const float dark = 255.0f - ws.smooth[size_t(c)];
    score[size_t(c)] = acc * dark * dark / (max_dark * max_dark + 1e-6f);
    if (best < 0 || score[size_t(c)] > score[size_t(best)]) best = c;
  }
  // Sub-cell: the score-weighted centroid of the 3 × 3 around the best cell.
  const int bi = best % kW, bj = best / kW;
  double wx = 0, wy = 0, ws_sum = 0;
  for (int dj = -1; dj <= 1; ++dj)
    for (int di = -1; di <= 1; ++di) {
      const int i = bi + di, j = bj + dj;
      if (i < 0 || j < 0 || i >= kW || j >= kH || !ws.inside[size_t(j * kW + i)]) continue;
      const double w = score[size_t(j * kW + i)];
      wx += w * i, wy += w * j, ws_sum += w;
    }
  const double gi = ws_sum > 0 ? wx / ws_sum : bi, gj = ws_sum > 0 ? wy / ws_sum : bj;
  fix.px = origin + (gi + 0.5) * step * ux + (gj + 0.5) * step * uy;
  fix.found = true;
  return fix;
}

LidGap measure_lid_gap(const hal::LumaView& img, const Landmarks2d& s, int eye, double px_per_mm) {
  LidGap g;
  const int k0 = kEyeFirstLandmark[eye];
  const Eigen::Vector2d a = s.col(k0), b = s.col(k0 + 3);
  const Eigen::Vector2d along = b - a;
  const double len = along.norm();
  if (!(len > 4) || !(px_per_mm > 0) || img.width < 2 || img.height < 2) return g;
  const Eigen::Vector2d ux = along / len, uy(-ux.y(), ux.x());
  const double step_mm = (kLidAcrossMm[1] - kLidAcrossMm[0]) / (kLidRows - 1);
  std::array<float, kLidCols * kLidRows> p;
  for (int c = 0; c < kLidCols; ++c) {
    const Eigen::Vector2d base = a + (0.15 + 0.7 * c / (kLidCols - 1)) * along;
    for (int r = 0; r < kLidRows; ++r) {
      const Eigen::Vector2d q = base + (kLidAcrossMm[0] + r * step_mm) * px_per_mm * uy;
      if (q.x() < 0 || q.y() < 0 || q.x() > img.width - 1 || q.y() > img.height - 1) return g;
      p[size_t(c * kLidRows + r)] = bilinear(img, q.x(), q.y());
    }
  }
  std::array<float, kLidCols * kLidRows> sorted = p;
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
  const float skin = sorted[sorted.size() / 2];
  double best = 0;
  for (int c = 0; c < kLidCols; ++c) {
    const float* col = &p[size_t(c * kLidRows)];
    int lo = 0;
    for (int r = 1; r < kLidRows; ++r)
      if (col[r] < col[lo]) lo = r;
    const float dark = col[lo];
    if (skin - dark < kLidMinContrast) continue;
    const float t = dark + 0.5f * (skin - dark);
    int top = lo, bottom = lo;
    while (top > 0 && col[top - 1] < t) --top;
    while (bottom < kLidRows - 1 && col[bottom + 1] < t) ++bottom;
    // Sub-sample ends: where the profile crosses t between the run's end and the next sample.
    double run = bottom - top;
    if (top > 0) run += (t - col[top]) / std::max(1e-3f, col[top - 1] - col[top]);
    if (bottom < kLidRows - 1) run += (t - col[bottom]) / std::max(1e-3f, col[bottom + 1] - col[bottom]);
    best = std::max(best, run * step_mm);
  }
  double ex = 0, ey = 0;
  for (int c = 1; c + 1 < kLidCols; ++c)
    for (int r = 1; r + 1 < kLidRows; ++r) {
      const double gx = p[size_t((c + 1) * kLidRows + r)] - p[size_t((c - 1) * kLidRows + r)];
      const double gy = (p[size_t(c * kLidRows + r + 1)] - p[size_t(c * kLidRows + r - 1)]);
      ex += gx * gx, ey += gy * gy;
    }
  if (!(ex + ey >= double((kLidCols - 2) * (kLidRows - 2)))) return g;  // flat: RMS gradient below 1 grey level
  g.vertical_edges = ex / (ex + ey);
  g.mm = best;
  g.valid = true;
  return g;
}

namespace {
// The median of the first n values of `v` (n ≥ 1), on a copy.
template <size_t N>
float median_of_first(const std::array<float, N>& v, int n) {
  std::array<float, N> t = v;
  std::nth_element(t.begin(), t.begin() + n / 2, t.begin() + n);
  return t[size_t(n / 2)];
}
}  // namespace

double BlinkEstimator::update(int eye, const LidGap& gap) {
  if (!gap.valid) return std::numeric_limits<double>::quiet_NaN();
  const size_t e = size_t(eye);
  edges_[e][size_t(next_[e])] = float(gap.vertical_edges), mm_[e][size_t(next_[e])] = float(gap.mm);
  next_[e] = (next_[e] + 1) % kRestFrames, n_[e] = std::min(n_[e] + 1, kRestFrames);
  const double rest_edges = median_of_first(edges_[e], n_[e]), rest_mm = median_of_first(mm_[e], n_[e]);
  const double o = kEdgesWeight * (rest_edges > 0 ? gap.vertical_edges / rest_edges : 1.0) +
                   (1 - kEdgesWeight) * (rest_mm > 0 ? gap.mm / rest_mm : 1.0);
  return std::clamp((kOpen - o) / (kOpen - kClosed), 0.0, 1.0);
}

bool eye_rotation_deg(const Eigen::Vector2d& pupil_px, const Eigen::Vector3d& centre_head, const Eigen::Vector2d& shift_px,
                      const DdeShape& shape, const PinholeCamera& camera, double* yaw_deg, double* pitch_deg) {
  const Eigen::Vector3d c = shape.rotation * centre_head + shape.translation_mm;
  const Eigen::Vector2d p = pupil_px - shift_px;
  const Eigen::Vector3d ray = Eigen::Vector3d((p.x() - camera.cx()) / camera.focal_px,
                                              (p.y() - camera.cy()) / camera.focal_px, 1.0)
                                  .normalized();
  // |λ·ray − c| = r: the near root is the visible side of the sphere.
  const double rc = ray.dot(c), disc = rc * rc - c.squaredNorm() + kPupilRadiusMm * kPupilRadiusMm;
  Eigen::Vector3d x;
  bool hit = disc >= 0;
  if (hit) x = (rc - std::sqrt(disc)) * ray;
  else x = c + kPupilRadiusMm * (rc * ray - c).normalized();  // the silhouette point nearest the ray
  const Eigen::Vector3d g = shape.rotation.transpose() * (x - c) / kPupilRadiusMm;
  *yaw_deg = std::atan2(g.x(), g.z()) * kDeg;
  *pitch_deg = std::asin(std::clamp(g.y(), -1.0, 1.0)) * kDeg;
  return hit;
}

void write_eye_look(const std::array<EyeGaze, 2>& eyes, std::array<float, kNumBlendshapes>& arkit) {
  auto set = [&](std::string_view name, double v) {
    const int k = arkit_index(name);
    if (k >= 0) arkit[size_t(k)] = float(std::clamp(v, 0.0, 1.0));
  };
  // Right eye: toward the subject's left is "in" (toward the nose); left eye: "out".
  const EyeGaze& r = eyes[0];
  const EyeGaze& l = eyes[1];
  set("eyeLookInRight", r.yaw_deg / kEyeLookFullYawDeg);
  set("eyeLookOutRight", -r.yaw_deg / kEyeLookFullYawDeg);
  set("eyeLookOutLeft", l.yaw_deg / kEyeLookFullYawDeg);
  set("eyeLookInLeft", -l.yaw_deg / kEyeLookFullYawDeg);
  set("eyeLookUpRight", r.pitch_deg / kEyeLookFullPitchDeg);
  set("eyeLookDownRight", -r.pitch_deg / kEyeLookFullPitchDeg);
  set("eyeLookUpLeft", l.pitch_deg / kEyeLookFullPitchDeg);
  set("eyeLookDownLeft", -l.pitch_deg / kEyeLookFullPitchDeg);
}

std::array<EyeGaze, 2> GazeEstimator::update(const hal::LumaView& img, const Landmarks2d& s, const DdeShape& shape,
                                             const Eigen::VectorXd& identity, const PinholeCamera& camera) {
  static const int blink[2] = {ict_index("eyeBlink_R"), ict_index("eyeBlink_L")};
  const std::array<Eigen::Vector3d, 2> centre = eyeball_.centres(*model_, identity, shape.expression);
  std::array<EyeGaze, 2> out;
  double yaw = 0, pitch = 0;
  int seen = 0;
  for (int eye = 0; eye < 2; ++eye) {
    // The lids from the image at the eye's scale (the eyeball centre's depth).
    const double depth = (shape.rotation * centre[size_t(eye)] + shape.translation_mm).z();
    blink_[size_t(eye)] = depth > 0 ? blinks_.update(eye, measure_lid_gap(img, s, eye, camera.focal_px / depth)) : kNoBlink;
    const PupilFix fix = locate_pupil(img, s, eye, ws_);
    out[size_t(eye)].pupil = {float(fix.px.x()), float(fix.px.y())};
    if (!fix.found || shape.expression(blink[eye]) > kBlinkHold || blink_[size_t(eye)] > kBlinkHold) continue;
    const int k0 = kEyeFirstLandmark[eye];
    const Eigen::Vector2d shift = 0.5 * (shape.displacement.col(k0) + shape.displacement.col(k0 + 3));
    double y = 0, p = 0;
    eye_rotation_deg(fix.px, centre[size_t(eye)], shift, shape, camera, &y, &p);
    p *= kPitchGain;  // the locator's vertical compression (gaze.h)
    out[size_t(eye)].seen = true;
    yaw += y, pitch += p, ++seen;
  }
  if (seen > 0) {
    yaw /= seen, pitch /= seen;
    if (relative_) {
      rest_n_ = std::min(rest_n_ + 1, kRestFrames);
      rest_yaw_ += (yaw - rest_yaw_) / rest_n_, rest_pitch_ += (pitch - rest_pitch_) / rest_n_;
      // The mean shrunk toward 0 (the measured rotation) by kRestPriorFrames frames' worth.
      rest_seen_ = std::min(rest_seen_ + 1, 1 << 30);
      const double w = rest_seen_ / (rest_seen_ + kRestPriorFrames);
      yaw -= w * rest_yaw_, pitch -= w * rest_pitch_;
    }
    // Noise-sized changes are smoothed, saccade-sized ones pass at once (no lag where it shows).
    const double step = std::hypot(yaw - yaw_, pitch - pitch_);
    const double a = have_ ? std::clamp(step / kSaccadeDeg, kSmoothing, 1.0) : 1.0;
    yaw_ += a * (yaw - yaw_), pitch_ += a * (pitch - pitch_);
    have_ = true;
  }
  for (EyeGaze& g : out) g.yaw_deg = float(yaw_), g.pitch_deg = float(pitch_);
  return out;
}

void GazeEstimator::write_blinks(std::array<float, kNumBlendshapes>& arkit) const {
  static const int index[2] = {arkit_index("eyeBlinkRight"), arkit_index("eyeBlinkLeft")};
  for (int eye = 0; eye < 2; ++eye)
    if (!std::isnan(blink_[size_t(eye)]) && index[eye] >= 0) arkit[size_t(index[eye])] = std::max(arkit[size_t(index[eye])], float(blink_[size_t(eye)]));
}

}  // namespace facet::tracker
