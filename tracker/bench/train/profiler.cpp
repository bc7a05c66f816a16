// Face profiling: mesh bending, z-buffered warp, disocclusion fill, background sheet (profiler.h).
#include "profiler.h"

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>

#include "facet/tracker/dde_shape.h"

namespace facet::tracker::train {

namespace {

constexpr float kFar = std::numeric_limits<float>::infinity();

bool slides(int k) { return k < kNumJawLandmarks && k != kChinLandmark; }

// Per-pixel nearest triangle of a z-buffered rasterisation, with the barycentric weights of its
// vertices 1 and 2 (vertex 0 has 1 − b1 − b2). Screen-space (affine) interpolation: with the
// ~1000 px focal length of the crops, perspective correction is below a hundredth of a pixel.
struct Raster {
  int w = 0, h = 0;
  std::vector<float> depth, b1, b2;
  std::vector<int> tri;
  Raster(int width, int height)
      : w(width), h(height), depth(size_t(width * height), kFar), b1(size_t(width * height), 0),
        b2(size_t(width * height), 0), tri(size_t(width * height), -1) {}
};

// xy: screen position per vertex (pixel-centre coordinates), z: depth per vertex. Nearer wins;
// on equal depth the first drawn triangle stays.
void rasterize(Raster& r, const std::vector<Eigen::Vector2f>& xy, const std::vector<float>& z,
               std::span<const uint32_t> tris) {
  for (size_t t = 0; t + 2 < tris.size(); t += 3) {
    const uint32_t i0 = tris[t], i1 = tris[t + 1], i2 = tris[t + 2];
    const Eigen::Vector2f a = xy[i0], b = xy[i1], c = xy[i2];
    const float area = (b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x());
    if (std::fabs(area) < 1e-6f) continue;
    const int x0 = std::max(0, int(std::ceil(std::min({a.x(), b.x(), c.x()}))));
    const int x1 = std::min(r.w - 1, int(std::floor(std::max({a.x(), b.x(), c.x()}))));
    const int y0 = std::max(0, int(std::ceil(std::min({a.y(), b.y(), c.y()}))));
    const int y1 = std::min(r.h - 1, int(std::floor(std::max({a.y(), b.y(), c.y()}))));
    const float inv = 1.f / area;
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        const float px = float(x), py = float(y);
        const float w1 = ((px - a.x()) * (c.y() - a.y()) - (py - a.y()) * (c.x() - a.x())) * inv;
        const float w2 = ((b.x() - a.x()) * (py - a.y()) - (b.y() - a.y()) * (px - a.x())) * inv;
        const float w0 = 1 - w1 - w2;
        constexpr float kEps = -1e-4f;
        if (w0 < kEps || w1 < kEps || w2 < kEps) continue;
        const float d = w0 * z[i0] + w1 * z[i1] + w2 * z[i2];
        const size_t p = size_t(y * r.w + x);
        if (d < r.depth[p]) {
          r.depth[p] = d;
          r.tri[p] = int(t / 3);
          r.b1[p] = w1;
          r.b2[p] = w2;
        }
      }
  }
}

struct Pose {
  Eigen::Matrix3d r;
  Eigen::Vector3d t;
};

Eigen::Vector3d project(const PinholeCamera& cam, const Pose& p, const Eigen::Vector3d& x) {
  const Eigen::Vector3d y = p.r * x + p.t;
  return Eigen::Vector3d(cam.focal_px * y.x() / y.z() + cam.cx(), cam.focal_px * y.y() / y.z() + cam.cy(), y.z());
}

// D lifted into 3D: the offset in the head frame's x–y plane (the face plane, so it turns and
// foreshortens with the face) that moves landmark k's projection by D_k, to first order. Lifting
// a view's D' in the same plane gives back the same offset, so a round trip returns the points.
// (Singular only for a face seen edge-on, far beyond the ±45° of the views.) 68 × 3.
Eigen::VectorXd lifted_displacement(const FaceModel& m, const FitRecord& fit) {
  const Eigen::VectorXd x = landmarks_3d(m, fit.identity, fit.shape.expression, fit.contour);
  const double f = fit.camera.focal_px;
  Eigen::VectorXd d(3 * kNumLandmarks);
  for (int k = 0; k < kNumLandmarks; ++k) {
    const Eigen::Vector3d y = fit.shape.rotation * x.segment<3>(3 * k) + fit.shape.translation_mm;
    Eigen::Matrix<double, 2, 3> a;  // dπ/dy
    a << f / y.z(), 0, -f * y.x() / (y.z() * y.z()), 0, f / y.z(), -f * y.y() / (y.z() * y.z());
    const Eigen::Matrix2d j = a * fit.shape.rotation.leftCols<2>();
    const Eigen::Vector2d ab = j.fullPivLu().solve(fit.shape.displacement.col(k));
    d.segment<3>(3 * k) = Eigen::Vector3d(ab.x(), ab.y(), 0);
  }
  return d;
}

Pose view_pose(const FitRecord& fit, const ViewOffset& off, const Eigen::Vector3d& centre) {
  const Eigen::Vector3d eu = euler_deg_from_rotation(fit.shape.rotation);
  Pose p;
  p.r = rotation_from_euler_deg(eu.x() + off.yaw, eu.y() + off.pitch, eu.z() + off.roll);
  // The head centre stays where it was in the camera frame.
  p.t = fit.shape.translation_mm + (fit.shape.rotation - p.r) * centre;
  return p;
}

}  // namespace

