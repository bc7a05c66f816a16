// Fixed-point regressor (fixed_regressor.h): golden vectors (the integer state after every stage of
// a fixed synthetic model on a fixed synthetic frame, hard-coded), model file checks, saturation,
// and no heap allocation per call. Needs only facet_regressor: this suite also runs cross-built
// for aarch64 under qemu-aarch64-static (cmake/aarch64-linux-gnu.cmake), where the golden bytes
// must be the same.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <vector>

#include "counting_allocator.h"
#include "facet/tracker/fixed_regressor.h"

using namespace facet;
using namespace facet::tracker;

namespace {

// Deterministic integers (64-bit LCG, Knuth's MMIX constants), the same on every platform.
struct Lcg {
  uint64_t s;
  uint32_t next() {
    s = s * 6364136223846793005ull + 1442695040888963407ull;
    return uint32_t(s >> 33);
  }
  int range(int lo, int hi) { return lo + int(next() % uint32_t(hi - lo + 1)); }
};

// A small model built from integers only (no float quantisation step, so nothing in the golden
// depends on the host's floating point): 3 stages, 6 ferns of depth 3, 24 points, rank 4.
FixedModel golden_model() {
  Lcg g{20261213};
  FixedModel m;
  m.stages = 3;
  m.ferns = 6;
  m.depth = 3;
  m.points = 24;
  m.dim = 2 * kNumLandmarks;
  m.rank = 4;
  m.mean_shape.resize(2 * kNumLandmarks);
  for (float& v : m.mean_shape) v = float(g.range(-1400, 1400)) / 1024.f;  // exact in float
  m.box_to_shape = {0.25f, 0.f, 0.f};
  m.landmark_box_to_box = {1.f, 0.f, 0.f};
  m.point.resize(size_t(m.stages * m.points));
  for (FixedPoint& p : m.point) {
    for (uint16_t& c : p.corner) c = uint16_t(g.range(0, kNumLandmarks - 1));
    p.weight[0] = int16_t(g.range(-1024, 4096));
    p.weight[1] = int16_t(g.range(-1024, 4096));
    p.weight[2] = int16_t(4096 - p.weight[0] - p.weight[1]);
  }
  m.test.resize(size_t(m.stages * m.ferns * m.depth));
  for (FixedTest& t : m.test) {
    t.a = uint16_t(g.range(0, m.points - 1));
    t.b = uint16_t((t.a + g.range(1, m.points - 1)) % m.points);
    t.threshold = int16_t(g.range(-40, 40));
  }
  m.coef.resize(size_t(m.stages * m.ferns * (1 << m.depth) * m.rank));
  for (int16_t& c : m.coef) c = int16_t(g.range(-32767, 32767));
  m.basis.resize(size_t(m.stages * m.dim * m.rank));
  for (int16_t& b : m.basis) b = int16_t(g.range(-32767, 32767));
  m.basis_shift = {34, 35, 36};  // |δ| up to ~0.05 mean-shape units per stage
  return m;
}

// A textured 160×120 frame from an integer formula.
std::vector<uint8_t> golden_frame(int w, int h) {
  std::vector<uint8_t> img(size_t(w * h));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) img[size_t(y * w + x)] = uint8_t((x * 7 + y * 13 + ((x * y) >> 3)) ^ (x << 2));
  return img;
}

// The start: the mean shape placed at 40 px per mean-shape unit about (80, 60), in Q16.16.
std::vector<int32_t> golden_start(const FixedModel& m) {
  std::vector<int32_t> s(2 * kNumLandmarks);
  for (size_t i = 0; i < kNumLandmarks; ++i) {
    s[2 * i] = int32_t(std::lround(m.mean_shape[2 * i] * 1024)) * 40 * 64 + (80 << 16);
    s[2 * i + 1] = int32_t(std::lround(m.mean_shape[2 * i + 1] * 1024)) * 40 * 64 + (60 << 16);
  }
  return s;
}

uint64_t fnv1a(std::span<const int32_t> v) {
  uint64_t h = 1469598103934665603ull;
  for (int32_t x : v)
    for (int k = 0; k < 4; ++k) h = (h ^ ((uint32_t(x) >> (8 * k)) & 0xFF)) * 1099511628211ull;
  return h;
}

}  // namespace

TEST(FixedGolden, StateBytesAfterEveryStage) {
  const FixedModel model = golden_model();
  ASSERT_TRUE(validate(model).has_value());
  const FixedRegressor reg(model);
  const std::vector<uint8_t> img = golden_frame(160, 120);
  const hal::LumaView view{img.data(), 160, 120, 160};
  RegressorWorkspace ws;
  ws.prepare(reg.model());
  std::vector<int32_t> state = golden_start(model);
  const uint64_t kStartHash = 0xaea177ba06b6ea7aull;
  const uint64_t kStageHash[3] = {0x9457cc24804aeeedull, 0x41daa182f094df7aull, 0x25b967c962a883a7ull};
  EXPECT_EQ(fnv1a(state), kStartHash);
  for (int t = 0; t < 3; ++t) {
    reg.run(view, state, ws, t, t + 1);
    EXPECT_EQ(fnv1a(state), kStageHash[t]) << "stage " << t;
  }
  // The first landmarks after the last stage, in full (Q16.16).
  const int32_t kFinal[8] = {4980032, 3869331, 5180200, 2941545, 8725312, 7246068, 8513774, 7452447};
  for (size_t i = 0; i < 8; ++i) EXPECT_EQ(state[i], kFinal[i]) << "coordinate " << i;
  // FACET_PRINT_GOLDEN=1 prints the values (to re-pin them after a deliberate format change).
  if (std::getenv("FACET_PRINT_GOLDEN")) {
    std::vector<int32_t> s = golden_start(model);
    std::printf("start 0x%016llxull\n", (unsigned long long)fnv1a(s));
    for (int t = 0; t < 3; ++t) {
      reg.run(view, s, ws, t, t + 1);
      std::printf("stage %d 0x%016llxull\n", t, (unsigned long long)fnv1a(s));
    }
    for (size_t i = 0; i < 8; ++i) std::printf("%d (start %d), ", s[i], golden_start(model)[i]);
    std::printf("\n");
  }
  // The whole cascade in one call gives the same bytes as stage by stage.
  std::vector<int32_t> again = golden_start(model);
  reg.run(view, again, ws);
  EXPECT_EQ(again, state);
}

