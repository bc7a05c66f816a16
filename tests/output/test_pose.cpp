#include <gtest/gtest.h>

#include "facet/output/pose.h"
#include "pose_fixtures.h"

using namespace facet;
using namespace facet::output;
using facet::test::chin_up;
using facet::test::result_with;
using facet::test::tilted_left;
using facet::test::turned_left;

namespace {
void expect_euler(const HeadPose& p, double yaw, double pitch, double roll) {
  EXPECT_NEAR(p.euler.yaw, yaw, 1e-3);
  EXPECT_NEAR(p.euler.pitch, pitch, 1e-3);
  EXPECT_NEAR(p.euler.roll, roll, 1e-3);
}
}  // namespace

TEST(Pose, LookingIntoCameraIsZero) {
  PoseConverter c;
  HeadPose p = c.convert(result_with(kLookingIntoCamera));
  expect_euler(p, 0, 0, 0);
  EXPECT_NEAR(p.rotation.w, 1, 1e-6);
  // The fixture's neutral is the same rotation as the constant.
  HeadPose q = c.convert(result_with(turned_left(0)));
  EXPECT_NEAR(q.rotation.w, 1, 1e-6);
}

TEST(Pose, SubjectTurnsToTheirLeftGivesPositiveYaw) {
  PoseConverter c;
  expect_euler(c.convert(result_with(turned_left(25))), 25, 0, 0);
  HeadPose n = c.convert(result_with(turned_left(-40)));
  EXPECT_NEAR(n.euler.yaw, -40, 1e-3);
}

TEST(Pose, ChinUpGivesPositivePitch) {
  PoseConverter c;
  expect_euler(c.convert(result_with(chin_up(15))), 0, 15, 0);
}

TEST(Pose, TiltTowardLeftShoulderGivesPositiveRoll) {
  PoseConverter c;
  expect_euler(c.convert(result_with(tilted_left(12))), 0, 0, 12);
}

TEST(Pose, EulerRoundTrip) {
  for (double y : {-60.0, -5.0, 0.0, 33.0})
    for (double p : {-30.0, 0.0, 20.0})
      for (double r : {-25.0, 0.0, 10.0}) {
        EulerDeg e = to_euler_deg(from_euler_deg({y, p, r}));
        EXPECT_NEAR(e.yaw, y, 1e-6);
        EXPECT_NEAR(e.pitch, p, 1e-6);
        EXPECT_NEAR(e.roll, r, 1e-6);
      }
}

TEST(Pose, MirrorNegatesYawRollAndXAndSwapsSides) {
  PoseConverter c(true);
  tracker::TrackResult r = result_with(turned_left(20) * conjugate(kLookingIntoCamera) * tilted_left(10), 15, 5, 600);
  r.blendshapes[size_t(tracker::arkit_index("eyeBlinkLeft"))] = 0.9f;
  r.blendshapes[size_t(tracker::arkit_index("mouthLeft"))] = 0.4f;
  r.blendshapes[size_t(tracker::arkit_index("jawOpen"))] = 0.3f;
  PoseConverter plain;
  HeadPose a = plain.convert(r);
  HeadPose m = c.convert(r);
  EXPECT_NEAR(a.euler.yaw, 20, 1e-3);
  EXPECT_NEAR(a.euler.roll, 10, 1e-3);
  EXPECT_NEAR(m.euler.yaw, -a.euler.yaw, 1e-3);
  EXPECT_NEAR(m.euler.roll, -a.euler.roll, 1e-3);
  EXPECT_NEAR(m.euler.pitch, a.euler.pitch, 1e-3);
  EXPECT_NEAR(m.translation_mm.x, -15, 1e-4);
  EXPECT_NEAR(m.translation_mm.y, 5, 1e-4);
  EXPECT_FLOAT_EQ(m.blendshapes[size_t(tracker::arkit_index("eyeBlinkRight"))], 0.9f);
  EXPECT_FLOAT_EQ(m.blendshapes[size_t(tracker::arkit_index("eyeBlinkLeft"))], 0.0f);
  EXPECT_FLOAT_EQ(m.blendshapes[size_t(tracker::arkit_index("mouthRight"))], 0.4f);
  EXPECT_FLOAT_EQ(m.blendshapes[size_t(tracker::arkit_index("jawOpen"))], 0.3f);
}