const char* to_string(FitCheck c) {
  switch (c) {
    case FitCheck::kOk: return "ok";
    case FitCheck::kNotConverged: return "not_converged";
    case FitCheck::kImplausibleIdentity: return "implausible_identity";
    case FitCheck::kPoorFit: return "poor_fit";
    case FitCheck::kBadCamera: return "bad_camera";
  }
  return "?";
}

FitCheck check_fit(const FitRecord& fit, const ProfileOptions& opt) {
  if (!(fit.camera.focal_px > 0) || fit.camera.width < 8 || fit.camera.height < 8) return FitCheck::kBadCamera;
  if (!fit.converged) return FitCheck::kNotConverged;
  const double k = std::max<double>(1, double(fit.identity.size()));
  if (!(fit.identity.squaredNorm() <= opt.max_identity_energy_per_mode * k)) return FitCheck::kImplausibleIdentity;
  if (!(fit.nme_3d <= opt.max_nme_3d)) return FitCheck::kPoorFit;
  return FitCheck::kOk;
}

Profiler::Profiler(const FaceModel& model, const ProfileOptions& opt) : model_(&model), opt_(opt) {
  const auto tris = model.triangles();
  const auto pos = model.positions();
  const auto parts = model.parts();
  all_triangles_.assign(tris.begin(), tris.end());
  // The warped surface is the face and what lies inside it (eyeballs, mouth interior); the
  // model's skull, ears and neck do not match hair, real ears and collars, so that part of the
  // image travels with the background sheet, which takes the face's depth (see render_views).
  for (size_t t = 0; t + 2 < tris.size(); t += 3) {
    bool head = false;
    for (size_t i = 0; i < 3; ++i) head |= MeshPart(parts[tris[t + i]]) == MeshPart::kHeadNeck;
    if (!head) triangles_.insert(triangles_.end(), {tris[t], tris[t + 1], tris[t + 2]});
  }
  const double chin_y = model.landmark_basis().mean[3 * kChinLandmark + 1];
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e30), hi = Eigen::Vector3d::Constant(-1e30);
  for (int v = 0; v < model.num_vertices(); ++v) {
    const auto part = MeshPart(parts[size_t(v)]);
    if (part != MeshPart::kFace && part != MeshPart::kHeadNeck) continue;
    const Eigen::Vector3d p(pos[3 * size_t(v)], pos[3 * size_t(v) + 1], pos[3 * size_t(v) + 2]);
    if (p.y() < chin_y) continue;  // the neck below the chin is not the head
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  centre_ = 0.5 * (lo + hi);
}

