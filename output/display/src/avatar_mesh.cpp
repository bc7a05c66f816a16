#include "facet/output/display/avatar_mesh.h"

#include <cmath>
#include <cstring>
#include <string>

namespace facet::output::display {

Result<void> AvatarMesh::validate() const {
  if (positions.empty() || positions.size() % 3 != 0)
    return fail(EINVAL, "avatar mesh: positions: size " + std::to_string(positions.size()) +
                            " is not a non-zero multiple of 3");
  const size_t v = positions.size() / 3;
  if (triangles.empty() || triangles.size() % 3 != 0)
    return fail(EINVAL, "avatar mesh: triangles: size " + std::to_string(triangles.size()) +
                            " is not a non-zero multiple of 3");
  for (uint32_t i : triangles)
    if (i >= v) return fail(EINVAL, "avatar mesh: triangles: index " + std::to_string(i) + " >= " +
                                        std::to_string(v) + " vertices");
  if (materials.size() != v)
    return fail(EINVAL, "avatar mesh: materials: " + std::to_string(materials.size()) +
                            " entries for " + std::to_string(v) + " vertices");
  if (!lip_weight.empty() && lip_weight.size() != v)
    return fail(EINVAL, "avatar mesh: lip_weight: size != vertices");
  if (!eye_cos.empty() && eye_cos.size() != v) return fail(EINVAL, "avatar mesh: eye_cos: size != vertices");
  if (!eyeball.empty() && eyeball.size() != v) return fail(EINVAL, "avatar mesh: eyeball: size != vertices");
  for (uint8_t e : eyeball)
    if (e > 2) return fail(EINVAL, "avatar mesh: eyeball: value " + std::to_string(e) + " (0, 1 or 2)");
  if (!normals.empty() && normals.size() != 3 * v) return fail(EINVAL, "avatar mesh: normals: size != 3 × vertices");
  for (Material m : materials)
    if (int(m) >= kNumMaterials) return fail(EINVAL, "avatar mesh: materials: unknown value");
  for (size_t s = 0; s < shapes.size(); ++s) {
    const SparseDelta& d = shapes[s];
    const std::string what = "avatar mesh: shapes[" + std::to_string(s) + "] (" +
                             std::string(tracker::kArkitNames[s]) + ")";
    if (d.offsets.size() != 3 * d.vertices.size())
      return fail(EINVAL, what + ": offsets size != 3 × vertices");
    if (!d.normal_offsets.empty() && d.normal_offsets.size() != 3 * d.vertices.size())
      return fail(EINVAL, what + ": normal_offsets size != 3 × vertices");
    if (!d.normal_offsets.empty() && normals.empty())
      return fail(EINVAL, what + ": normal_offsets without the mesh's normals");
    for (size_t i = 0; i < d.vertices.size(); ++i) {
      if (d.vertices[i] >= v) return fail(EINVAL, what + ": vertex index out of range");
      if (i > 0 && d.vertices[i] <= d.vertices[i - 1])
        return fail(EINVAL, what + ": vertex indices not ascending");
    }
  }
  return {};
}

void compute_normals(std::span<const float> p, std::span<const uint32_t> tri,
                     std::span<float> n) {
  std::fill(n.begin(), n.end(), 0.0f);
  for (size_t t = 0; t + 2 < tri.size(); t += 3) {
    const float* a = &p[3 * size_t(tri[t])];
    const float* b = &p[3 * size_t(tri[t + 1])];
    const float* c = &p[3 * size_t(tri[t + 2])];
    const float e1[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
    const float e2[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    // Unnormalised cross product = 2 × area × unit normal: area weighting for free.
    const float f[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2],
                        e1[0] * e2[1] - e1[1] * e2[0]};
    for (int k = 0; k < 3; ++k)
      for (int j = 0; j < 3; ++j) n[3 * size_t(tri[t + size_t(k)]) + size_t(j)] += f[j];
  }
  for (size_t i = 0; i + 2 < n.size(); i += 3) {
    const float len = std::sqrt(n[i] * n[i] + n[i + 1] * n[i + 1] + n[i + 2] * n[i + 2]);
    if (len > 1e-12f) {
      n[i] /= len, n[i + 1] /= len, n[i + 2] /= len;
    } else {
      n[i] = 0, n[i + 1] = 0, n[i + 2] = 1;
    }
  }
}

AvatarBlender::AvatarBlender(const AvatarMesh& mesh) {
  const size_t v = size_t(mesh.num_vertices());
  const bool given = !mesh.normals.empty();
  std::vector<float> normals(3 * v);
  if (given)
    normals = mesh.normals;
  else
    compute_normals(mesh.positions, mesh.triangles, normals);
  neutral_.resize(kFloatsPerVertex * v);
  for (size_t i = 0; i < v; ++i) {
    std::memcpy(&neutral_[6 * i], &mesh.positions[3 * i], 3 * sizeof(float));
    std::memcpy(&neutral_[6 * i + 3], &normals[3 * i], 3 * sizeof(float));
  }
  buffer_ = neutral_;
  if (given) {
    for (size_t s = 0; s < mesh.shapes.size(); ++s) {
      const SparseDelta& d = mesh.shapes[s];
      BlendShape& out = shapes_[s];
      out.vertices = d.vertices;
      out.deltas.resize(6 * d.vertices.size(), 0.0f);
      for (size_t i = 0; i < d.vertices.size(); ++i) {
        std::memcpy(&out.deltas[6 * i], &d.offsets[3 * i], 3 * sizeof(float));
        if (!d.normal_offsets.empty())
          std::memcpy(&out.deltas[6 * i + 3], &d.normal_offsets[3 * i], 3 * sizeof(float));
      }
    }
    return;
  }
  std::vector<float> moved(mesh.positions), moved_normals(3 * v);

  std::vector<float> dpos(3 * v, 0.0f);
  std::vector<uint8_t> touched(v, 0);
  for (size_t s = 0; s < mesh.shapes.size(); ++s) {
    const SparseDelta& d = mesh.shapes[s];
    BlendShape& out = shapes_[s];
    if (d.vertices.empty()) continue;
    std::fill(touched.begin(), touched.end(), 0);
    for (size_t i = 0; i < d.vertices.size(); ++i) {
      const size_t vi = d.vertices[i];
      touched[vi] = 1;
      for (int k = 0; k < 3; ++k) {
        dpos[3 * vi + size_t(k)] = d.offsets[3 * i + size_t(k)];
        moved[3 * vi + size_t(k)] = mesh.positions[3 * vi + size_t(k)] + d.offsets[3 * i + size_t(k)];
      }
    }
    // Full recompute per shape: done once at start-up (≈ 52 × a few ms for the ICT head).
    compute_normals(moved, mesh.triangles, moved_normals);
    for (size_t vi = 0; vi < v; ++vi) {
      float dn[3];
      float mag = 0;
      for (int k = 0; k < 3; ++k) {
        dn[k] = moved_normals[3 * vi + size_t(k)] - normals[3 * vi + size_t(k)];
        mag = std::max(mag, std::fabs(dn[k]));
      }
      if (!touched[vi] && mag <= 1e-4f) continue;
      out.vertices.push_back(uint32_t(vi));
      for (int k = 0; k < 3; ++k) out.deltas.push_back(dpos[3 * vi + size_t(k)]);
      for (int k = 0; k < 3; ++k) out.deltas.push_back(dn[k]);
    }
    for (size_t vi : d.vertices) {  // restore the scratch copies for the next shape
      for (int k = 0; k < 3; ++k) {
        dpos[3 * vi + size_t(k)] = 0;
        moved[3 * vi + size_t(k)] = mesh.positions[3 * vi + size_t(k)];
      }
    }
  }
}

void AvatarBlender::blend(std::span<const float, tracker::kNumBlendshapes> weights) {
  std::memcpy(buffer_.data(), neutral_.data(), neutral_.size() * sizeof(float));
  float* out = buffer_.data();
  for (size_t s = 0; s < shapes_.size(); ++s) {
    const float w = weights[s];
    if (std::fabs(w) <= 1e-4f) continue;
    const BlendShape& b = shapes_[s];
    const float* d = b.deltas.data();
    const size_t n = b.vertices.size();
    for (size_t i = 0; i < n; ++i, d += 6) {
      float* o = out + 6 * size_t(b.vertices[i]);
      for (int k = 0; k < 6; ++k) o[k] += w * d[k];
    }
  }
}

}  // namespace facet::output::display
