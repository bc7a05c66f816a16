// The ICT head as an avatar (shipped tracker/models/face.fmodel): each ARKit blendshape moves the
// mesh in its own region only, on the correct side (DESIGN §3: Left = the subject's left = +x) —
// on the full mesh and on the display mesh the renderer draws (display_mesh.h), which must also
// deform like the full one.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "facet/output/display/avatar_display.h"
#include "facet/output/display/display_mesh.h"
#include "facet/output/display/face_model_avatar.h"
#include "facet/output/display/renderer.h"

namespace facet::output::display {
namespace {

class FaceAvatar : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    auto model = tracker::FaceModel::load(shipped_face_model_path());
    ASSERT_TRUE(model) << model.error().to_string();
    auto mesh = avatar_mesh_from_model(*model);
    ASSERT_TRUE(mesh) << mesh.error().to_string();
    mesh_ = new AvatarMesh(std::move(*mesh));
    auto display = make_display_mesh(*mesh_, {}, &stats_);
    ASSERT_TRUE(display) << display.error().to_string();
    display_ = new AvatarMesh(std::move(*display));
    const auto pos = model->positions();
    auto centre = [&](int first, int last) {
      std::array<float, 3> c{0, 0, 0};
      for (int k = first; k <= last; ++k)
        for (int j = 0; j < 3; ++j) c[size_t(j)] += pos[3 * model->landmark_vertices()[size_t(k)] + size_t(j)];
      for (float& x : c) x /= float(last - first + 1);
      return c;
    };
    eye_right_ = centre(36, 41), eye_left_ = centre(42, 47);
    nose_tip_ = centre(30, 30), mouth_ = centre(48, 67), chin_ = centre(8, 8);
  }
  static void TearDownTestSuite() {
    delete mesh_;
    delete display_;
  }
  static void expect_shapes_in_their_regions(const AvatarMesh& mesh);

  static AvatarMesh* mesh_;
  static AvatarMesh* display_;
  static DisplayMeshStats stats_;
  static std::array<float, 3> eye_left_, eye_right_, nose_tip_, mouth_, chin_;
};
AvatarMesh* FaceAvatar::mesh_ = nullptr;
AvatarMesh* FaceAvatar::display_ = nullptr;
DisplayMeshStats FaceAvatar::stats_;
std::array<float, 3> FaceAvatar::eye_left_, FaceAvatar::eye_right_, FaceAvatar::nose_tip_,
    FaceAvatar::mouth_, FaceAvatar::chin_;

float dist(const float* p, const std::array<float, 3>& c) {
  return std::sqrt((p[0] - c[0]) * (p[0] - c[0]) + (p[1] - c[1]) * (p[1] - c[1]) + (p[2] - c[2]) * (p[2] - c[2]));
}

TEST_F(FaceAvatar, MeshHasTheHeadPartsAndMaterials) {
  ASSERT_NE(mesh_, nullptr);
  EXPECT_EQ(mesh_->num_vertices(), 24591);  // ICT up to the right eyeball (overlays dropped)
  int counts[kNumMaterials] = {};
  for (Material m : mesh_->materials) ++counts[int(m)];
  EXPECT_GT(counts[int(Material::kSkin)], 10000);
  EXPECT_GT(counts[int(Material::kTeeth)], 1000);
  EXPECT_GT(counts[int(Material::kMouthInterior)], 1000);
  EXPECT_GT(counts[int(Material::kSclera)], 1000);
  int lips = 0, eyes = 0;
  for (float w : mesh_->lip_weight) lips += w > 0.5f;
  for (float c : mesh_->eye_cos) eyes += c > 0.87f;  // inside the iris
  EXPECT_GT(lips, 100);
  EXPECT_GT(eyes, 20);
}