Landmarks2d Profiler::view_landmarks(const FitRecord& fit, const ViewOffset& off, FitRecord* view_fit) const {
  const FaceModel& m = *model_;
  const Pose p = view_pose(fit, off, centre_);
  DdeShape shape = fit.shape;
  shape.rotation = p.r;
  shape.translation_mm = p.t;
  const ContourParams c = contour_from_pose(m, fit.identity, fit.camera, shape);
  const Eigen::VectorXd x = landmarks_3d(m, fit.identity, fit.shape.expression, c);
  const Eigen::VectorXd d = lifted_displacement(m, fit);
  Landmarks2d out;
  for (int k = 0; k < kNumLandmarks; ++k)
    out.col(k) = project(fit.camera, p, x.segment<3>(3 * k) + d.segment<3>(3 * k)).head<2>();
  if (view_fit) {
    *view_fit = fit;
    view_fit->shape = shape;
    view_fit->contour = c;
    view_fit->shape.displacement = out - project_3d(m, fit.identity, fit.camera, shape, c);
  }
  return out;
}

namespace {

// The bend of one face's render mesh in its head frame: the mesh deformed by e (`rest`), then bent
// onto the fitted landmark points (with u, Δ and lifted D) by f(x) = x + Σ w_i·|x − p_i| + A·[x; 1],
// the polyharmonic (biharmonic in 3D) interpolant: exact at the landmarks, smooth, affine far away.
// The field is defined in all of space, so a change of the targets (another identity) also says
// how the surroundings of the face move with it.
struct Bend {
  std::vector<float> rest;           // deformed vertices, x/y/z interleaved
  std::vector<Eigen::Vector3d> loc;  // interpolation points (rest positions of the landmarks)
  Eigen::MatrixXd w;                 // (n + 4) × 3: kernel weights, then constant and linear terms

  Eigen::Vector3d offset(const Eigen::Vector3d& p) const {
    const Eigen::Index n = Eigen::Index(loc.size());
    Eigen::Vector3d o = w.row(n).transpose();
    for (int c = 0; c < 3; ++c) o += w.row(n + 1 + c).transpose() * p[c];
    for (Eigen::Index j = 0; j < n; ++j) o += w.row(j).transpose() * (p - loc[size_t(j)]).norm();
    return o;
  }
  std::vector<Eigen::Vector3d> mesh() const {
    std::vector<Eigen::Vector3d> out(rest.size() / 3);
    for (size_t i = 0; i < out.size(); ++i) {
      const Eigen::Vector3d p(rest[3 * i], rest[3 * i + 1], rest[3 * i + 2]);
      out[i] = p + offset(p);
    }
    return out;
  }
};

Bend bend(const FaceModel& m, const FitRecord& fit, bool with_displacement) {
  Bend b;
  m.deform(std::span<const double, kNumIctExpressions>(fit.shape.expression.data(), kNumIctExpressions), b.rest);
  const Eigen::VectorXd x = landmarks_3d(m, fit.identity, fit.shape.expression, fit.contour);
  const Eigen::VectorXd d = with_displacement ? lifted_displacement(m, fit) : Eigen::VectorXd::Zero(3 * kNumLandmarks);
  auto vert = [&](uint32_t i) { return Eigen::Vector3d(b.rest[3 * i], b.rest[3 * i + 1], b.rest[3 * i + 2]); };
  std::vector<Eigen::Vector3d> target;
  const auto lv = m.landmark_vertices();
  const auto cv = m.contour_vertices();
  for (int k = 0; k < kNumLandmarks; ++k) {
    Eigen::Vector3d p;
    if (slides(k)) {
      const double s = std::clamp(fit.contour.s[size_t(k)], 0.0, double(kNumContourCandidates - 1));
      const int i = std::min(int(s), kNumContourCandidates - 2);
      const double w = s - i;
      const int a = (k < kChinLandmark ? 0 : kNumContourCandidates) + i;
      p = (1 - w) * vert(cv[size_t(a)]) + w * vert(cv[size_t(a) + 1]);
    } else {
      p = vert(lv[size_t(k)]);
    }
    // Landmarks sharing a mesh point (inner and outer mouth corners) keep the first target.
    bool dup = false;
    for (const auto& q : b.loc) dup |= (q - p).squaredNorm() < 1e-6;
    if (dup) continue;
    b.loc.push_back(p);
    target.push_back(x.segment<3>(3 * k) + d.segment<3>(3 * k));
  }
  const int n = int(b.loc.size());
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(n + 4, n + 4);
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(n + 4, 3);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) a(i, j) = (b.loc[size_t(i)] - b.loc[size_t(j)]).norm();
    a(i, i) += 0.5;  // mm: a little smoothing against annotation jitter
    a(i, n) = a(n, i) = 1;
    for (int c = 0; c < 3; ++c) a(i, n + 1 + c) = a(n + 1 + c, i) = b.loc[size_t(i)][c];
    rhs.row(i) = (target[size_t(i)] - b.loc[size_t(i)]).transpose();
  }
  b.w = a.partialPivLu().solve(rhs);
  return b;
}