TEST(Pose, MirrorTableIsAnInvolutionOverPairs) {
  int paired = 0;
  for (int i = 0; i < tracker::kNumBlendshapes; ++i) {
    int j = mirror_blendshape_index(i);
    EXPECT_EQ(mirror_blendshape_index(j), i);
    if (j != i) ++paired;
  }
  EXPECT_EQ(paired, 40);  // 20 Left/Right pairs among the 52, incl. jawLeft/Right, mouthLeft/Right
}

TEST(Pose, RecenterMakesCurrentPoseNeutral) {
  PoseConverter c;
  c.convert(result_with(turned_left(0), 0, 0, 600));  // first tracked frame: translation reference
  tracker::TrackResult off = result_with(turned_left(30), 20, -10, 650);
  EXPECT_NEAR(c.convert(off).euler.yaw, 30, 1e-3);
  EXPECT_NEAR(c.convert(off).offset_mm.x, 20, 1e-4);
  uint8_t before = c.recenter_count();
  c.request_recenter();
  HeadPose z = c.convert(off);
  EXPECT_EQ(c.recenter_count(), uint8_t(before + 1));
  EXPECT_NEAR(z.euler.yaw, 0, 1e-3);
  EXPECT_NEAR(z.offset_mm.x, 0, 1e-4);
  EXPECT_NEAR(z.offset_mm.z, 0, 1e-4);
  // From the new neutral, turning a further 10° left reads +10°.
  EXPECT_NEAR(c.convert(result_with(turned_left(40), 20, -10, 650)).euler.yaw, 10, 1e-3);
  // Back to looking into the camera reads −30°.
  EXPECT_NEAR(c.convert(result_with(turned_left(0), 20, -10, 650)).euler.yaw, -30, 1e-3);
}

TEST(Pose, RecenterWaitsForATrackedResult) {
  PoseConverter c;
  c.request_recenter();
  tracker::TrackResult lost = result_with(turned_left(30));
  lost.state = tracker::TrackState::kLost;
  c.convert(lost);
  EXPECT_EQ(c.recenter_count(), 0);
  c.convert(result_with(turned_left(30)));
  EXPECT_EQ(c.recenter_count(), 1);
}

TEST(Pose, RotationVectorOfKnownRotation) {
  Vec3 v = to_rotation_vector(from_axis_angle({0, 1, 0}, 0.5));
  EXPECT_NEAR(v.x, 0, 1e-9);
  EXPECT_NEAR(v.y, 0.5, 1e-9);
  EXPECT_NEAR(v.z, 0, 1e-9);
  Vec3 w = to_rotation_vector(from_axis_angle({1, 0, 0}, -2.0));
  EXPECT_NEAR(w.x, -2.0, 1e-9);
}

// The franck defect (issue 32): DEM re-estimates f (432 → 579 px) on a still head, the tracker's z
// follows (same image, z ∝ f), and the offset the sinks send must not move.
TEST(Pose, NeutralTranslationFollowsAFocalChange) {
  PoseConverter c;
  tracker::TrackResult a = result_with(turned_left(0), 30, -12, 470);
  a.focal_px = 432;
  c.convert(a);  // the first tracked frame: the neutral
  tracker::TrackResult b = a;
  b.focal_px = 579;
  b.translation_mm[2] = float(470.0 * 579.0 / 432.0);  // the same image at the new f: x, y stay
  HeadPose p = c.convert(b);
  EXPECT_NEAR(p.offset_mm.x, 0, 1e-3);
  EXPECT_NEAR(p.offset_mm.y, 0, 1e-3);
  EXPECT_NEAR(p.offset_mm.z, 0, 1e-3);
  // A real move after the change still reads as one, in the new f's millimetres.
  tracker::TrackResult closer = b;
  closer.translation_mm[2] -= 50;
  EXPECT_NEAR(c.convert(closer).offset_mm.z, -50, 1e-3);
  // A recenter takes the new focal with it: no rescale while f stays.
  c.request_recenter();
  EXPECT_NEAR(c.convert(closer).offset_mm.z, 0, 1e-3);
  EXPECT_NEAR(c.convert(b).offset_mm.z, 50, 1e-3);
}

// Results without a focal (0: files written before it, test doubles) never rescale the neutral.
TEST(Pose, NeutralTranslationIgnoresAnUnknownFocal) {
  PoseConverter c;
  tracker::TrackResult a = result_with(turned_left(0), 0, 0, 600);
  a.focal_px = 500;
  c.convert(a);
  tracker::TrackResult b = a;
  b.focal_px = 0;
  b.translation_mm[2] = 620;
  EXPECT_NEAR(c.convert(b).offset_mm.z, 20, 1e-3);
}
