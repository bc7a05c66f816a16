// AvatarMesh validation and CPU sparse blending (positions and normals).
#include <gtest/gtest.h>

#include <cmath>

#include "facet/output/display/avatar_mesh.h"
#include "test_mesh.h"

namespace facet::output::display {
namespace {

TEST(AvatarMesh, ValidateNamesTheBadField) {
  auto t = test::make_test_mesh();
  ASSERT_TRUE(t.mesh.validate());
  AvatarMesh bad = t.mesh;
  bad.triangles.push_back(uint32_t(bad.num_vertices()));
  bad.triangles.push_back(0);
  bad.triangles.push_back(1);
  auto r = bad.validate();
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("triangles"), std::string::npos);
  bad = t.mesh;
  std::swap(bad.shapes[24].vertices[0], bad.shapes[24].vertices[1]);
  r = bad.validate();
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("jawOpen"), std::string::npos);
  bad = t.mesh;
  bad.materials.pop_back();
  EXPECT_FALSE(bad.validate());
}

TEST(AvatarMesh, NormalsOfAnEllipsoidPointOutward) {
  auto t = test::make_test_mesh();
  AvatarBlender b(t.mesh);
  const auto n = b.neutral();
  // Front-most head vertex (largest z) must have a normal close to +z.
  int best = 0;
  for (int v = 0; v < b.num_vertices(); ++v)
    if (t.mesh.materials[size_t(v)] == Material::kSkin && n[6 * size_t(v) + 2] > n[6 * size_t(best) + 2])
      best = v;
  EXPECT_GT(n[6 * size_t(best) + 5], 0.99f);
}

TEST(AvatarBlender, ZeroWeightsGiveTheNeutralMesh) {
  auto t = test::make_test_mesh();
  AvatarBlender b(t.mesh);
  std::array<float, tracker::kNumBlendshapes> w{};
  w[24] = 1;
  b.blend(w);
  w.fill(0);
  b.blend(w);
  const auto out = b.buffer(), neutral = b.neutral();
  for (size_t i = 0; i < out.size(); ++i) ASSERT_EQ(out[i], neutral[i]) << i;
}

TEST(AvatarBlender, OneShapeMovesExactlyItsVerticesByWeightTimesDelta) {
  auto t = test::make_test_mesh();
  AvatarBlender b(t.mesh);
  for (int s : {0, 8, 24, 43, 50}) {
    std::array<float, tracker::kNumBlendshapes> w{};
    w[size_t(s)] = 0.5f;
    b.blend(w);
    const auto& d = t.mesh.shapes[size_t(s)];
    std::vector<float> expected(t.mesh.positions);
    for (size_t i = 0; i < d.vertices.size(); ++i)
      for (int k = 0; k < 3; ++k) expected[3 * d.vertices[i] + size_t(k)] += 0.5f * d.offsets[3 * i + size_t(k)];
    int moved = 0;
    for (int v = 0; v < b.num_vertices(); ++v) {
      for (int k = 0; k < 3; ++k)
        ASSERT_NEAR(b.buffer()[6 * size_t(v) + size_t(k)], expected[3 * size_t(v) + size_t(k)], 1e-4f)
            << "shape " << s << " vertex " << v;
      moved += b.buffer()[6 * size_t(v)] != b.neutral()[6 * size_t(v)] ||
               b.buffer()[6 * size_t(v) + 1] != b.neutral()[6 * size_t(v) + 1];
    }
    EXPECT_GT(moved, 10) << "shape " << s;
  }
}

TEST(AvatarBlender, NormalDeltasTurnTheNormalsOfAFullShapeIntoItsRecomputedNormals) {
  auto t = test::make_test_mesh();
  AvatarBlender b(t.mesh);
  const int s = 24;  // jawOpen
  std::array<float, tracker::kNumBlendshapes> w{};
  w[s] = 1;
  b.blend(w);
  std::vector<float> moved(t.mesh.positions), normals(moved.size());
  const auto& d = t.mesh.shapes[s];
  for (size_t i = 0; i < d.vertices.size(); ++i)
    for (int k = 0; k < 3; ++k) moved[3 * d.vertices[i] + size_t(k)] += d.offsets[3 * i + size_t(k)];
  compute_normals(moved, t.mesh.triangles, normals);
  for (int v = 0; v < b.num_vertices(); ++v)
    for (int k = 0; k < 3; ++k)
      ASSERT_NEAR(b.buffer()[6 * size_t(v) + 3 + size_t(k)], normals[3 * size_t(v) + size_t(k)], 2e-4f);
}

TEST(AvatarBlender, ShapesAddUp) {
  auto t = test::make_test_mesh();
  AvatarBlender b(t.mesh);
  std::array<float, tracker::kNumBlendshapes> w{};
  w[8] = 1;
  b.blend(w);
  std::vector<float> a(b.buffer().begin(), b.buffer().end());
  w[8] = 0, w[9] = 1;
  b.blend(w);
  std::vector<float> c(b.buffer().begin(), b.buffer().end());
  w[8] = 1;
  b.blend(w);
  for (size_t i = 0; i < a.size(); ++i)
    ASSERT_NEAR(b.buffer()[i], a[i] + c[i] - b.neutral()[i], 1e-4f) << i;
}

}  // namespace
}  // namespace facet::output::display