std::vector<Eigen::Vector3d> bent_mesh(const FaceModel& m, const FitRecord& fit, bool with_displacement) {
  return bend(m, fit, with_displacement).mesh();
}

void project_mesh(const PinholeCamera& cam, const Pose& p, const std::vector<Eigen::Vector3d>& mesh,
                  std::vector<Eigen::Vector2f>& xy, std::vector<float>& z) {
  xy.resize(mesh.size());
  z.resize(mesh.size());
  for (size_t i = 0; i < mesh.size(); ++i) {
    const Eigen::Vector3d q = project(cam, p, mesh[i]);
    xy[i] = q.head<2>().cast<float>();
    z[i] = float(q.z());
  }
}

Eigen::Vector3d interpolate(const Raster& r, size_t px, std::span<const uint32_t> tris,
                            const std::vector<Eigen::Vector3d>& mesh) {
  const size_t t = 3 * size_t(r.tri[px]);
  const double w1 = r.b1[px], w2 = r.b2[px];
  return (1 - w1 - w2) * mesh[tris[t]] + w1 * mesh[tris[t + 1]] + w2 * mesh[tris[t + 2]];
}

// Membrane fill: each hole pixel's (map_x, map_y) becomes the mean of its 4 neighbours, the
// non-hole pixels held fixed — a stretch of the boundary texture across the hole. Coarse-to-fine
// would converge faster; the holes here are a few pixels to a few tens wide.
void membrane_fill(cv::Mat& mx, cv::Mat& my, const cv::Mat& hole) {
  std::vector<cv::Point> px;
  for (int y = 0; y < hole.rows; ++y)
    for (int x = 0; x < hole.cols; ++x)
      if (hole.at<uint8_t>(y, x)) px.emplace_back(x, y);
  if (px.empty()) return;
  const int iters = 400;
  for (int it = 0; it < iters; ++it)
    for (const cv::Point& p : px) {
      float sx = 0, sy = 0;
      int n = 0;
      const int dx[4] = {-1, 1, 0, 0}, dy[4] = {0, 0, -1, 1};
      for (int k = 0; k < 4; ++k) {
        const int x = p.x + dx[k], y = p.y + dy[k];
        if (x < 0 || y < 0 || x >= hole.cols || y >= hole.rows) continue;
        sx += mx.at<float>(y, x);
        sy += my.at<float>(y, x);
        ++n;
      }
      if (n) {
        mx.at<float>(p) = sx / float(n);
        my.at<float>(p) = sy / float(n);
      }
    }
}

}  // namespace

Result<ProfiledView> Profiler::render(const cv::Mat& image, const FitRecord& fit, const ViewOffset& offset) const {
  auto v = render_views(image, fit, std::span<const ViewOffset>(&offset, 1));
  if (!v) return unexpected<Error>(v.error());
  return std::move(v->front());
}

Result<std::vector<ProfiledView>> Profiler::render_views(const cv::Mat& image, const FitRecord& fit,
                                                         std::span<const ViewOffset> offsets) const {
  std::vector<ViewChange> changes(offsets.size());
  for (size_t i = 0; i < offsets.size(); ++i) changes[i].offset = offsets[i];
  return render_changes(image, fit, changes);
}