void FaceAvatar::expect_shapes_in_their_regions(const AvatarMesh& mesh) {
  const float eye_y = (eye_left_[1] + eye_right_[1]) / 2;
  for (int s = 0; s < tracker::kNumBlendshapes; ++s) {
    const std::string name(tracker::kArkitNames[size_t(s)]);
    const SparseDelta& d = mesh.shapes[size_t(s)];
    if (name == "tongueOut") {
      EXPECT_TRUE(d.vertices.empty()) << "not tracked, no ICT source";
      continue;
    }
    ASSERT_FALSE(d.vertices.empty()) << name;
    float max_len = 0;
    for (size_t i = 0; i < d.vertices.size(); ++i)
      max_len = std::max(max_len, std::hypot(d.offsets[3 * i], d.offsets[3 * i + 1], d.offsets[3 * i + 2]));
    EXPECT_GT(max_len, 1.0f) << name << " barely moves";
    // jawLeft/Right and mouthLeft/Right move the whole jaw or mouth sideways: their side is the
    // direction of motion (checked below), not where they act.
    const bool sideways = name == "jawLeft" || name == "jawRight" || name == "mouthLeft" || name == "mouthRight";
    const bool left = !sideways && name.ends_with("Left"), right = !sideways && name.ends_with("Right");
    const bool eye = name.starts_with("eye"), brow = name.starts_with("brow");
    const bool lower = name.starts_with("mouth") || name.starts_with("jaw") || name == "cheekPuff";
    // Significant vertices (≥ 25 % of the shape's largest displacement) and where they are.
    int n = 0, wrong_side = 0, outside = 0;
    double wx = 0, w = 0, dx = 0;
    for (size_t i = 0; i < d.vertices.size(); ++i) {
      const float len = std::hypot(d.offsets[3 * i], d.offsets[3 * i + 1], d.offsets[3 * i + 2]);
      const float* p = &mesh.positions[3 * size_t(d.vertices[i])];
      wx += double(len) * p[0], w += len, dx += d.offsets[3 * i];
      if (len < 0.25f * max_len) continue;
      ++n;
      // A midline margin: shapes of one side spill a little across the philtrum and chin.
      if ((left && p[0] < -12.0f) || (right && p[0] > 12.0f)) ++wrong_side;
      // Regions: lower-face shapes stay below the eyes; upper-face shapes above the mouth, except
      // the mid-face ones (cheekSquint, noseSneer lift the cheeks and the upper lip, ICT's as
      // ARKit's), which stay off the chin and the forehead; eye shapes around their eye,
      // brow shapes above the nose tip.
      const bool mid = name.starts_with("cheekSquint") || name.starts_with("noseSneer");
      bool in = true;
      if (lower) in = p[1] < eye_y;
      else if (mid) in = p[1] > chin_[1] + 5.0f && p[1] < eye_y + 50.0f;
      else in = p[1] > mouth_[1];
      if (eye) in = in && dist(p, left ? eye_left_ : eye_right_) < 50.0f;
      if (brow) in = in && p[1] > nose_tip_[1];
      outside += !in;
    }
    ASSERT_GT(n, 0) << name;
    EXPECT_EQ(outside, 0) << name << ": " << outside << " of " << n << " strongly moved vertices outside its region";
    EXPECT_EQ(wrong_side, 0) << name << ": " << wrong_side << " of " << n << " on the other side";
    const double cx = wx / w;
    if (sideways) {  // Left = toward the subject's left = +x (DESIGN §3)
      if (name.ends_with("Left")) {
        EXPECT_GT(dx, 0.0) << name << " moves toward x " << dx;
      } else {
        EXPECT_LT(dx, 0.0) << name << " moves toward x " << dx;
      }
    }
    if (left) {
      EXPECT_GT(cx, 5.0) << name << " centred at x = " << cx << " mm";
    }
    if (right) {
      EXPECT_LT(cx, -5.0) << name << " centred at x = " << cx << " mm";
    }
  }
}

TEST_F(FaceAvatar, EveryTrackedShapeMovesOnlyItsRegionAndSide) {
  ASSERT_NE(mesh_, nullptr);
  expect_shapes_in_their_regions(*mesh_);
}

