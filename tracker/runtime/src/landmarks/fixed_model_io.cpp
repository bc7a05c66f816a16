// The fixed-point model's file format (fixed_regressor.h) and its validation.
#include <cmath>
#include <cstring>

#include "facet/tracker/fixed_regressor.h"
#include "facet/tracker/tracker.h"
#include "facet/tracker/model_io_util.h"

namespace facet::tracker {
namespace {

constexpr char kMagic[8] = {'F', 'A', 'C', 'E', 'T', 'R', 'Q', '1'};
constexpr uint32_t kVersion = 1;
constexpr uint32_t kHeaderWords = 8;  // kind, T, K, F, P, dim, R, landmarks
constexpr int kMaxStages = 64, kMaxFerns = 20000, kMaxDepth = 8;

size_t table_bytes(uint64_t T, uint64_t K, uint64_t F, uint64_t P, uint64_t D, uint64_t R) {
  return size_t(2 * kNumLandmarks * 4 + 6 * 4 + T * P * 12 + T * K * F * 6 + T * K * (uint64_t(1) << F) * R * 2 +
                T * D * R * 2 + T * 4);
}

}  // namespace

Result<void> validate(const FixedModel& m) {
  if (m.kind != ShapeKind::kLandmarks2d)
    return fail(EINVAL, "fixed regressor: kind " + std::to_string(uint32_t(m.kind)) + " (only landmarks run fixed-point)");
  if (m.stages < 1 || m.stages > kMaxStages) return fail(EINVAL, "fixed regressor: stages out of range");
  if (m.ferns < 1 || m.ferns > kMaxFerns) return fail(EINVAL, "fixed regressor: ferns out of range");
  if (m.depth < 1 || m.depth > kMaxDepth) return fail(EINVAL, "fixed regressor: depth out of range");
  if (m.points < 2 || m.points > 65535) return fail(EINVAL, "fixed regressor: points out of range");
  if (m.dim != 2 * kNumLandmarks) return fail(EINVAL, "fixed regressor: dim " + std::to_string(m.dim) + " != 136");
  if (m.rank < 1 || m.rank > m.dim) return fail(EINVAL, "fixed regressor: rank out of range");
  const size_t T = size_t(m.stages), K = size_t(m.ferns), F = size_t(m.depth), P = size_t(m.points);
  const size_t D = size_t(m.dim), R = size_t(m.rank);
  if (m.mean_shape.size() != 2 * kNumLandmarks) return fail(EINVAL, "fixed regressor: mean_shape size");
  double sxx = 0;
  for (float f : m.mean_shape) {
    if (!std::isfinite(f) || std::fabs(f) > 100) return fail(EINVAL, "fixed regressor: mean_shape value out of range");
    sxx += double(f) * f;
  }
  if (sxx < 1e-3) return fail(EINVAL, "fixed regressor: mean_shape degenerate");
  if (m.point.size() != T * P) return fail(EINVAL, "fixed regressor: point table size");
  if (m.test.size() != T * K * F) return fail(EINVAL, "fixed regressor: test table size");
  if (m.coef.size() != T * K * (size_t(1) << F) * R) return fail(EINVAL, "fixed regressor: coef table size");
  if (m.basis.size() != T * D * R) return fail(EINVAL, "fixed regressor: basis table size");
  if (m.basis_shift.size() != T) return fail(EINVAL, "fixed regressor: basis_shift size");
  if (!io::boxes_valid(m.box_to_shape, m.landmark_box_to_box)) return fail(EINVAL, "fixed regressor: box mapping invalid");
  for (size_t i = 0; i < m.point.size(); ++i) {
    const FixedPoint& p = m.point[i];
    int sum = 0;
    for (int j = 0; j < 3; ++j) {
      if (p.corner[size_t(j)] >= kNumLandmarks)
        return fail(EINVAL, "fixed regressor: point " + std::to_string(i) + " corner index out of range");
      sum += p.weight[size_t(j)];
    }
    if (sum != 1 << kWeightFrac)
      return fail(EINVAL, "fixed regressor: point " + std::to_string(i) + " weights do not sum to 4096 (Q4.12)");
  }
  for (size_t i = 0; i < m.test.size(); ++i) {
    const FixedTest& t = m.test[i];
    if (t.a >= m.points || t.b >= m.points || t.a == t.b)
      return fail(EINVAL, "fixed regressor: fern test " + std::to_string(i) + " point index invalid");
    if (t.threshold < -256 || t.threshold > 255)
      return fail(EINVAL, "fixed regressor: fern test " + std::to_string(i) + " threshold out of range");
  }
  for (size_t t = 0; t < T; ++t)
    if (m.basis_shift[t] < 16 || m.basis_shift[t] > 62)
      return fail(EINVAL, "fixed regressor: basis_shift of stage " + std::to_string(t) + " out of 16..62");
  return {};
}

std::vector<uint8_t> serialize(const FixedModel& m) {
  io::Writer w;
  for (char c : kMagic) w.put(c);
  w.put(kVersion);
  w.put(kHeaderWords);
  for (int v : {int(m.kind), m.stages, m.ferns, m.depth, m.points, m.dim, m.rank, int(kNumLandmarks)})
    w.put(uint32_t(v));
  w.put_all(m.mean_shape);
  io::put_boxes(w, m.box_to_shape, m.landmark_box_to_box);
  io::put_points(w, m.point);
  io::put_tests(w, m.test);
  w.put_all(m.coef);
  w.put_all(m.basis);
  w.put_all(m.basis_shift);
  return w.finish();
}

bool is_fixed_regressor(std::span<const uint8_t> bytes) {
  return bytes.size() >= 8 && std::memcmp(bytes.data(), kMagic, 8) == 0;
}

Result<FixedModel> parse_fixed_regressor(std::span<const uint8_t> bytes, const std::string& what) {
  io::Reader r(bytes);
  if (!is_fixed_regressor(bytes)) return fail(EINVAL, what + ": not a facet fixed-point regressor (magic)");
  uint32_t h[kHeaderWords];
  if (auto ok = io::get_header(r, kMagic, "fixed-point regressor", kVersion, h, what); !ok) return unexpected(ok.error());
  if (h[7] != kNumLandmarks) return fail(EINVAL, what + ": landmark count " + std::to_string(h[7]));
  if (h[1] < 1 || h[1] > kMaxStages || h[2] < 1 || h[2] > kMaxFerns || h[3] < 1 || h[3] > kMaxDepth || h[4] < 2 ||
      h[4] > 65535 || h[5] != 2 * kNumLandmarks || h[6] < 1 || h[6] > h[5])
    return fail(EINVAL, what + ": counts out of range");
  if (auto ok = io::check_size_and_crc(bytes, r.pos(), table_bytes(h[1], h[2], h[3], h[4], h[5], h[6]), what); !ok)
    return unexpected(ok.error());
  FixedModel m;
  io::set_counts(m, h);
  m.rank = int(h[6]);
  const size_t T = h[1], K = h[2], F = h[3], P = h[4], D = h[5], R = h[6];
  r.get_all(m.mean_shape, 2 * kNumLandmarks);
  io::get_boxes(r, m.box_to_shape, m.landmark_box_to_box);
  io::get_points(r, m.point, T * P);
  io::get_tests(r, m.test, T * K * F);
  r.get_all(m.coef, T * K * (size_t(1) << F) * R);
  r.get_all(m.basis, T * D * R);
  r.get_all(m.basis_shift, T);
  if (auto ok = validate(m); !ok) return fail(EINVAL, what + ": " + ok.error().message);
  return m;
}

Result<FixedModel> load_fixed_regressor(const std::string& path) {
  auto bytes = io::read_file(path, "fixed regressor");
  if (!bytes) return fail(bytes.error().code, bytes.error().message);
  return parse_fixed_regressor(*bytes, "fixed regressor '" + path + "'");
}

Result<void> save_fixed_regressor(const FixedModel& model, const std::string& path) {
  if (auto ok = validate(model); !ok)
    return fail(EINVAL, "fixed regressor: not saving '" + path + "': " + ok.error().message);
  return io::write_file(serialize(model), path, "fixed regressor");
}

std::string default_fixed_regressor_path() { return shipped_models_dir() + "/landmarks_detect.qmodel"; }
std::string default_fixed_tracking_regressor_path() { return shipped_models_dir() + "/landmarks_track.qmodel"; }

}  // namespace facet::tracker