namespace {

bool mouth_interior(MeshPart p) {
  return p == MeshPart::kMouthSocket || p == MeshPart::kGumsTongue || p == MeshPart::kTeeth;
}

// Flat colour of a mouth-interior part lit by a light at the camera (Lambert, two-sided: the socket
// is seen from inside). `a`, `b`, `c`: the triangle in the camera frame.
cv::Vec3b interior_colour(MeshPart part, const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const Eigen::Vector3d n = (b - a).cross(c - a);
  const Eigen::Vector3d l = -(a + b + c).normalized();
  const double lambert = n.norm() > 0 ? std::fabs(n.normalized().dot(l)) : 1.0;
  const double k = 0.35 + 0.65 * lambert;
  // Dark like a photographed mouth (the interior is in shadow): grey ≈ 20 (socket), 55 (tongue, gums).
  const cv::Vec3d base = part == MeshPart::kTeeth        ? cv::Vec3d(175, 190, 200)
                         : part == MeshPart::kGumsTongue ? cv::Vec3d(45, 38, 100)
                                                         : cv::Vec3d(15, 12, 35);  // BGR
  return cv::Vec3b(cv::saturate_cast<uint8_t>(k * base[0]), cv::saturate_cast<uint8_t>(k * base[1]),
                   cv::saturate_cast<uint8_t>(k * base[2]));
}

}  // namespace