TEST_F(FaceAvatar, OnTheDisplayMeshToo) {
  ASSERT_NE(display_, nullptr);
  expect_shapes_in_their_regions(*display_);
}

TEST_F(FaceAvatar, MergedArkitShapesAreTheSumOfBothSides) {
  ASSERT_NE(mesh_, nullptr);
  auto model = tracker::FaceModel::load(shipped_face_model_path());
  ASSERT_TRUE(model);
  const int s = tracker::arkit_index("browInnerUp");
  const auto src = tracker::kArkitFromIct[size_t(s)];
  ASSERT_GE(src.b, 0);
  const SparseDelta& d = mesh_->shapes[size_t(s)];
  EXPECT_EQ(d.vertices.size() >= model->expression_vertices(src.a).size(), true);
  // At a vertex only the left shape moves, the merged delta equals the left one.
  const auto va = model->expression_vertices(src.a);
  const auto da = model->expression_deltas(src.a);
  const auto vb = model->expression_vertices(src.b);
  size_t checked = 0;
  for (size_t i = 0; i < va.size() && checked < 50; ++i) {
    if (std::binary_search(vb.begin(), vb.end(), va[i])) continue;
    const auto it = std::lower_bound(d.vertices.begin(), d.vertices.end(), va[i]);
    ASSERT_TRUE(it != d.vertices.end() && *it == va[i]);
    const size_t k = size_t(it - d.vertices.begin());
    for (int j = 0; j < 3; ++j) EXPECT_FLOAT_EQ(d.offsets[3 * k + size_t(j)], da[3 * i + size_t(j)]);
    ++checked;
  }
  EXPECT_GT(checked, 0u);
}

// ICT's mouthClose closes the lips of an open jaw: with more mouthClose than jawOpen the lips
// pass through each other (the distortion of out/avatar.mp4); constrain_weights() prevents it.
TEST_F(FaceAvatar, MouthCloseBeyondJawOpenCrossesTheLipsUnlessConstrained) {
  ASSERT_NE(mesh_, nullptr);
  auto model = tracker::FaceModel::load(shipped_face_model_path());
  ASSERT_TRUE(model);
  const auto lm = model->landmark_vertices();
  // Inner lip midpoints: landmark 62 (upper) and 66 (lower); y up, mm.
  auto lip_gap = [&](const std::array<float, tracker::kNumBlendshapes>& w) {
    float y[2] = {0, 0};
    const uint32_t v[2] = {lm[62], lm[66]};
    for (int k = 0; k < 2; ++k) {
      y[k] = mesh_->positions[3 * size_t(v[k]) + 1];
      for (int s = 0; s < tracker::kNumBlendshapes; ++s) {
        const SparseDelta& d = mesh_->shapes[size_t(s)];
        const auto it = std::lower_bound(d.vertices.begin(), d.vertices.end(), v[k]);
        if (it != d.vertices.end() && *it == v[k]) y[k] += w[size_t(s)] * d.offsets[3 * size_t(it - d.vertices.begin()) + 1];
      }
    }
    return y[0] - y[1];
  };
  std::array<float, tracker::kNumBlendshapes> w{};
  const size_t jaw = size_t(tracker::arkit_index("jawOpen")), close = size_t(tracker::arkit_index("mouthClose"));
  // Measured: gap ≈ 0.8 + 32.8·jawOpen − 38.9·mouthClose mm (linear in both).
  EXPECT_NEAR(lip_gap(w), 0.0f, 1.5f) << "closed at rest";
  w[jaw] = 0.3f;
  EXPECT_GT(lip_gap(w), 8.0f) << "jawOpen opens the lips";
  w[close] = 1;
  EXPECT_LT(lip_gap(w), -20.0f) << "the upper lip ends far below the lower one";
  constrain_weights(w);
  EXPECT_FLOAT_EQ(w[close], 0.3f);
  EXPECT_GT(lip_gap(w), -2.0f);
  w[jaw] = 1.7f, w[close] = -0.2f;
  constrain_weights(w);
  EXPECT_EQ(w[jaw], 1.0f);
  EXPECT_EQ(w[close], 0.0f);
}

