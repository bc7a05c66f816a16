// FaceModel → AvatarMesh (face_model_avatar.h).
#include "facet/output/display/face_model_avatar.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

namespace facet::output::display {
namespace {

using tracker::MeshPart;

// ICT README: the sclera and iris vertex ranges of each eyeball (the converter keeps indices).
constexpr uint32_t kShellLeft[2] = {21451, 22220}, kInnerLeft[2] = {22221, 23020};
constexpr uint32_t kShellRight[2] = {23021, 23790}, kInnerRight[2] = {23791, 24590};
constexpr float kLipFeatherMm = 1.5f;  // half-width of the soft lip border

// Even-odd point-in-polygon test in x/y.
bool inside_xy(const std::vector<std::array<float, 2>>& poly, float x, float y) {
  bool in = false;
  for (size_t i = 0, j = poly.size() - 1; i < poly.size(); j = i++) {
    const auto& a = poly[i];
    const auto& b = poly[j];
    if ((a[1] > y) != (b[1] > y) && x < (b[0] - a[0]) * (y - a[1]) / (b[1] - a[1]) + a[0]) in = !in;
  }
  return in;
}

// Sorted union of up to two sparse deltas, summed.
SparseDelta merged(const tracker::FaceModel& m, int a, int b) {
  SparseDelta out;
  if (a < 0) return out;
  auto va = m.expression_vertices(a);
  auto da = m.expression_deltas(a);
  std::span<const uint32_t> vb;
  std::span<const float> db;
  if (b >= 0) vb = m.expression_vertices(b), db = m.expression_deltas(b);
  size_t i = 0, j = 0;
  while (i < va.size() || j < vb.size()) {
    const uint32_t ia = i < va.size() ? va[i] : UINT32_MAX, ib = j < vb.size() ? vb[j] : UINT32_MAX;
    const uint32_t v = std::min(ia, ib);
    float d[3] = {0, 0, 0};
    if (ia == v) {
      for (int k = 0; k < 3; ++k) d[k] += da[3 * i + size_t(k)];
      ++i;
    }
    if (ib == v) {
      for (int k = 0; k < 3; ++k) d[k] += db[3 * j + size_t(k)];
      ++j;
    }
    out.vertices.push_back(v);
    out.offsets.insert(out.offsets.end(), {d[0], d[1], d[2]});
  }
  return out;
}

// ICT's eyeball is two concentric spheres: an outer shell ("sclera" range, which carries sclera,
// limbus and iris in upstream's texture) and an inner one ("iris" range). Without textures the
// shell gets eye_cos (the fragment shader paints iris and pupil) and the inner sphere stays dark.
void mark_eye(AvatarMesh& mesh, const uint32_t shell[2], const uint32_t inner[2],
              std::span<const uint8_t> parts, MeshPart eyeball) {
  const size_t v = size_t(mesh.num_vertices());
  if (inner[1] >= v) return;
  for (uint32_t i = shell[0]; i <= inner[1]; ++i)
    if (parts[i] != uint8_t(eyeball)) return;  // not the layout the README ranges describe
  const float* p = mesh.positions.data();
  double c[3] = {0, 0, 0};
  uint32_t front = shell[0];
  for (uint32_t i = shell[0]; i <= shell[1]; ++i) {
    for (int k = 0; k < 3; ++k) c[k] += p[3 * i + uint32_t(k)];
    if (p[3 * i + 2] > p[3 * front + 2]) front = i;  // the cornea's apex: the gaze axis
  }
  for (double& x : c) x /= double(shell[1] - shell[0] + 1);
  double axis[3], len = 0;
  for (int k = 0; k < 3; ++k) axis[k] = p[3 * front + uint32_t(k)] - c[k], len += axis[k] * axis[k];
  len = std::sqrt(len);
  if (len < 1e-6) return;
  for (uint32_t i = shell[0]; i <= shell[1]; ++i) {
    double d[3], dl = 0, dot = 0;
    for (int k = 0; k < 3; ++k) d[k] = p[3 * i + uint32_t(k)] - c[k], dl += d[k] * d[k];
    for (int k = 0; k < 3; ++k) dot += d[k] * axis[k];
    mesh.eye_cos[i] = float(dot / (std::sqrt(std::max(dl, 1e-12)) * len));
  }
  for (uint32_t i = inner[0]; i <= inner[1]; ++i) mesh.materials[i] = Material::kPupil;
}

// Least-squares sphere through the vertices of `part` (|p|² = 2 c·p + k): the eyeball's centre
// of rotation. On ICT's eyeball (both spheres) c is ≈ (±31.3, 1.7, −5.9) mm, radius ≈ 15 mm,
// residual median 0.5 mm (the cornea's bulge); the vertex centroid lies ≈ 4 mm in front of it
// (the front is meshed more densely), which would swing the iris sideways as well as turn it.
std::array<float, 3> sphere_centre(std::span<const float> pos, std::span<const uint8_t> parts, MeshPart part) {
  Eigen::Matrix4d ata = Eigen::Matrix4d::Zero();
  Eigen::Vector4d atb = Eigen::Vector4d::Zero();
  int n = 0;
  for (size_t i = 0; i < parts.size(); ++i) {
    if (parts[i] != uint8_t(part)) continue;
    ++n;
    const Eigen::Vector4d a(2 * pos[3 * i], 2 * pos[3 * i + 1], 2 * pos[3 * i + 2], 1);
    const double b = 0.25 * a.head<3>().squaredNorm();
    ata += a * a.transpose();
    atb += a * b;
  }
  if (n < 4) return {0, 0, 0};  // no such eyeball: nothing is turned about it
  const Eigen::Vector4d s = ata.ldlt().solve(atb);
  return {float(s[0]), float(s[1]), float(s[2])};
}

// Signed x/y distance from a closed polygon (positive inside), mm.
float signed_distance_xy(const std::vector<std::array<float, 2>>& poly, float x, float y) {
  float best = 1e9f;
  for (size_t i = 0, j = poly.size() - 1; i < poly.size(); j = i++) {
    const float ax = poly[j][0], ay = poly[j][1], bx = poly[i][0], by = poly[i][1];
    const float ex = bx - ax, ey = by - ay, l2 = ex * ex + ey * ey;
    const float t = l2 > 0 ? std::clamp(((x - ax) * ex + (y - ay) * ey) / l2, 0.0f, 1.0f) : 0.0f;
    const float dx = x - (ax + t * ex), dy = y - (ay + t * ey);
    best = std::min(best, std::sqrt(dx * dx + dy * dy));
  }
  return inside_xy(poly, x, y) ? best : -best;
}

}  // namespace

Result<AvatarMesh> avatar_mesh_from_model(const tracker::FaceModel& model) {
  AvatarMesh mesh;
  const auto pos = model.positions();
  const auto parts = model.parts();
  mesh.positions.assign(pos.begin(), pos.end());
  mesh.triangles.assign(model.triangles().begin(), model.triangles().end());
  const size_t v = size_t(model.num_vertices());
  if (parts.size() != v) return fail(EINVAL, "face model: parts: size != vertices");

  // Outer lip contour (landmarks 48..59) in x/y, and the depth band the lips occupy.
  const auto lm = model.landmark_vertices();
  std::vector<std::array<float, 2>> lips;
  float lip_z = 1e9f;
  if (lm.size() >= 60)
    for (int k = 48; k < 60; ++k) {
      const uint32_t i = lm[size_t(k)];
      if (i >= v) return fail(EINVAL, "face model: landmark vertex out of range");
      lips.push_back({pos[3 * i], pos[3 * i + 1]});
      lip_z = std::min(lip_z, pos[3 * i + 2]);
    }

  mesh.materials.resize(v);
  mesh.lip_weight.assign(v, 0.0f);
  mesh.eye_cos.assign(v, -2.0f);
  for (size_t i = 0; i < v; ++i) {
    Material m = Material::kSkin;
    switch (MeshPart(parts[i])) {
      case MeshPart::kFace:
        if (!lips.empty() && pos[3 * i + 2] > lip_z - 6.0f)
          mesh.lip_weight[i] = std::clamp(
              0.5f + 0.5f * signed_distance_xy(lips, pos[3 * i], pos[3 * i + 1]) / kLipFeatherMm, 0.0f, 1.0f);
        break;
      case MeshPart::kHeadNeck: break;
      case MeshPart::kMouthSocket: m = Material::kMouthInterior; break;
      case MeshPart::kEyeSocketLeft:
      case MeshPart::kEyeSocketRight: m = Material::kEyeSocket; break;
      case MeshPart::kGumsTongue: m = Material::kGumsTongue; break;
      case MeshPart::kTeeth: m = Material::kTeeth; break;
      case MeshPart::kEyeballLeft:
      case MeshPart::kEyeballRight: m = Material::kSclera; break;
      default: return fail(EINVAL, "face model: parts[" + std::to_string(i) + "]: unknown part");
    }
    mesh.materials[i] = m;
  }
  mark_eye(mesh, kShellLeft, kInnerLeft, parts, MeshPart::kEyeballLeft);
  mark_eye(mesh, kShellRight, kInnerRight, parts, MeshPart::kEyeballRight);
  // The eyeballs turn with the gaze (renderer.h): tags and centres.
  mesh.eyeball.assign(v, 0);
  for (size_t i = 0; i < v; ++i)
    mesh.eyeball[i] = MeshPart(parts[i]) == MeshPart::kEyeballLeft    ? 1
                      : MeshPart(parts[i]) == MeshPart::kEyeballRight ? 2
                                                                      : 0;
  mesh.eye_centres = {sphere_centre(pos, parts, MeshPart::kEyeballLeft),
                      sphere_centre(pos, parts, MeshPart::kEyeballRight)};

  for (int s = 0; s < tracker::kNumBlendshapes; ++s) {
    const tracker::ArkitSource src = tracker::kArkitFromIct[size_t(s)];
    mesh.shapes[size_t(s)] = merged(model, src.a, src.b);
  }
  if (auto ok = mesh.validate(); !ok) return unexpected(ok.error());
  return mesh;
}

std::string shipped_face_model_path() { return tracker::default_face_model_path(); }

Result<AvatarMesh> load_avatar_mesh(const std::string& path) {
  const std::string p = path.empty() ? shipped_face_model_path() : path;
  auto model = tracker::FaceModel::load(p);
  if (!model) return unexpected(model.error());
  return avatar_mesh_from_model(*model);
}

}  // namespace facet::output::display
