#include "test_mesh.h"

#include <cmath>

namespace facet::test {
namespace {

using output::display::AvatarMesh;
using output::display::Material;

// Appends a UV ellipsoid (centre c, radii r) with `rings` × `segments` quads.
void add_ellipsoid(AvatarMesh& m, const float c[3], const float r[3], int rings, int segments,
                   Material mat) {
  const uint32_t base = uint32_t(m.num_vertices());
  const float pi = 3.14159265f;
  for (int i = 0; i <= rings; ++i) {
    const float th = pi * float(i) / float(rings);  // from +y down
    for (int j = 0; j <= segments; ++j) {
      const float ph = 2 * pi * float(j) / float(segments);
      m.positions.push_back(c[0] + r[0] * std::sin(th) * std::sin(ph));
      m.positions.push_back(c[1] + r[1] * std::cos(th));
      m.positions.push_back(c[2] + r[2] * std::sin(th) * std::cos(ph));  // ph = 0 faces +z
      m.materials.push_back(mat);
    }
  }
  for (int i = 0; i < rings; ++i)
    for (int j = 0; j < segments; ++j) {
      const uint32_t a = base + uint32_t(i * (segments + 1) + j), b = a + uint32_t(segments + 1);
      m.triangles.insert(m.triangles.end(), {a, b, a + 1, a + 1, b, b + 1});
    }
}

}  // namespace

TestMesh make_test_mesh() {
  TestMesh t;
  AvatarMesh& m = t.mesh;
  const float head_c[3] = {0, -20, -40}, head_r[3] = {75, 105, 90};
  add_ellipsoid(m, head_c, head_r, 48, 64, Material::kSkin);
  const int head_vertices = m.num_vertices();
  const float eye_l[3] = {33, 0, 38}, eye_r[3] = {-33, 0, 38}, eye_rad[3] = {12, 12, 12};
  add_ellipsoid(m, eye_l, eye_rad, 12, 16, Material::kSclera);
  add_ellipsoid(m, eye_r, eye_rad, 12, 16, Material::kSclera);

  // Shape s: a bump centred on the front of the head at a deterministic spot; Left shapes on the
  // +x side (the subject's left, DESIGN §3). jawOpen moves the lower face down.
  t.radius_mm = 28;
  const float pi = 3.14159265f;
  for (int s = 0; s < tracker::kNumBlendshapes; ++s) {
    const std::string_view name = tracker::kArkitNames[size_t(s)];
    const float side = name.ends_with("Left") ? 1.0f : name.ends_with("Right") ? -1.0f : 0.0f;
    const float ph = side * (0.35f + 0.04f * float(s % 5));       // around the vertical axis
    const float th = pi * (0.30f + 0.45f * float(s) / 52.0f);     // down from the top
    auto& c = t.centres[size_t(s)];
    c = {head_c[0] + head_r[0] * std::sin(th) * std::sin(ph), head_c[1] + head_r[1] * std::cos(th),
         head_c[2] + head_r[2] * std::sin(th) * std::cos(ph)};
    auto& d = m.shapes[size_t(s)];
    for (int v = 0; v < head_vertices; ++v) {
      const float* p = &m.positions[3 * size_t(v)];
      const float dx = p[0] - c[0], dy = p[1] - c[1], dz = p[2] - c[2];
      const float r2 = dx * dx + dy * dy + dz * dz;
      if (r2 >= t.radius_mm * t.radius_mm) continue;
      const float f = 1 - r2 / (t.radius_mm * t.radius_mm);
      d.vertices.push_back(uint32_t(v));
      if (name == "jawOpen") {
        d.offsets.insert(d.offsets.end(), {0, -18 * f, -4 * f});
      } else {  // push outward along the ellipsoid normal
        float n[3] = {(p[0] - head_c[0]) / (head_r[0] * head_r[0]),
                      (p[1] - head_c[1]) / (head_r[1] * head_r[1]),
                      (p[2] - head_c[2]) / (head_r[2] * head_r[2])};
        const float l = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        for (float& x : n) x *= 8 * f / l;
        d.offsets.insert(d.offsets.end(), {n[0], n[1], n[2]});
      }
    }
  }
  return t;
}

}  // namespace facet::test
