// The display level of detail of the ICT head (display_mesh.h): lighter, made of the full mesh's
// own vertices with their own deltas, and deforming like the full mesh under every blendshape.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <string>
#include <unordered_map>
#include <vector>

#include "facet/output/display/display_mesh.h"
#include "facet/output/display/face_model_avatar.h"

namespace facet::output::display {
namespace {

using P3 = std::array<float, 3>;

class DisplayMesh : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    auto full = load_avatar_mesh("");
    ASSERT_TRUE(full) << full.error().to_string();
    full_ = new AvatarMesh(std::move(*full));
    auto d = make_display_mesh(*full_, {}, &stats_);
    ASSERT_TRUE(d) << d.error().to_string();
    display_ = new AvatarMesh(std::move(*d));
    // Display vertex → the full vertex it is (same position and material).
    std::multimap<P3, uint32_t> at;
    for (uint32_t v = 0; v < uint32_t(full_->num_vertices()); ++v) at.insert({pos(*full_, v), v});
    for (uint32_t v = 0; v < uint32_t(display_->num_vertices()); ++v) {
      uint32_t src = UINT32_MAX;
      for (auto [it, end] = at.equal_range(pos(*display_, v)); it != end; ++it)
        if (full_->materials[it->second] == display_->materials[v]) src = it->second;
      source_.push_back(src);
    }
  }
  static void TearDownTestSuite() {
    delete full_;
    delete display_;
  }
  static P3 pos(const AvatarMesh& m, uint32_t v) {
    return {m.positions[3 * v], m.positions[3 * v + 1], m.positions[3 * v + 2]};
  }
  // Dense delta of shape s (V × 3, zero where it does not move).
  static std::vector<float> dense(const AvatarMesh& m, int s) {
    std::vector<float> d(m.positions.size(), 0.0f);
    const SparseDelta& sd = m.shapes[size_t(s)];
    for (size_t i = 0; i < sd.vertices.size(); ++i)
      for (int k = 0; k < 3; ++k) d[3 * sd.vertices[i] + size_t(k)] = sd.offsets[3 * i + size_t(k)];
    return d;
  }

  static AvatarMesh *full_, *display_;
  static DisplayMeshStats stats_;
  static std::vector<uint32_t> source_;
};
AvatarMesh* DisplayMesh::full_ = nullptr;
AvatarMesh* DisplayMesh::display_ = nullptr;
DisplayMeshStats DisplayMesh::stats_;
std::vector<uint32_t> DisplayMesh::source_;

// Closest point of triangle abc to p (Ericson, Real-Time Collision Detection §5.1.5), as
// barycentric weights of a, b, c.
std::array<float, 3> closest_barycentric(const P3& p, const P3& a, const P3& b, const P3& c) {
  auto sub = [](const P3& x, const P3& y) { return P3{x[0] - y[0], x[1] - y[1], x[2] - y[2]}; };
  auto dot = [](const P3& x, const P3& y) { return x[0] * y[0] + x[1] * y[1] + x[2] * y[2]; };
  const P3 ab = sub(b, a), ac = sub(c, a), ap = sub(p, a);
  const float d1 = dot(ab, ap), d2 = dot(ac, ap);
  if (d1 <= 0 && d2 <= 0) return {1, 0, 0};
  const P3 bp = sub(p, b);
  const float d3 = dot(ab, bp), d4 = dot(ac, bp);
  if (d3 >= 0 && d4 <= d3) return {0, 1, 0};
  const float vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const float v = d1 / (d1 - d3);
    return {1 - v, v, 0};
  }
  const P3 cp = sub(p, c);
  const float d5 = dot(ab, cp), d6 = dot(ac, cp);
  if (d6 >= 0 && d5 <= d6) return {0, 0, 1};
  const float vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const float w = d2 / (d2 - d6);
    return {1 - w, 0, w};
  }
  const float va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const float w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return {0, 1 - w, w};
  }
  const float den = 1 / (va + vb + vc), v = vb * den, w = vc * den;
  return {1 - v - w, v, w};
}