Result<std::vector<ProfiledView>> Profiler::render_changes(const cv::Mat& image, const FitRecord& fit,
                                                           std::span<const ViewChange> changes) const {
  if (const FitCheck c = check_fit(fit, opt_); c != FitCheck::kOk)
    return fail(EINVAL, "profile: " + fit.name + ": fit refused (" + to_string(c) + ")");
  const PinholeCamera& cam = fit.camera;
  if (image.cols != cam.width || image.rows != cam.height || image.type() != CV_8UC3)
    return fail(EINVAL, "profile: " + fit.name + ": image is not " + std::to_string(cam.width) + "x" +
                            std::to_string(cam.height) + " BGR");
  const int w = cam.width, h = cam.height;
  const Bend source_bend = bend(*model_, fit, true);
  const std::vector<Eigen::Vector3d> mesh = source_bend.mesh();
  const Pose src{fit.shape.rotation, fit.shape.translation_mm};

  // Source z-buffer: what of the mesh the original image shows.
  std::vector<Eigen::Vector2f> xy;
  std::vector<float> z;
  project_mesh(cam, src, mesh, xy, z);
  Raster zsrc(w, h);
  rasterize(zsrc, xy, z, triangles_);
  auto visible = [&](const Eigen::Vector3d& q) {
    const int x = int(std::lround(q.x())), y = int(std::lround(q.y()));
    if (x < 0 || y < 0 || x >= w || y >= h) return false;
    float zmax = 0;  // the 3×3 maximum: robust at steep depth slopes near silhouettes
    for (int yy = std::max(0, y - 1); yy <= std::min(h - 1, y + 1); ++yy)
      for (int xx = std::max(0, x - 1); xx <= std::min(w - 1, x + 1); ++xx)
        zmax = std::max(zmax, zsrc.depth[size_t(yy * w + xx)]);
    return q.z() <= double(zmax) + opt_.visibility_tol_mm;
  };

  // Head disk of the source image (the sheet moves fully with the head inside it).
  const Eigen::Vector3d c_img = project(cam, src, centre_);
  double r_head = 0;
  const auto parts = model_->parts();
  for (size_t i = 0; i < mesh.size(); ++i)
    if (MeshPart(parts[i]) == MeshPart::kFace)
      r_head = std::max(r_head, (xy[i].cast<double>() - c_img.head<2>()).norm());
  r_head *= opt_.head_radius_scale;

  // Background grid in the source image.
  const int g = std::max(2, opt_.background_grid_px);
  std::vector<double> gxs, gys;
  for (int x = 0; x < w - 1; x += g) gxs.push_back(x);
  gxs.push_back(w - 1);
  for (int y = 0; y < h - 1; y += g) gys.push_back(y);
  gys.push_back(h - 1);
  const int gw = int(gxs.size()), gh = int(gys.size());
  std::vector<uint32_t> grid_tris;
  for (int j = 0; j + 1 < gh; ++j)
    for (int i = 0; i + 1 < gw; ++i) {
      const uint32_t a = uint32_t(j * gw + i), b = a + 1, c = a + uint32_t(gw), d = c + 1;
      grid_tris.insert(grid_tris.end(), {a, b, d, a, d, c});
    }
  std::vector<Eigen::Vector2f> grid_src(size_t(gw * gh));
  std::vector<double> grid_weight(size_t(gw * gh)), grid_depth(size_t(gw * gh), c_img.z());
  std::vector<uint8_t> grid_known(size_t(gw * gh), 0);
  for (int j = 0; j < gh; ++j)
    for (int i = 0; i < gw; ++i) {
      const Eigen::Vector2d p(gxs[size_t(i)], gys[size_t(j)]);
      grid_src[size_t(j * gw + i)] = p.cast<float>();
      const double outside = std::max(0.0, (p - c_img.head<2>()).norm() - r_head);
      const double border = std::min({p.x(), p.y(), double(w - 1) - p.x(), double(h - 1) - p.y()});
      // Linear in the ratio: the stretch spreads evenly over the whole margin (a smoothstep
      // concentrated it into visible streaks on the contact sheet).
      grid_weight[size_t(j * gw + i)] = border + outside > 0 ? border / (border + outside) : 0;
      const float zp = zsrc.depth[size_t(int(p.y()) * w + int(p.x()))];
      if (std::isfinite(zp)) grid_depth[size_t(j * gw + i)] = zp, grid_known[size_t(j * gw + i)] = 1;
    }
  // Depth of the sheet off the face: a membrane from the face's depth at its rim, so hair, ears
  // and neck move as if attached at the rim (no tear between face and surroundings).
  for (int it = 0; it < 4 * (gw + gh); ++it)
    for (int j = 0; j < gh; ++j)
      for (int i = 0; i < gw; ++i) {
        if (grid_known[size_t(j * gw + i)]) continue;
        double sum = 0;
        int cnt = 0;
        if (i > 0) sum += grid_depth[size_t(j * gw + i - 1)], ++cnt;
        if (i + 1 < gw) sum += grid_depth[size_t(j * gw + i + 1)], ++cnt;
        if (j > 0) sum += grid_depth[size_t((j - 1) * gw + i)], ++cnt;
        if (j + 1 < gh) sum += grid_depth[size_t((j + 1) * gw + i)], ++cnt;
        grid_depth[size_t(j * gw + i)] = sum / cnt;
      }

  std::vector<ProfiledView> views;
  for (const ViewChange& change : changes) {
    const ViewOffset& off = change.offset;
    ProfiledView v;
    v.offset = off;
    // The view's mesh: the source mesh, or the one bent in the new expression or identity (same
    // vertices, so a pixel's source point is the same triangle and weights in `mesh`).
    const bool new_expression = change.expression.has_value();
    const bool new_identity = change.identity.has_value();
    FitRecord changed;
    std::vector<Eigen::Vector3d> changed_mesh;
    std::optional<Bend> changed_bend;
    if (new_expression || new_identity) {
      changed = fit;
      if (new_expression) changed.shape.expression = *change.expression;
      if (new_identity) changed.identity = *change.identity;
      changed_bend = bend(*model_, changed, true);
      changed_mesh = changed_bend->mesh();
    }
    const std::vector<Eigen::Vector3d>& view_mesh = changed_bend ? changed_mesh : mesh;
    v.landmarks = view_landmarks(changed_bend ? changed : fit, off, &v.fit);
    const Pose dst{v.fit.shape.rotation, v.fit.shape.translation_mm};
    // Another identity with the same expression keeps the rest mesh, so the difference of the two
    // bends is the motion of space around the face: the sheet takes it, and the background and
    // the old outline move with the new jaw instead of staying behind as a ghost edge.
    const bool sheet_follows = new_identity && !new_expression;

    // Background sheet: grid points back-projected to their depth (the face's, or the membrane's
    // off the face), moved with the head, blended to rest at the border; depth-tested, so where
    // the sheet folds (behind the nose) its nearest layer shows.
    std::vector<Eigen::Vector2f> grid_dst(grid_src.size());
    std::vector<float> grid_z(grid_src.size(), 0.f);
    for (size_t i = 0; i < grid_src.size(); ++i) {
      const Eigen::Vector2d p = grid_src[i].cast<double>();
      const double zc = grid_depth[i];
      const Eigen::Vector3d cam_pt((p.x() - cam.cx()) * zc / cam.focal_px, (p.y() - cam.cy()) * zc / cam.focal_px, zc);
      Eigen::Vector3d head_pt = src.r.transpose() * (cam_pt - src.t);
      if (sheet_follows) head_pt += changed_bend->offset(head_pt) - source_bend.offset(head_pt);
      const Eigen::Vector3d q = project(cam, dst, head_pt);
      grid_dst[i] = (p + grid_weight[i] * (q.head<2>() - p)).cast<float>();
      grid_z[i] = float(q.z());
    }
    Raster sheet(w, h);
    rasterize(sheet, grid_dst, grid_z, grid_tris);

    std::vector<Eigen::Vector2f> txy;
    std::vector<float> tz;
    project_mesh(cam, dst, view_mesh, txy, tz);
    Raster head(w, h);
    rasterize(head, txy, tz, triangles_);

    cv::Mat mx(h, w, CV_32F), my(h, w, CV_32F), sx(h, w, CV_32F), sy(h, w, CV_32F);
    v.filled = cv::Mat::zeros(h, w, CV_8U);
    cv::Mat hole = cv::Mat::zeros(h, w, CV_8U), covered = cv::Mat::zeros(h, w, CV_8U);
    cv::Mat shaded = cv::Mat::zeros(h, w, CV_8UC3), is_shaded = cv::Mat::zeros(h, w, CV_8U);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const size_t p = size_t(y * w + x);
        Eigen::Vector2d bg(x, y);
        if (sheet.tri[p] >= 0) {
          const size_t t = 3 * size_t(sheet.tri[p]);
          const double w1 = sheet.b1[p], w2 = sheet.b2[p];
          bg = (1 - w1 - w2) * grid_src[grid_tris[t]].cast<double>() + w1 * grid_src[grid_tris[t + 1]].cast<double>() +
               w2 * grid_src[grid_tris[t + 2]].cast<double>();
        }
        sx.at<float>(y, x) = float(bg.x());
        sy.at<float>(y, x) = float(bg.y());
        Eigen::Vector2d s = bg;
        if (head.tri[p] >= 0) {
          covered.at<uint8_t>(y, x) = 255;
          const Eigen::Vector3d hx = interpolate(head, p, triangles_, mesh);
          const Eigen::Vector3d q = project(cam, src, hx);
          const size_t t = 3 * size_t(head.tri[p]);
          const auto part = MeshPart(parts[triangles_[t]]);
          if (new_expression && mouth_interior(part)) {
            // A closed source mouth shows none of it (and teeth lie within the visibility
            // tolerance of the lips), so the interior is always shaded in a changed expression.
            auto cam_pt = [&](uint32_t i) { return Eigen::Vector3d(dst.r * view_mesh[i] + dst.t); };
            shaded.at<cv::Vec3b>(y, x) =
                interior_colour(part, cam_pt(triangles_[t]), cam_pt(triangles_[t + 1]), cam_pt(triangles_[t + 2]));
            is_shaded.at<uint8_t>(y, x) = 255;
            v.filled.at<uint8_t>(y, x) = 255;
            s = q.head<2>();
          } else if (visible(q)) {
            s = q.head<2>();
          } else {
            const Eigen::Vector3d qm = project(cam, src, Eigen::Vector3d(-hx.x(), hx.y(), hx.z()));
            v.filled.at<uint8_t>(y, x) = 255;
            if (visible(qm)) {
              s = qm.head<2>();
            } else {
              s = q.head<2>();
              hole.at<uint8_t>(y, x) = 255;
            }
          }
        }
        mx.at<float>(y, x) = float(s.x());
        my.at<float>(y, x) = float(s.y());
      }
    membrane_fill(mx, my, hole);
    cv::Mat face_img, sheet_img, dist;
    cv::remap(image, face_img, mx, my, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    shaded.copyTo(face_img, is_shaded);
    cv::remap(image, sheet_img, sx, sy, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    // Feather the face's outline into the sheet over a few pixels: the model's face boundary is
    // not an edge of the image, and a hard cut showed as an outline on the contact sheet.
    cv::distanceTransform(covered, dist, cv::DIST_L2, 3);
    v.image.create(h, w, CV_8UC3);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const float a = std::min(1.f, dist.at<float>(y, x) / float(opt_.feather_px));
        const cv::Vec3b f = face_img.at<cv::Vec3b>(y, x), b = sheet_img.at<cv::Vec3b>(y, x);
        cv::Vec3b& o = v.image.at<cv::Vec3b>(y, x);
        for (int c = 0; c < 3; ++c) o[c] = cv::saturate_cast<uint8_t>(a * f[c] + (1 - a) * b[c]);
      }
    views.push_back(std::move(v));
  }
  return views;
}

