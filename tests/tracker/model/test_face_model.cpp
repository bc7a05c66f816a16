// FaceModel: the committed model's content and conventions, the ARKit table, the loader's checks.
#include <gtest/gtest.h>

#include <cstring>
#include <fstream>
#include <iterator>

#include "facet/tracker/face_model.h"
#include "model/fits_file.h"
#include "facet/tracker/fmodel_format.h"
#include "model_fixture.h"

namespace facet::tracker {
namespace {

using test::committed_model;

std::vector<uint8_t> committed_bytes() {
  std::ifstream f(default_face_model_path(), std::ios::binary);
  return std::vector<uint8_t>((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

TEST(FaceModel, CommittedModelShape) {
  const FaceModel& m = committed_model();
  EXPECT_EQ(m.version(), 1u);
  EXPECT_EQ(m.num_identity(), 50);
  EXPECT_EQ(m.landmark_basis().size(), kNumLandmarks);
  EXPECT_EQ(m.contour_basis().size(), 2 * kNumContourCandidates);
  EXPECT_EQ(m.num_vertices(), 24591);
  EXPECT_GT(m.num_triangles(), 40000);
  EXPECT_EQ(m.normals().size(), m.positions().size());
  EXPECT_LE(committed_bytes().size(), 8u * 1024 * 1024);
  EXPECT_EQ(m.landmark_vertices()[8], 966u);  // README: chin
  EXPECT_EQ(m.contour_vertices()[0], 1280u);
  EXPECT_EQ(m.contour_vertices()[33], 3498u);
}

TEST(FaceModel, HeadFrameIsMillimetresAtEyeMidpoint) {
  const PointBasis& b = committed_model().landmark_basis();
  const Eigen::Vector3d r = b.mean.segment<3>(3 * 36), l = b.mean.segment<3>(3 * 45);
  EXPECT_NEAR((r - l).norm(), 89.2, 0.2);     // 8.92 cm in ICT
  EXPECT_NEAR((r + l).norm() / 2, 0.0, 1e-4);  // origin between the outer eye corners (Δ excluded)
  EXPECT_LT(r.x(), 0);                         // subject's right = −x
  EXPECT_GT(l.x(), 0);
  EXPECT_GT(b.mean[3 * 30 + 2], 20);           // nose tip toward +z
  EXPECT_LT(b.mean[3 * 8 + 1], -80);           // chin well below the eyes (y up)
}

TEST(FaceModel, EyeBlinkLeftMovesLandmarks42To47OnPlusX) {
  const PointBasis& b = committed_model().landmark_basis();
  const int j = ict_index("eyeBlink_L");
  ASSERT_GE(j, 0);
  double left = 0, right = 0;
  for (int k = 36; k < 48; ++k) {
    const double d = b.expression.col(j).segment<3>(3 * k).norm();
    (k >= 42 ? left : right) = std::max(k >= 42 ? left : right, d);
    if (k >= 42) {
      EXPECT_GT(b.mean[3 * k], 0) << k;
    }
  }
  EXPECT_GT(left, 3.0);  // mm: the lid closes
  EXPECT_LT(right, 0.1 * left);
  // Mesh: the blink deltas sit on the +x side.
  const auto idx = committed_model().expression_vertices(j);
  const auto pos = committed_model().positions();
  ASSERT_FALSE(idx.empty());
  const auto d = committed_model().expression_deltas(j);
  double wx = 0, w = 0;
  for (size_t i = 0; i < idx.size(); ++i) {
    const double mag = Eigen::Vector3f(&d[3 * i]).norm();
    wx += mag * pos[3 * idx[i]];
    w += mag;
  }
  EXPECT_GT(wx / w, 25);  // mm; ICT README: centred at x ≈ +3.3 cm
}

TEST(FaceModel, ArkitTableByName) {
  auto src = [](std::string_view arkit) { return kArkitFromIct[size_t(arkit_index(arkit))]; };
  EXPECT_EQ(src("browInnerUp").a, ict_index("browInnerUp_L"));
  EXPECT_EQ(src("browInnerUp").b, ict_index("browInnerUp_R"));
  EXPECT_EQ(src("cheekPuff").a, ict_index("cheekPuff_L"));
  EXPECT_EQ(src("cheekPuff").b, ict_index("cheekPuff_R"));
  EXPECT_EQ(src("tongueOut").a, -1);
  EXPECT_EQ(src("jawOpen").a, ict_index("jawOpen"));
  EXPECT_EQ(src("mouthClose").a, ict_index("mouthClose"));
  // Every other ARKit name maps to the ICT name with Left/Right → _L/_R, one to one.
  int mapped = 0;
  for (int k = 0; k < kNumBlendshapes; ++k) {
    std::string n(kArkitNames[size_t(k)]);
    if (n == "browInnerUp" || n == "cheekPuff" || n == "tongueOut") continue;
    // Sided shapes: Left/Right → _L/_R; directional ones (jawLeft, mouthRight) keep their name.
    if (n.ends_with("Left") && ict_index(n.substr(0, n.size() - 4) + "_L") >= 0) n = n.substr(0, n.size() - 4) + "_L";
    if (n.ends_with("Right") && ict_index(n.substr(0, n.size() - 5) + "_R") >= 0) n = n.substr(0, n.size() - 5) + "_R";
    EXPECT_EQ(kArkitFromIct[size_t(k)].a, ict_index(n)) << kArkitNames[size_t(k)];
    EXPECT_EQ(kArkitFromIct[size_t(k)].b, -1) << kArkitNames[size_t(k)];
    ++mapped;
  }
  EXPECT_EQ(mapped, 49);
  std::array<double, kNumIctExpressions> e{};
  e[size_t(ict_index("eyeBlink_L"))] = 1.0;
  e[size_t(ict_index("browInnerUp_R"))] = 0.6;
  e[size_t(ict_index("jawOpen"))] = 1.4;  // clamped
  const auto a = ict_to_arkit(e);
  EXPECT_FLOAT_EQ(a[size_t(arkit_index("eyeBlinkLeft"))], 1.0f);
  EXPECT_FLOAT_EQ(a[size_t(arkit_index("eyeBlinkRight"))], 0.0f);
  EXPECT_FLOAT_EQ(a[size_t(arkit_index("browInnerUp"))], 0.3f);
  EXPECT_FLOAT_EQ(a[size_t(arkit_index("jawOpen"))], 1.0f);
}

TEST(FaceModel, MirrorTable) {
  for (int k = 0; k < kNumLandmarks; ++k) EXPECT_EQ(kMirrorLandmark[size_t(kMirrorLandmark[size_t(k)])], k);
  EXPECT_EQ(kMirrorLandmark[36], 45);
  EXPECT_EQ(kMirrorLandmark[48], 54);
  EXPECT_EQ(kMirrorLandmark[30], 30);
  // The calibrated offsets are mirror symmetric.
  const Eigen::VectorXd& d = committed_model().landmark_offsets();
  for (int k = 0; k < kNumLandmarks; ++k) {
    const int m = kMirrorLandmark[size_t(k)];
    EXPECT_NEAR(d[3 * k], -d[3 * m], 1e-4);
    EXPECT_NEAR(d[3 * k + 1], d[3 * m + 1], 1e-4);
  }
}

TEST(FaceModel, SerializeRoundTripIsBitIdentical) {
  const auto bytes = committed_bytes();
  const auto again = FmodelCodec::serialize(committed_model());
  EXPECT_EQ(bytes, again);
}

TEST(FaceModel, DeformAppliesSparseDeltas) {
  const FaceModel& m = committed_model();
  std::array<double, kNumIctExpressions> e{};
  const int j = ict_index("jawOpen");
  e[size_t(j)] = 1.0;
  std::vector<float> out;
  m.deform(e, out);
  ASSERT_EQ(out.size(), m.positions().size());
  const uint32_t chin = 966;
  EXPECT_LT(out[3 * chin + 1] - m.positions()[3 * chin + 1], -20.f);  // jaw drops by > 2 cm
}

// --- loader robustness -------------------------------------------------------------------------

void patch_crc(std::vector<uint8_t>& b) {
  const uint32_t c = crc32(std::span<const uint8_t>(b).subspan(16));
  std::memcpy(&b[12], &c, 4);
}

TEST(FaceModelLoader, RejectsTruncated) {
  const auto bytes = committed_bytes();
  for (size_t n : {size_t(0), size_t(3), size_t(15), size_t(16), size_t(40), bytes.size() / 2, bytes.size() - 1}) {
    auto r = FaceModel::parse(std::span<const uint8_t>(bytes.data(), n), "t.fmodel");
    ASSERT_FALSE(r) << n;
    EXPECT_NE(r.error().message.find("t.fmodel"), std::string::npos);
  }
}

TEST(FaceModelLoader, RejectsCorruptAndForeign) {
  auto bytes = committed_bytes();
  bytes[bytes.size() / 3] ^= 0x40;
  auto r = FaceModel::parse(bytes);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("checksum"), std::string::npos) << r.error().message;
  auto b2 = committed_bytes();
  b2[0] = 'X';
  EXPECT_NE(FaceModel::parse(b2).error().message.find("magic"), std::string::npos);
  auto b3 = committed_bytes();
  b3[4] = 9;
  EXPECT_NE(FaceModel::parse(b3).error().message.find("version"), std::string::npos);
  EXPECT_FALSE(FaceModel::load("/nonexistent/face.fmodel"));
}

TEST(FaceModelLoader, RejectsOversizedCounts) {
  struct Case {
    size_t offset;
    uint32_t value;
    const char* needle;
  };
  // Payload starts at 16: K, E, L, C, V, T.
  for (const Case& c : {Case{16, 1000000, "identity mode count"}, Case{20, 54, "expression count"},
                        Case{24, 69, "landmark count"}, Case{28, 35, "contour count"},
                        Case{32, 0xFFFFFFFFu, "vertex count"}, Case{36, 0x7FFFFFFFu, "triangle count"},
                        Case{16, 60, "truncated"}}) {
    auto b = committed_bytes();
    std::memcpy(&b[c.offset], &c.value, 4);
    patch_crc(b);  // a consistent checksum: the count checks must catch it
    auto r = FaceModel::parse(b);
    ASSERT_FALSE(r) << c.needle;
    EXPECT_NE(r.error().message.find(c.needle), std::string::npos) << r.error().message;
  }
}

TEST(FaceModelLoader, SurvivesByteFlipsEverywhere) {
  // Fuzz-style sweep with a fixed checksum: each flip must yield an error or a valid model, never a crash.
  const auto orig = committed_bytes();
  int rejected = 0;
  for (size_t pos = 16; pos < 16 + 6 * 4 + 600; pos += 29) {
    auto b = orig;
    b[pos] ^= 0xA5;
    patch_crc(b);
    auto r = FaceModel::parse(b);
    if (!r) ++rejected;
  }
  EXPECT_GT(rejected, 0);
}

}  // namespace
}  // namespace facet::tracker
