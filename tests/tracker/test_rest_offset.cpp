// RestOffset (rest_offset.h): the rest level of each ICT weight is a low quantile of its recent
// values; weights relative to it keep their range; reset() forgets the person.
#include <gtest/gtest.h>

#include <cmath>

#include "facet/tracker/face_model.h"
#include "facet/tracker/rest_offset.h"

namespace facet::tracker {
namespace {

// A talking face with a biased rest shape: browDown_L sits at 0.25 (± 0.03) throughout; jawOpen
// rests at 0.1 and is open (0.3–0.9) in 60 % of the frames; eyeBlink_L rests at 0.15 and closes
// (1.0) for 4 frames in every 100; mouthSmile_L is 0 except a smile of 0.7 in frames [400, 430).
ExpressionVector talking_frame(int i) {
  ExpressionVector w = ExpressionVector::Zero();
  const double wobble = 0.03 * std::sin(0.7 * i);
  w(ict_index("browDown_L")) = 0.25 + wobble;
  const bool open = (i % 10) < 6;
  w(ict_index("jawOpen")) = open ? 0.3 + 0.6 * (0.5 + 0.5 * std::sin(0.9 * i)) : 0.1 + wobble;
  w(ict_index("eyeBlink_L")) = i % 100 < 4 ? 1.0 : 0.15 + wobble;
  w(ict_index("mouthSmile_L")) = i >= 400 && i < 430 ? 0.7 : 0.0;
  return w;
}

TEST(RestOffset, RestReadsZeroAndExpressionsKeepTheirRange) {
  RestOffset rest;
  const int brow = ict_index("browDown_L"), jaw = ict_index("jawOpen"), blink = ict_index("eyeBlink_L"),
            smile = ict_index("mouthSmile_L");
  double brow_late = 0, jaw_closed_late = 0;
  int n_late = 0, n_closed = 0;
  for (int i = 0; i < 600; ++i) {
    const ExpressionVector in = talking_frame(i);
    rest.observe(in);
    const ExpressionVector out = rest.relative(in);
    ASSERT_GE(out.minCoeff(), 0.0);
    ASSERT_LE(out.maxCoeff(), 1.0);
    // The first frames pass through: the prior at 0 holds the 30 % quantile until 7 frames are
    // seen (the 10 % one of jawOpen and the blinks until 27).
    if (i < 6) {
      EXPECT_EQ(out, in) << "frame " << i;
    }
    if (i >= 200) {
      brow_late += out(brow), ++n_late;
      if ((i % 10) >= 6) jaw_closed_late += out(jaw), ++n_closed;
      // Full expressions still reach (nearly) 1; a blink of 1.0 reads 1.0.
      if (i % 100 < 4) {
        EXPECT_DOUBLE_EQ(out(blink), 1.0) << "frame " << i;
      }
      if (in(jaw) > 0.85) {
        EXPECT_GT(out(jaw), 0.8) << "frame " << i;
      }
    }
    if (i >= 400 && i < 430) {
      EXPECT_DOUBLE_EQ(out(smile), 0.7) << "a weight resting at 0 is unchanged";
    }
  }
  // Rest levels: a low quantile of each weight, not the mean (jawOpen is open most of the time).
  EXPECT_NEAR(rest.rest()(brow), 0.23, 0.02);
  EXPECT_NEAR(rest.rest()(jaw), 0.08, 0.03);
  EXPECT_NEAR(rest.rest()(blink), 0.12, 0.02);
  EXPECT_EQ(rest.rest()(smile), 0.0);
  EXPECT_LT(brow_late / n_late, 0.06);
  EXPECT_LT(jaw_closed_late / n_closed, 0.05);
}

TEST(RestOffset, ResetForgetsThePerson) {
  RestOffset rest;
  for (int i = 0; i < 300; ++i) rest.observe(talking_frame(i));
  EXPECT_GT(rest.rest()(ict_index("browDown_L")), 0.15);
  rest.reset();
  EXPECT_EQ(rest.frames(), 0);
  EXPECT_EQ(rest.rest(), ExpressionVector::Zero());
  const ExpressionVector in = talking_frame(7);
  rest.observe(in);
  EXPECT_EQ(rest.relative(in), in);
}

// A face first seen holding an expression is not stuck with it: the rest level falls once ~30 %
// of the window was relaxed (here after 41 frames).
TEST(RestOffset, AHeldStartIsNotTheRest) {
  RestOffset rest;
  const int smile = ict_index("mouthSmile_L");
  ExpressionVector w = ExpressionVector::Zero();
  w(smile) = 0.6;
  for (int i = 0; i < 100; ++i) rest.observe(w);
  EXPECT_GT(rest.rest()(smile), 0.5);  // 100 frames of the same smile: taken as the rest
  for (int i = 0; i < 45; ++i) rest.observe(ExpressionVector::Zero());
  EXPECT_LT(rest.rest()(smile), 0.01);
  rest.observe(w);
  EXPECT_GT(rest.relative(w)(smile), 0.55);
}

}  // namespace
}  // namespace facet::tracker