cv::Mat Profiler::render_synthetic(const FitRecord& fit) const {
  const PinholeCamera& cam = fit.camera;
  const int w = cam.width, h = cam.height;
  const std::vector<Eigen::Vector3d> mesh = bent_mesh(*model_, fit, false);
  std::vector<Eigen::Vector2f> xy;
  std::vector<float> z;
  project_mesh(cam, Pose{fit.shape.rotation, fit.shape.translation_mm}, mesh, xy, z);
  Raster r(w, h);
  rasterize(r, xy, z, all_triangles_);
  cv::Mat out(h, w, CV_8UC3);
  const auto parts = model_->parts();
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const size_t p = size_t(y * w + x);
      cv::Vec3b& c = out.at<cv::Vec3b>(y, x);
      if (r.tri[p] < 0) {
        // A smooth background ramp, so a background warp shows.
        c = cv::Vec3b(uint8_t(100 + 40 * x / w), uint8_t(110 + 30 * y / h), 120);
        continue;
      }
      const Eigen::Vector3d hx = interpolate(r, p, all_triangles_, mesh);
      const auto part = MeshPart(parts[all_triangles_[3 * size_t(r.tri[p])]]);
      // A smooth procedural texture of the head-frame point (no aliasing at 256²): bands in x and
      // y, one colour per channel, darker eyes and mouth interior.
      double b = 140 + 60 * std::sin(hx.x() / 9.0), gch = 140 + 60 * std::sin(hx.y() / 11.0),
             rch = 150 + 50 * std::cos((hx.x() + hx.z()) / 13.0);
      if (part != MeshPart::kFace && part != MeshPart::kHeadNeck) b *= 0.4, gch *= 0.4, rch *= 0.4;
      c = cv::Vec3b(cv::saturate_cast<uint8_t>(b), cv::saturate_cast<uint8_t>(gch), cv::saturate_cast<uint8_t>(rch));
    }
  return out;
}