// The eyeballs the renderer turns (AvatarMesh::eyeball, eye_centres): every eyeball vertex is
// tagged with its side (left = +x), nothing else is, and each centre lies behind its eye's
// landmarks, inside the eyeball, about equally far from all its shell's vertices (a sphere:
// ICT's is ≈ 15.8 mm in radius with a ≈ 1 mm cornea) — on the full and on the display mesh.
TEST_F(FaceAvatar, EyeballsAreTaggedWithTheirSideAndCentre) {
  for (const AvatarMesh* m : {mesh_, display_}) {
    ASSERT_EQ(m->eyeball.size(), size_t(m->num_vertices()));
    int tagged[3] = {};
    for (int side = 0; side < 2; ++side) {
      const auto& c = m->eye_centres[size_t(side)];
      const auto& lm = side == 0 ? eye_left_ : eye_right_;
      EXPECT_NEAR(c[0], lm[0], 4.0f);
      EXPECT_NEAR(c[1], lm[1], 4.0f);
      EXPECT_LT(c[2], lm[2] - 5.0f);  // behind the eye opening
      float rmin = 1e9f, rmax = 0;
      for (int v = 0; v < m->num_vertices(); ++v)
        if (m->eyeball[size_t(v)] == side + 1 && m->eye_cos[size_t(v)] > -1.5f) {
          const float r = dist(&m->positions[3 * size_t(v)], c);
          rmin = std::min(rmin, r), rmax = std::max(rmax, r);
        }
      EXPECT_GT(rmin, 13.0f);
      EXPECT_LT(rmax, 18.0f);
    }
    for (int v = 0; v < m->num_vertices(); ++v) {
      const uint8_t e = m->eyeball[size_t(v)];
      ++tagged[e];
      const Material mat = m->materials[size_t(v)];
      EXPECT_EQ(e != 0, mat == Material::kSclera || mat == Material::kPupil) << "vertex " << v;
      if (e) {
        EXPECT_EQ(m->positions[3 * size_t(v)] > 0, e == 1) << "vertex " << v;
      }
    }
    EXPECT_GT(tagged[1], 700);
    EXPECT_EQ(tagged[1], tagged[2]);
  }
}

// The eyeLook* weights as the eye rotations the renderer applies (the tracker's 30° / 25° scale).
TEST(EyeGaze, FromTheEyeLookWeights) {
  std::array<float, tracker::kNumBlendshapes> w{};
  auto set = [&](const char* n, float x) { w[size_t(tracker::arkit_index(n))] = x; };
  auto g = eye_gaze_from_weights(w);
  EXPECT_EQ(g[0].yaw_deg, 0);
  EXPECT_EQ(g[1].pitch_deg, 0);
  set("eyeLookOutLeft", 0.5f), set("eyeLookInRight", 1), set("eyeLookUpLeft", 0.2f), set("eyeLookDownRight", 0.4f);
  g = eye_gaze_from_weights(w);
  EXPECT_FLOAT_EQ(g[0].yaw_deg, 15);   // both toward the subject's left
  EXPECT_FLOAT_EQ(g[1].yaw_deg, 30);
  EXPECT_FLOAT_EQ(g[0].pitch_deg, 5);  // up
  EXPECT_FLOAT_EQ(g[1].pitch_deg, -10);
  set("eyeLookInLeft", 0.5f), set("eyeLookOutRight", 1);
  g = eye_gaze_from_weights(w);
  EXPECT_FLOAT_EQ(g[0].yaw_deg, 0);
  EXPECT_FLOAT_EQ(g[1].yaw_deg, 0);
}

}  // namespace
}  // namespace facet::output::display
