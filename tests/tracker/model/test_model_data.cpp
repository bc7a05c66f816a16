// Tests on the shared data: the converter is deterministic and the committed model is its output.
#include <gtest/gtest.h>

#include "facet/tracker/fmodel_format.h"
#include "model/ict_converter.h"
#include "model_fixture.h"
#include "test_data.h"

namespace facet::tracker {
namespace {

constexpr const char* kIctNeutral = "ict-facekit/FaceXModel/generic_neutral_mesh.obj";

TEST(IctConverter, DeterministicAndMatchesCommittedModel) {
  FACET_REQUIRE_DATA(kIctNeutral);
  const std::string ict = facet::test::data_dir() + "/ict-facekit";
  IctBuildStats stats;
  auto a = build_from_ict(ict, IctBuildOptions{}, &stats);
  ASSERT_TRUE(a) << a.error().to_string();
  auto b = build_from_ict(ict, IctBuildOptions{}, nullptr);
  ASSERT_TRUE(b);
  const auto ba = FmodelCodec::serialize(*a), bb = FmodelCodec::serialize(*b);
  EXPECT_EQ(ba, bb);
  EXPECT_LE(ba.size(), 8u * 1024 * 1024);
  EXPECT_GT(stats.dropped_polygons, 0);  // the transparent overlays are not in the render mesh
  // The committed model is this build plus calibration: everything but Δ and the fractions agrees.
  const FaceModel& c = test::committed_model();
  EXPECT_EQ(a->landmark_basis().mean, c.landmark_basis().mean);
  EXPECT_EQ(a->landmark_basis().identity, c.landmark_basis().identity);
  EXPECT_EQ(a->landmark_basis().expression, c.landmark_basis().expression);
  EXPECT_EQ(a->contour_basis().expression, c.contour_basis().expression);
  EXPECT_TRUE(std::equal(a->positions().begin(), a->positions().end(), c.positions().begin()));
  EXPECT_TRUE(std::equal(a->triangles().begin(), a->triangles().end(), c.triangles().begin()));
  for (int j = 0; j < kNumIctExpressions; ++j) EXPECT_EQ(a->expression_vertices(j).size(), c.expression_vertices(j).size());
  EXPECT_TRUE(a->landmark_offsets().isZero());
  EXPECT_FALSE(c.landmark_offsets().isZero());
}

TEST(IctConverter, FailsClearlyOnMissingFolder) {
  auto r = build_from_ict("/nonexistent/ict", IctBuildOptions{}, nullptr);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("vertex_indices.json"), std::string::npos) << r.error().message;
}

}  // namespace
}  // namespace facet::tracker