TEST_F(DisplayMesh, IsLighterAndDropsOnlyTheEnclosedEyeSpheres) {
  ASSERT_NE(display_, nullptr);
  EXPECT_EQ(stats_.vertices_in, 24591);
  EXPECT_EQ(stats_.triangles_in, 48836);
  EXPECT_EQ(stats_.dropped_triangles, 2 * 1596);  // ICT's two inner eyeball spheres
  EXPECT_EQ(stats_.triangles, display_->num_triangles());
  EXPECT_LT(display_->num_triangles(), full_->num_triangles() * 6 / 10);
  int count_full[kNumMaterials] = {}, count_display[kNumMaterials] = {};
  for (size_t t = 0; t < full_->triangles.size(); t += 3) ++count_full[int(full_->materials[full_->triangles[t]])];
  for (size_t t = 0; t < display_->triangles.size(); t += 3)
    ++count_display[int(display_->materials[display_->triangles[t]])];
  EXPECT_EQ(count_display[int(Material::kPupil)], 0);
  // The eyeball shells (iris and pupil painted from eye_cos) are kept whole.
  EXPECT_EQ(count_display[int(Material::kSclera)], count_full[int(Material::kSclera)]);
  for (Material m : {Material::kSkin, Material::kTeeth, Material::kGumsTongue, Material::kMouthInterior})
    EXPECT_GT(count_display[int(m)], count_full[int(m)] / 10) << "material " << int(m);
}

TEST_F(DisplayMesh, KeepsTheFullMeshsVerticesWithTheirDeltasAndNormals) {
  ASSERT_NE(display_, nullptr);
  for (uint32_t v = 0; v < uint32_t(display_->num_vertices()); ++v) {
    ASSERT_NE(source_[v], UINT32_MAX) << "display vertex " << v << " is not a vertex of the full mesh";
    EXPECT_EQ(display_->lip_weight[v], full_->lip_weight[source_[v]]);
    EXPECT_EQ(display_->eye_cos[v], full_->eye_cos[source_[v]]);
  }
  const AvatarBlender full_blend(*full_);
  ASSERT_EQ(display_->normals.size(), display_->positions.size());
  for (uint32_t v = 0; v < uint32_t(display_->num_vertices()); ++v)
    for (int k = 0; k < 3; ++k)
      ASSERT_FLOAT_EQ(display_->normals[3 * v + size_t(k)], full_blend.neutral()[6 * source_[v] + 3 + size_t(k)]);
  auto amplitude = [](const std::vector<float>& d) {
    float m = 0;
    for (size_t i = 0; i < d.size(); i += 3) m = std::max(m, std::hypot(d[i], d[i + 1], d[i + 2]));
    return m;
  };
  for (int s = 0; s < tracker::kNumBlendshapes; ++s) {
    const auto f = dense(*full_, s), d = dense(*display_, s);
    for (uint32_t v = 0; v < uint32_t(display_->num_vertices()); ++v)
      for (int k = 0; k < 3; ++k)
        ASSERT_EQ(d[3 * v + size_t(k)], f[3 * source_[v] + size_t(k)]) << tracker::kArkitNames[size_t(s)];
    EXPECT_EQ(amplitude(d), amplitude(f)) << tracker::kArkitNames[size_t(s)] << ": its most moved vertex is kept";
  }
}