std::vector<ViewOffset> nominal_views() {
  return {{-30, 0, 0}, {-15, 0, 0}, {15, 0, 0}, {30, 0, 0}, {0, -15, 0}, {0, 15, 0}};
}

std::vector<std::optional<ViewOffset>> choose_views(const FitRecord& fit, const ViewSetOptions& opt,
                                                    std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-1, 1);
  const Eigen::Vector3d eu = euler_deg_from_rotation(fit.shape.rotation);
  std::vector<std::optional<ViewOffset>> out;
  for (ViewOffset v : opt.nominal) {
    // Draw the jitter for every nominal view, kept or not, so a view's jitter does not depend on
    // whether an earlier one was left out.
    const double roll = opt.roll_jitter * u(rng), pitch = opt.pitch_jitter * u(rng);
    v.roll += roll;
    if (v.yaw != 0) v.pitch += pitch;
    if (std::fabs(eu.x() + v.yaw) > opt.max_abs_yaw || std::fabs(eu.y() + v.pitch) > opt.max_abs_pitch) {
      out.emplace_back();
      continue;
    }
    out.emplace_back(v);
  }
  return out;
}

ExpressionVector expression_view(const ExpressionVector& own, const ExpressionVector& donor, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0, 1);
  static const int left = ict_index("eyeBlink_L"), right = ict_index("eyeBlink_R");
  // Every draw is made whatever the branch, so one view's choices do not shift the next one's.
  const double pick_donor = u(rng), close = u(rng), both = u(rng), side = u(rng), level = 0.4 + 0.6 * u(rng);
  ExpressionVector e = pick_donor < 0.5 ? donor : own;
  if (close < 0.6) {
    const bool l = both < 0.6 || side < 0.5, r = both < 0.6 || side >= 0.5;
    if (l) e(left) = std::max(e(left), level);
    if (r) e(right) = std::max(e(right), level);
  }
  return e;
}

}  // namespace facet::tracker::train
