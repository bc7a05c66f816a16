// DDE shape projection, contour sliding and analytic Jacobians (dde_shape.h).
#include "facet/tracker/dde_shape.h"

#include <Eigen/Geometry>
#include <cmath>

namespace facet::tracker {

namespace {

constexpr double kDeg = M_PI / 180.0;

bool slides(int k) { return k < kNumJawLandmarks && k != kChinLandmark; }
int side_of(int k) { return k < kChinLandmark ? 0 : 1; }

// Interpolation of a jaw landmark between two contour candidates: global candidate row a, weight w on a+1.
void contour_segment(int k, double s, int* a, double* w) {
  const double sc = std::clamp(s, 0.0, double(kNumContourCandidates - 1));
  int i = std::min(int(sc), kNumContourCandidates - 2);
  *a = side_of(k) * kNumContourCandidates + i;
  *w = sc - i;
}

Eigen::Vector3d skew_apply(const Eigen::Vector3d& v, const Eigen::Vector3d& x) { return v.cross(x); }

// Projected contour candidates of both sides (34 points).
Eigen::Matrix<double, 2, 2 * kNumContourCandidates> project_contour(const FaceModel& m, const Eigen::VectorXd& u,
                                                                    const PinholeCamera& cam, const DdeShape& p) {
  const Eigen::VectorXd e = p.expression;
  const Eigen::VectorXd pts = m.contour_basis().evaluate(u, e);
  Eigen::Matrix<double, 2, 2 * kNumContourCandidates> out;
  for (int i = 0; i < 2 * kNumContourCandidates; ++i) {
    const Eigen::Vector3d y = p.rotation * pts.segment<3>(3 * i) + p.translation_mm;
    out.col(i) = Eigen::Vector2d(cam.focal_px * y.x() / y.z() + cam.cx(), cam.focal_px * y.y() / y.z() + cam.cy());
  }
  return out;
}

}  // namespace

Eigen::Matrix3d exp_so3(const Eigen::Vector3d& w) {
  const double a = w.norm();
  if (a < 1e-12) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(a, w / a).toRotationMatrix();
}

Eigen::Vector3d log_so3(const Eigen::Matrix3d& r) {
  const Eigen::AngleAxisd aa(r);
  return aa.angle() * aa.axis();
}

Eigen::Matrix3d rotation_from_euler_deg(double yaw, double pitch, double roll) {
  using Eigen::AngleAxisd;
  const Eigen::Matrix3d head = (AngleAxisd(yaw * kDeg, Eigen::Vector3d::UnitY()) *
                                AngleAxisd(-pitch * kDeg, Eigen::Vector3d::UnitX()) *
                                AngleAxisd(-roll * kDeg, Eigen::Vector3d::UnitZ()))
                                   .toRotationMatrix();
  return AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix() * head;
}

Eigen::Vector3d euler_deg_from_rotation(const Eigen::Matrix3d& r) {
  const Eigen::Matrix3d m = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix().transpose() * r;
  const double b = std::asin(std::clamp(-m(1, 2), -1.0, 1.0));
  const double a = std::atan2(m(0, 2), m(2, 2));
  const double c = std::atan2(m(1, 0), m(1, 1));
  return Eigen::Vector3d(a, -b, -c) / kDeg;
}

ContourParams default_contour() {
  ContourParams c;
  for (int k = 0; k < kNumJawLandmarks; ++k)
    if (slides(k)) c.s[size_t(k)] = 2 * (k < kChinLandmark ? k : k - 9) + 1;
  return c;
}

Eigen::VectorXd landmarks_3d(const FaceModel& m, const Eigen::VectorXd& u, const ExpressionVector& e,
                             const ContourParams& c) {
  const Eigen::VectorXd ed = e;
  Eigen::VectorXd x = m.landmarks(u, ed);
  const PointBasis& cb = m.contour_basis();
  for (int k = 0; k < kNumJawLandmarks; ++k) {
    if (!slides(k)) continue;
    int a;
    double w;
    contour_segment(k, c.s[size_t(k)], &a, &w);
    x.segment<3>(3 * k) = (1 - w) * cb.point(a, u, ed) + w * cb.point(a + 1, u, ed) + m.landmark_offsets().segment<3>(3 * k);
  }
  return x;
}

Landmarks2d project_3d(const FaceModel& m, const Eigen::VectorXd& u, const PinholeCamera& cam, const DdeShape& p,
                       const ContourParams& c, ProjectionJacobian* jac, Eigen::MatrixXd* jac_u) {
  const Eigen::VectorXd x = landmarks_3d(m, u, p.expression, c);
  const int nu = int(std::min<Eigen::Index>(u.size(), m.num_identity()));
  if (jac_u) jac_u->resize(2 * kNumLandmarks, nu);
  const PointBasis& lb = m.landmark_basis();
  const PointBasis& cb = m.contour_basis();
  Landmarks2d out;
  for (int k = 0; k < kNumLandmarks; ++k) {
    const Eigen::Vector3d rx = p.rotation * x.segment<3>(3 * k);
    const Eigen::Vector3d y = rx + p.translation_mm;
    const double iz = 1.0 / y.z();
    out.col(k) = Eigen::Vector2d(cam.focal_px * y.x() * iz + cam.cx(), cam.focal_px * y.y() * iz + cam.cy());
    if (!jac && !jac_u) continue;
    Eigen::Matrix<double, 2, 3> a;  // dπ/dY
    a << cam.focal_px * iz, 0, -cam.focal_px * y.x() * iz * iz, 0, cam.focal_px * iz, -cam.focal_px * y.y() * iz * iz;
    const Eigen::Matrix<double, 2, 3> ar = a * p.rotation;
    // Rows of the basis for this landmark (possibly interpolated along the contour).
    auto basis_rows = [&](const Eigen::MatrixXd& lmat, const Eigen::MatrixXd& cmat, int cols) -> Eigen::MatrixXd {
      if (!slides(k)) return lmat.block(3 * k, 0, 3, cols);
      int ca;
      double w;
      contour_segment(k, c.s[size_t(k)], &ca, &w);
      return (1 - w) * cmat.block(3 * ca, 0, 3, cols) + w * cmat.block(3 * (ca + 1), 0, 3, cols);
    };
    if (jac) {
      Eigen::Matrix3d drot;  // d(exp(ω×)·R·X)/dω at ω = 0 = −[R·X]×
      for (int i = 0; i < 3; ++i) drot.col(i) = skew_apply(Eigen::Vector3d::Unit(i), rx);
      jac->block<2, 3>(2 * k, 0) = a * drot;
      jac->block<2, 3>(2 * k, 3) = a;
      jac->block<2, kNumIctExpressions>(2 * k, 6) = ar * basis_rows(lb.expression, cb.expression, kNumIctExpressions);
    }
    if (jac_u && nu > 0) jac_u->middleRows<2>(2 * k) = ar * basis_rows(lb.identity, cb.identity, nu);
  }
  return out;
}

namespace {
// Cumulative projected arc length of each side's polyline.
std::array<std::array<double, kNumContourCandidates>, 2> arc_lengths(
    const Eigen::Matrix<double, 2, 2 * kNumContourCandidates>& q) {
  std::array<std::array<double, kNumContourCandidates>, 2> acc{};
  for (int side = 0; side < 2; ++side)
    for (int i = 1; i < kNumContourCandidates; ++i)
      acc[size_t(side)][size_t(i)] =
          acc[size_t(side)][size_t(i) - 1] +
          (q.col(side * kNumContourCandidates + i) - q.col(side * kNumContourCandidates + i - 1)).norm();
  return acc;
}
}  // namespace

// The pose rule on the projected candidates q (both sides).
static ContourParams contour_from_projection(const FaceModel& m, const Eigen::Matrix<double, 2, 2 * kNumContourCandidates>& q) {
  const auto accs = arc_lengths(q);
  ContourParams c;
  for (int side = 0; side < 2; ++side) {
    const auto& acc = accs[size_t(side)];
    const double total = acc[kNumContourCandidates - 1];
    for (int k = 0; k < kNumJawLandmarks; ++k) {
      if (!slides(k) || side_of(k) != side) continue;
      const double target = m.contour_fractions()[size_t(k)] * total;
      int i = 0;
      while (i < kNumContourCandidates - 2 && acc[size_t(i) + 1] < target) ++i;
      const double len = acc[size_t(i) + 1] - acc[size_t(i)];
      c.s[size_t(k)] = i + (len > 0 ? std::clamp((target - acc[size_t(i)]) / len, 0.0, 1.0) : 0.0);
    }
  }
  return c;
}

ContourParams contour_from_pose(const FaceModel& m, const Eigen::VectorXd& u, const PinholeCamera& cam, const DdeShape& p) {
  return contour_from_projection(m, project_contour(m, u, cam, p));
}


std::array<double, kNumJawLandmarks> contour_fractions_of(const FaceModel& m, const Eigen::VectorXd& u,
                                                          const PinholeCamera& cam, const DdeShape& p,
                                                          const ContourParams& c) {
  const auto acc = arc_lengths(project_contour(m, u, cam, p));
  std::array<double, kNumJawLandmarks> f{};
  for (int k = 0; k < kNumJawLandmarks; ++k) {
    if (!slides(k)) continue;
    const auto& a = acc[size_t(side_of(k))];
    int i;
    double w;
    contour_segment(k, c.s[size_t(k)], &i, &w);
    i -= side_of(k) * kNumContourCandidates;
    const double total = a[kNumContourCandidates - 1];
    f[size_t(k)] = total > 0 ? ((1 - w) * a[size_t(i)] + w * a[size_t(i) + 1]) / total : 0;
  }
  return f;
}

ContourParams contour_nearest(const FaceModel& m, const Eigen::VectorXd& u, const PinholeCamera& cam, const DdeShape& p,
                              const Landmarks2d& observed) {
  const auto q = project_contour(m, u, cam, p);
  ContourParams c;
  for (int k = 0; k < kNumJawLandmarks; ++k) {
    if (!slides(k)) continue;
    const int base = side_of(k) * kNumContourCandidates;
    const Eigen::Vector2d o = observed.col(k);
    double best = 1e300;
    for (int i = 0; i + 1 < kNumContourCandidates; ++i) {
      const Eigen::Vector2d a = q.col(base + i), d = q.col(base + i + 1) - a;
      const double dd = d.squaredNorm();
      const double w = dd > 0 ? std::clamp((o - a).dot(d) / dd, 0.0, 1.0) : 0.0;
      const double dist = (a + w * d - o).squaredNorm();
      if (dist < best) {
        best = dist;
        c.s[size_t(k)] = i + w;
      }
    }
  }
  return c;
}

Landmarks2d project_landmarks(const FaceModel& m, const Eigen::VectorXd& u, const PinholeCamera& cam, const DdeShape& p,
                              ProjectionJacobian* jac) {
  const ContourParams c = contour_from_pose(m, u, cam, p);
  return project_3d(m, u, cam, p, c, jac) + p.displacement;
}

double nme_percent(const Landmarks2d& a_truth, const Landmarks2d& b) {
  const double d = (a_truth.col(36) - a_truth.col(45)).norm();
  if (!(d > 0)) return 0;
  return 100.0 * (a_truth - b).colwise().norm().mean() / d;
}

void LandmarkProjector::set_identity(const FaceModel& m, const Eigen::VectorXd& u) {
  if (model_ == &m && identity_.size() == u.size() && identity_ == u) return;
  model_ = &m;
  identity_ = u;  // same size after the first call: no allocation (DEM changes u while tracking)
  // The neutral face of u: B(0) + U·u (+ Δ for landmarks), written in place.
  Eigen::Map<Eigen::VectorXd> lm(neutral_.data(), 3 * kNumLandmarks);
  Eigen::Map<Eigen::VectorXd> cand(neutral_.data() + 3 * kNumLandmarks, 6 * kNumContourCandidates);
  const PointBasis& lb = m.landmark_basis();
  const PointBasis& cb = m.contour_basis();
  lm = lb.mean + m.landmark_offsets();
  cand = cb.mean;
  const Eigen::Index nl = std::min<Eigen::Index>(u.size(), lb.identity.cols());
  const Eigen::Index nc = std::min<Eigen::Index>(u.size(), cb.identity.cols());
  if (nl > 0) lm.noalias() += lb.identity.leftCols(nl) * u.head(nl);
  if (nc > 0) cand.noalias() += cb.identity.leftCols(nc) * u.head(nc);
  expression_.resize(3 * kPoints, kNumIctExpressions);
  expression_.topRows(3 * kNumLandmarks) = m.landmark_basis().expression;
  expression_.bottomRows(6 * kNumContourCandidates) = m.contour_basis().expression;
}

Landmarks2d LandmarkProjector::project(const PinholeCamera& cam, const DdeShape& p, ProjectionJacobian* jac) const {
  // Every point of the identity with the expression, in the camera frame.
  Eigen::Matrix<double, 3 * kPoints, 1> x;
  x.noalias() = expression_ * p.expression;
  Eigen::Matrix<double, 3, kPoints> y;
  for (int i = 0; i < kPoints; ++i) y.col(i) = p.rotation * (neutral_.col(i) + x.segment<3>(3 * i)) + p.translation_mm;
  Eigen::Matrix<double, 2, 2 * kNumContourCandidates> q;
  for (int i = 0; i < 2 * kNumContourCandidates; ++i) {
    const Eigen::Vector3d& c = y.col(kNumLandmarks + i);
    q.col(i) = Eigen::Vector2d(cam.focal_px * c.x() / c.z() + cam.cx(), cam.focal_px * c.y() / c.z() + cam.cy());
  }
  const ContourParams contour = contour_from_projection(*model_, q);
  const Eigen::VectorXd& offsets = model_->landmark_offsets();
  Landmarks2d out;
  for (int k = 0; k < kNumLandmarks; ++k) {
    int a = k;
    double w = 0;
    Eigen::Vector3d yk = y.col(k);
    if (slides(k)) {
      contour_segment(k, contour.s[size_t(k)], &a, &w);
      a += kNumLandmarks;
      yk = (1 - w) * y.col(a) + w * y.col(a + 1) + p.rotation * offsets.segment<3>(3 * k);
    }
    const double iz = 1.0 / yk.z();
    out.col(k) = Eigen::Vector2d(cam.focal_px * yk.x() * iz + cam.cx(), cam.focal_px * yk.y() * iz + cam.cy()) +
                 p.displacement.col(k);
    if (!jac) continue;
    Eigen::Matrix<double, 2, 3> d;  // dπ/dY
    d << cam.focal_px * iz, 0, -cam.focal_px * yk.x() * iz * iz, 0, cam.focal_px * iz, -cam.focal_px * yk.y() * iz * iz;
    const Eigen::Vector3d rx = yk - p.translation_mm;
    Eigen::Matrix3d drot;  // d(exp(ω×)·R·X)/dω at ω = 0 = −[R·X]×
    for (int i = 0; i < 3; ++i) drot.col(i) = skew_apply(Eigen::Vector3d::Unit(i), rx);
    jac->block<2, 3>(2 * k, 0) = d * drot;
    jac->block<2, 3>(2 * k, 3) = d;
    const Eigen::Matrix<double, 2, 3> dr = d * p.rotation;
    if (w == 0) {
      jac->block<2, kNumIctExpressions>(2 * k, 6).noalias() = dr * expression_.middleRows<3>(3 * a);
    } else {
      jac->block<2, kNumIctExpressions>(2 * k, 6).noalias() =
          ((1 - w) * dr) * expression_.middleRows<3>(3 * a) + (w * dr) * expression_.middleRows<3>(3 * (a + 1));
    }
  }
  return out;
}

}  // namespace facet::tracker