// Every full-mesh vertex of the face and head, moved by every shape at weight 1, stays close to
// the display mesh moved the same way (at the point of the display surface nearest to it at rest).
TEST_F(DisplayMesh, DeformsLikeTheFullMesh) {
  ASSERT_NE(display_, nullptr);
  // Display triangles binned on a 6 mm grid by their bounding boxes.
  constexpr float kCell = 6;
  auto cell = [](float x) { return int(std::floor(x / kCell)); };
  auto key = [](int x, int y, int z) { return (int64_t(x + 1000) << 40) | (int64_t(y + 1000) << 20) | int64_t(z + 1000); };
  std::unordered_map<int64_t, std::vector<uint32_t>> grid;
  const auto& tri = display_->triangles;
  for (uint32_t t = 0; t < uint32_t(tri.size() / 3); ++t) {
    int lo[3], hi[3];
    for (int k = 0; k < 3; ++k) {
      float a = 1e9f, b = -1e9f;
      for (int j = 0; j < 3; ++j) {
        a = std::min(a, display_->positions[3 * tri[3 * t + size_t(j)] + size_t(k)]);
        b = std::max(b, display_->positions[3 * tri[3 * t + size_t(j)] + size_t(k)]);
      }
      lo[k] = cell(a), hi[k] = cell(b);
    }
    for (int x = lo[0]; x <= hi[0]; ++x)
      for (int y = lo[1]; y <= hi[1]; ++y)
        for (int z = lo[2]; z <= hi[2]; ++z) grid[key(x, y, z)].push_back(t);
  }
  // Per full skin vertex: the nearest display triangle (same material) and the barycentrics there.
  struct Anchor {
    uint32_t full, t;
    std::array<float, 3> b;
  };
  std::vector<Anchor> anchors;
  std::vector<float> rest_error;
  // Facing the same way as the vertex's own surface: closed lips (and eyelids) touch, and the
  // other lip is not where a lip vertex is.
  const AvatarBlender full_blend(*full_);
  const auto full_normals = full_blend.neutral();
  for (uint32_t u = 0; u < uint32_t(full_->num_vertices()); ++u) {
    const Material m = full_->materials[u];
    if (m != Material::kSkin) continue;
    const P3 p = pos(*full_, u);
    float best = 1e9f;
    Anchor a{u, UINT32_MAX, {}};
    for (int x = cell(p[0]) - 1; x <= cell(p[0]) + 1; ++x)
      for (int y = cell(p[1]) - 1; y <= cell(p[1]) + 1; ++y)
        for (int z = cell(p[2]) - 1; z <= cell(p[2]) + 1; ++z) {
          auto it = grid.find(key(x, y, z));
          if (it == grid.end()) continue;
          for (uint32_t t : it->second) {
            if (display_->materials[tri[3 * t]] != m) continue;
            const P3 v0 = pos(*display_, tri[3 * t]), v1 = pos(*display_, tri[3 * t + 1]),
                     v2 = pos(*display_, tri[3 * t + 2]);
            const P3 e1{v1[0] - v0[0], v1[1] - v0[1], v1[2] - v0[2]}, e2{v2[0] - v0[0], v2[1] - v0[1], v2[2] - v0[2]};
            const P3 n{e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
            const float* nu = &full_normals[6 * size_t(u) + 3];
            if (n[0] * nu[0] + n[1] * nu[1] + n[2] * nu[2] < 0.3f * std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]))
              continue;
            const auto b = closest_barycentric(p, v0, v1, v2);
            float d2 = 0;
            for (int k = 0; k < 3; ++k) {
              const float q = b[0] * v0[size_t(k)] + b[1] * v1[size_t(k)] + b[2] * v2[size_t(k)];
              d2 += (q - p[size_t(k)]) * (q - p[size_t(k)]);
            }
            if (d2 < best) best = d2, a.t = t, a.b = b;
          }
        }
    ASSERT_NE(a.t, UINT32_MAX) << "no display triangle near full vertex " << u;
    anchors.push_back(a);
    rest_error.push_back(std::sqrt(best));
  }
  auto p99 = [](std::vector<float> v) {
    std::sort(v.begin(), v.end());
    return v[size_t(0.99 * double(v.size() - 1))];
  };
  const float rest_max = *std::max_element(rest_error.begin(), rest_error.end());
  // Measured: p99 0.33 mm, max 0.51 mm (the quadric bound of DisplayMeshOptions, 1 mm).
  EXPECT_LT(p99(rest_error), 0.4f) << "display surface away from the full one at rest";
  EXPECT_LT(rest_max, 1.0f);

  for (int s = 0; s < tracker::kNumBlendshapes; ++s) {
    const auto f = dense(*full_, s), d = dense(*display_, s);
    std::vector<float> err;
    err.reserve(anchors.size());
    float moved = 0;
    for (const Anchor& a : anchors) {
      float e2 = 0, m2 = 0;
      for (int k = 0; k < 3; ++k) {
        float q = 0;
        for (int j = 0; j < 3; ++j) {
          const uint32_t v = tri[3 * a.t + size_t(j)];
          q += a.b[size_t(j)] * (display_->positions[3 * v + size_t(k)] + d[3 * v + size_t(k)]);
        }
        const float target = full_->positions[3 * a.full + size_t(k)] + f[3 * a.full + size_t(k)];
        e2 += (q - target) * (q - target);
        m2 += f[3 * a.full + size_t(k)] * f[3 * a.full + size_t(k)];
      }
      err.push_back(std::sqrt(e2));
      moved = std::max(moved, std::sqrt(m2));
    }
    if (moved == 0) continue;  // tongueOut
    const std::string name(tracker::kArkitNames[size_t(s)]);
    // Measured: p99 ≤ 0.35 mm (the rest error), max ≤ 0.95 mm (eyeBlink) for shapes moving
    // the skin by up to 42 mm (jawOpen).
    EXPECT_LT(p99(err), 0.45f) << name << " (moves up to " << moved << " mm)";
    EXPECT_LT(*std::max_element(err.begin(), err.end()), 1.5f) << name;
  }
}

}  // namespace
}  // namespace facet::output::display
