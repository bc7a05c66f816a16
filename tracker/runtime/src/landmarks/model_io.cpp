// The regressor's file format (regressor.h) and its validation.
#include <bit>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>

#include <cstdlib>

#include "facet/hal/data.h"
#include "facet/tracker/model_io_util.h"
#include "facet/tracker/regressor.h"
#include "facet/tracker/tracker.h"

namespace facet::tracker {
namespace {

using io::Reader;
using io::Writer;

constexpr char kMagic[8] = {'F', 'A', 'C', 'E', 'T', 'R', 'E', 'G'};
constexpr uint32_t kVersion = 1;
constexpr uint32_t kHeaderWords = 8;  // kind, T, K, F, P, dim, landmarks, reserved
constexpr int kMaxStages = 64, kMaxFerns = 20000, kMaxDepth = 8, kMaxDim = 4096;

size_t table_bytes(uint64_t T, uint64_t K, uint64_t F, uint64_t P, uint64_t D) {
  return size_t(2 * kNumLandmarks * 4 + D * 4 + 6 * 4 + T * P * 18 + T * K * F * 8 +
                T * K * (uint64_t(1) << F) * D * 4);
}

bool finite_all(const std::vector<float>& v) {
  for (float f : v)
    if (!std::isfinite(f)) return false;
  return true;
}

}  // namespace

Result<void> validate(const RegressorModel& m) {
  if (m.kind != ShapeKind::kLandmarks2d && m.kind != ShapeKind::kDde)
    return fail(EINVAL, "regressor: unknown shape kind " + std::to_string(uint32_t(m.kind)));
  if (m.stages < 1 || m.stages > kMaxStages) return fail(EINVAL, "regressor: stages out of range");
  if (m.ferns < 1 || m.ferns > kMaxFerns) return fail(EINVAL, "regressor: ferns out of range");
  if (m.depth < 1 || m.depth > kMaxDepth) return fail(EINVAL, "regressor: depth out of range");
  if (m.points < 2 || m.points > 65535) return fail(EINVAL, "regressor: points out of range");
  if (m.dim < 1 || m.dim > kMaxDim) return fail(EINVAL, "regressor: dim out of range");
  const size_t T = size_t(m.stages), K = size_t(m.ferns), F = size_t(m.depth), P = size_t(m.points);
  if (m.mean_shape.size() != 2 * kNumLandmarks)
    return fail(EINVAL, "regressor: mean_shape size " + std::to_string(m.mean_shape.size()));
  if (m.output_scale.size() != size_t(m.dim)) return fail(EINVAL, "regressor: output_scale size");
  if (m.point.size() != T * P) return fail(EINVAL, "regressor: point table size");
  if (m.test.size() != T * K * F) return fail(EINVAL, "regressor: test table size");
  if (m.bins.size() != T * K * (size_t(1) << F) * size_t(m.dim))
    return fail(EINVAL, "regressor: bin table size");
  if (!finite_all(m.mean_shape)) return fail(EINVAL, "regressor: mean_shape not finite");
  if (!finite_all(m.output_scale)) return fail(EINVAL, "regressor: output_scale not finite");
  if (!finite_all(m.bins)) return fail(EINVAL, "regressor: bins not finite");
  if (!io::boxes_valid(m.box_to_shape, m.landmark_box_to_box)) return fail(EINVAL, "regressor: box mapping invalid");
  for (size_t i = 0; i < m.point.size(); ++i) {
    const IndexedPoint& p = m.point[i];
    float sum = 0;
    for (int j = 0; j < 3; ++j) {
      if (p.corner[size_t(j)] >= kNumLandmarks)
        return fail(EINVAL, "regressor: point " + std::to_string(i) + " corner index out of range");
      if (!std::isfinite(p.weight[size_t(j)]) || std::fabs(p.weight[size_t(j)]) > 16)
        return fail(EINVAL, "regressor: point " + std::to_string(i) + " weight out of range");
      sum += p.weight[size_t(j)];
    }
    if (std::fabs(sum - 1) > 1e-3f)
      return fail(EINVAL, "regressor: point " + std::to_string(i) + " weights do not sum to 1");
  }
  for (size_t i = 0; i < m.test.size(); ++i) {
    const FernTest& t = m.test[i];
    if (t.a >= m.points || t.b >= m.points || t.a == t.b)
      return fail(EINVAL, "regressor: fern test " + std::to_string(i) + " point index invalid");
    if (!std::isfinite(t.threshold) || std::fabs(t.threshold) > 255)
      return fail(EINVAL, "regressor: fern test " + std::to_string(i) + " threshold out of range");
  }
  return {};
}

std::vector<uint8_t> serialize(const RegressorModel& m) {
  Writer w;
  for (char c : kMagic) w.put(c);
  w.put(kVersion);
  w.put(kHeaderWords);
  w.put(uint32_t(m.kind));
  w.put(uint32_t(m.stages));
  w.put(uint32_t(m.ferns));
  w.put(uint32_t(m.depth));
  w.put(uint32_t(m.points));
  w.put(uint32_t(m.dim));
  w.put(uint32_t(kNumLandmarks));
  w.put(uint32_t(0));
  w.put_all(m.mean_shape);
  w.put_all(m.output_scale);
  io::put_boxes(w, m.box_to_shape, m.landmark_box_to_box);
  io::put_points(w, m.point);
  io::put_tests(w, m.test);
  w.put_all(m.bins);
  return w.finish();
}

Result<RegressorModel> parse_regressor(std::span<const uint8_t> bytes, const std::string& what) {
  Reader r(bytes);
  uint32_t h[kHeaderWords];
  if (auto ok = io::get_header(r, kMagic, "regressor", kVersion, h, what); !ok) return unexpected(ok.error());
  if (h[6] != kNumLandmarks) return fail(EINVAL, what + ": landmark count " + std::to_string(h[6]));
  if (h[1] < 1 || h[1] > kMaxStages || h[2] < 1 || h[2] > kMaxFerns || h[3] < 1 || h[3] > kMaxDepth ||
      h[4] < 2 || h[4] > 65535 || h[5] < 1 || h[5] > kMaxDim)
    return fail(EINVAL, what + ": counts out of range");
  if (auto ok = io::check_size_and_crc(bytes, r.pos(), table_bytes(h[1], h[2], h[3], h[4], h[5]), what); !ok) return unexpected(ok.error());
  RegressorModel m;
  io::set_counts(m, h);
  const size_t T = h[1], K = h[2], F = h[3], P = h[4], D = h[5];
  r.get_all(m.mean_shape, 2 * kNumLandmarks);
  r.get_all(m.output_scale, D);
  io::get_boxes(r, m.box_to_shape, m.landmark_box_to_box);
  io::get_points(r, m.point, T * P);
  io::get_tests(r, m.test, T * K * F);
  r.get_all(m.bins, T * K * (size_t(1) << F) * D);
  if (auto ok = validate(m); !ok) return fail(EINVAL, what + ": " + ok.error().message);
  return m;
}

Result<RegressorModel> load_regressor(const std::string& path) {
  auto bytes = io::read_file(path, "regressor");
  if (!bytes) return fail(bytes.error().code, bytes.error().message);
  return parse_regressor(*bytes, "regressor '" + path + "'");
}

std::string shipped_models_dir() {
  if (const char* env = std::getenv("FACET_MODEL_DIR"); env && *env) return env;
  return hal::expected_share_dir() + "/models";
}

std::string default_regressor_path() { return shipped_models_dir() + "/landmarks_reference.model"; }

Result<void> save_regressor(const RegressorModel& model, const std::string& path) {
  if (auto ok = validate(model); !ok) return fail(EINVAL, "regressor: not saving '" + path + "': " + ok.error().message);
  return io::write_file(serialize(model), path, "regressor");
}

bool io::crc_ok(std::span<const uint8_t> bytes) {
  if (bytes.size() < 4) return false;
  uint32_t stored = 0;
  std::memcpy(&stored, bytes.data() + bytes.size() - 4, 4);
  return hal::crc32(bytes.first(bytes.size() - 4)) == stored;
}

Result<std::vector<uint8_t>> io::read_file(const std::string& path, const std::string& what) {
  std::error_code ec;  // a folder opens as a stream whose first read throws
  if (std::filesystem::exists(path, ec) && !std::filesystem::is_regular_file(path, ec))
    return fail(EISDIR, what + ": '" + path + "' is not a regular file");
  std::ifstream f(path, std::ios::binary | std::ios::ate);
  if (!f) return fail(ENOENT, what + ": cannot open '" + path + "'");
  // One read of the whole file: the models are 5-16 MB, and growing a vector byte by byte took
  // most of facetd's start (1.5 s of 2.5 s on a PC; ~40 s under the emulated board's TCG).
  const std::streamoff size = f.tellg();
  if (size < 0) return fail(EIO, what + ": cannot read '" + path + "'");
  std::vector<uint8_t> bytes(static_cast<size_t>(size));
  f.seekg(0);
  if (size > 0 && !f.read(reinterpret_cast<char*>(bytes.data()), size)) {
    return fail(EIO, what + ": cannot read '" + path + "'");
  }
  return bytes;
}

Result<void> io::write_file(const std::vector<uint8_t>& bytes, const std::string& path, const std::string& what) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    if (!f) return fail(EIO, what + ": cannot write '" + tmp + "'");
    f.write(reinterpret_cast<const char*>(bytes.data()), std::streamsize(bytes.size()));
    if (!f) return fail(EIO, what + ": write failed '" + tmp + "'");
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) return fail(errno, what + ": cannot rename to '" + path + "'");
  return {};
}

}  // namespace facet::tracker