TEST(FixedGolden, ModelFileRoundTripAndRejectsCorruption) {
  const FixedModel model = golden_model();
  const std::vector<uint8_t> bytes = serialize(model);
  EXPECT_TRUE(is_fixed_regressor(bytes));
  auto back = parse_fixed_regressor(bytes, "golden");
  ASSERT_TRUE(back.has_value()) << back.error().message;
  EXPECT_EQ(serialize(*back), bytes);

  std::vector<uint8_t> flipped = bytes;
  flipped[bytes.size() / 2] ^= 0x10;
  auto bad = parse_fixed_regressor(flipped, "flipped");
  ASSERT_FALSE(bad.has_value());
  EXPECT_NE(bad.error().message.find("checksum"), std::string::npos) << bad.error().message;
  std::vector<uint8_t> truncated(bytes.begin(), bytes.end() - 7);
  EXPECT_FALSE(parse_fixed_regressor(truncated, "truncated").has_value());
  std::vector<uint8_t> float_magic = bytes;
  float_magic[7] = 'G';
  EXPECT_FALSE(parse_fixed_regressor(float_magic, "magic").has_value());

  FixedModel broken = model;
  broken.point[3].weight[0] += 1;  // weights no longer sum to 4096
  EXPECT_FALSE(validate(broken).has_value());
  broken = model;
  broken.test[2].threshold = 300;
  EXPECT_FALSE(validate(broken).has_value());
  broken = model;
  broken.basis_shift[1] = 12;
  EXPECT_FALSE(validate(broken).has_value());
  broken = model;
  broken.coef.pop_back();
  EXPECT_FALSE(validate(broken).has_value());
}

TEST(FixedGolden, SaturatesInsteadOfWrapping) {
  FixedModel model = golden_model();
  // Every coefficient and basis weight at full scale and the smallest shift: huge positive deltas.
  for (int16_t& c : model.coef) c = 32767;
  for (int16_t& b : model.basis) b = 32767;
  for (int32_t& s : model.basis_shift) s = 16;
  const FixedRegressor reg(model);
  const std::vector<uint8_t> img = golden_frame(160, 120);
  const hal::LumaView view{img.data(), 160, 120, 160};
  RegressorWorkspace ws;
  ws.prepare(reg.model());
  // A face 40 px per unit far to the right (x ≈ 32000 px, close to the Q16.16 limit).
  std::vector<int32_t> state(2 * kNumLandmarks);
  for (size_t i = 0; i < kNumLandmarks; ++i) {
    state[2 * i] = int32_t(std::lround(model.mean_shape[2 * i] * 40 * 65536)) + (32000 << 16);
    state[2 * i + 1] = int32_t(std::lround(model.mean_shape[2 * i + 1] * 40 * 65536)) + (60 << 16);
  }
  reg.run(view, state, ws);
  int at_max = 0;
  for (size_t i = 0; i < kNumLandmarks; ++i) {
    EXPECT_GT(state[2 * i], 0) << "x of landmark " << i << " wrapped";
    at_max += state[2 * i] == std::numeric_limits<int32_t>::max();
  }
  EXPECT_GT(at_max, 0) << "the deltas were meant to reach the saturation limit";
}

TEST(FixedGolden, NoHeapAllocationPerCall) {
  const FixedRegressor reg(golden_model());
  const std::vector<uint8_t> img = golden_frame(160, 120);
  const hal::LumaView view{img.data(), 160, 120, 160};
  RegressorWorkspace ws;
  ws.prepare(reg.model(), 5);
  std::vector<float> start(2 * kNumLandmarks), out(2 * kNumLandmarks);
  initial_landmarks(reg.model(), 40, 20, 80, 80, start);
  std::vector<int32_t> state = golden_start(reg.model());
  reg.run_median(view, start, 5, out, ws);  // warm-up
  const long before = test::allocation_count();
  for (int i = 0; i < 20; ++i) {
    reg.run_median(view, start, 1 + i % 5, out, ws);
    reg.run(view, state, ws);
  }
  EXPECT_EQ(test::allocation_count() - before, 0);
  // The counter does count: a vector allocates.
  const long mid = test::allocation_count();
  std::vector<int> probe(100);
  EXPECT_GT(test::allocation_count(), mid);
  EXPECT_EQ(probe.size(), 100u);
}
