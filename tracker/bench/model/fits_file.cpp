// .fits reader/writer (format in fits_file.h) and CRC-32.
#include "model/fits_file.h"

#include <cmath>
#include <fstream>
#include <iterator>

#include "facet/tracker/byte_io.h"
#include "facet/tracker/fitter.h"

namespace facet::tracker {

namespace {
constexpr uint32_t kFitsVersion = 1;
constexpr uint32_t kFitsMaxIdentity = 200;

}  // namespace

Result<void> write_fits(const std::string& path, const std::vector<FitRecord>& records) {
  io::Writer w;
  const uint32_t k = records.empty() ? 0 : uint32_t(records[0].identity.size());
  w.text("FFIT");
  w.put<uint32_t>(kFitsVersion);
  w.put<uint32_t>(k);
  w.put<uint32_t>(uint32_t(records.size()));
  for (const FitRecord& r : records) {
    if (uint32_t(r.identity.size()) != k) return fail(EINVAL, "fits: " + path + ": records differ in identity size");
    if (r.name.size() > 65535) return fail(EINVAL, "fits: " + path + ": name too long");
    w.put<uint16_t>(uint16_t(r.name.size()));
    w.text(r.name);
    w.put<float>(float(r.camera.focal_px));
    w.put<uint16_t>(uint16_t(r.camera.width));
    w.put<uint16_t>(uint16_t(r.camera.height));
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) w.put<float>(float(r.shape.rotation(i, j)));
    for (int i = 0; i < 3; ++i) w.put<float>(float(r.shape.translation_mm[i]));
    for (int i = 0; i < kNumIctExpressions; ++i) w.put<float>(float(r.shape.expression[i]));
    for (int i = 0; i < kNumLandmarks; ++i) {
      w.put<float>(float(r.shape.displacement(0, i)));
      w.put<float>(float(r.shape.displacement(1, i)));
    }
    for (Eigen::Index i = 0; i < r.identity.size(); ++i) w.put<float>(float(r.identity[i]));
    for (double s : r.contour.s) w.put<float>(float(s));
    w.put<float>(r.nme_3d);
    w.put<float>(r.nme_sliding);
    w.put<uint8_t>(r.converged ? 1 : 0);
    w.put<uint32_t>(r.iterations);
  }
  return io::write_file(w.finish(), path, "fits");
}

Result<std::vector<FitRecord>> read_fits(const std::string& path) {
  auto bytes = io::read_file(path, "fits");
  if (!bytes) return unexpected<Error>(bytes.error());
  return parse_fits(*bytes, path);
}

Result<std::vector<FitRecord>> parse_fits(std::span<const uint8_t> bytes, std::string_view what) {
  const std::string w(what);
  if (bytes.size() < 20) return fail(EINVAL, w + ": truncated (" + std::to_string(bytes.size()) + " bytes)");
  io::Reader crc_r(bytes.subspan(bytes.size() - 4));
  uint32_t crc;
  (void)crc_r.get(crc);
  if (crc32(bytes.first(bytes.size() - 4)) != crc) return fail(EINVAL, w + ": checksum mismatch (corrupt or truncated)");
  io::Reader r(bytes.first(bytes.size() - 4));
  std::string magic;
  uint32_t version, k, count;
  if (!r.str(4, magic) || magic != "FFIT") return fail(EINVAL, w + ": not a fits file (magic)");
  if (!r.get(version) || version != kFitsVersion) return fail(EINVAL, w + ": unsupported version");
  if (!r.get(k) || k > kFitsMaxIdentity) return fail(EINVAL, w + ": identity size out of range");
  if (!r.get(count)) return fail(EINVAL, w + ": truncated header");
  const size_t min_record = 2 + 8 + 4 * (9 + 3 + kNumIctExpressions + 2 * kNumLandmarks + k + kNumJawLandmarks + 2) + 5;
  if (count > r.remaining() / min_record) return fail(EINVAL, w + ": record count " + std::to_string(count) + " exceeds the file");
  std::vector<FitRecord> out(count);
  auto f32 = [&](double& v) {
    float x;
    if (!r.get(x) || !std::isfinite(x)) return false;
    v = x;
    return true;
  };
  for (uint32_t n = 0; n < count; ++n) {
    FitRecord& rec = out[n];
    const std::string at = w + ": record " + std::to_string(n);
    uint16_t len, width, height;
    double focal;
    if (!r.get(len) || !r.str(len, rec.name) || !f32(focal) || !r.get(width) || !r.get(height))
      return fail(EINVAL, at + ": truncated");
    rec.camera = PinholeCamera{focal, width, height};
    bool ok = true;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) ok = ok && f32(rec.shape.rotation(i, j));
    for (int i = 0; i < 3; ++i) ok = ok && f32(rec.shape.translation_mm[i]);
    for (int i = 0; i < kNumIctExpressions; ++i) ok = ok && f32(rec.shape.expression[i]);
    for (int i = 0; i < kNumLandmarks; ++i) ok = ok && f32(rec.shape.displacement(0, i)) && f32(rec.shape.displacement(1, i));
    rec.identity.resize(k);
    for (uint32_t i = 0; i < k; ++i) ok = ok && f32(rec.identity[i]);
    for (double& s : rec.contour.s) ok = ok && f32(s);
    double a, b;
    uint8_t conv;
    ok = ok && f32(a) && f32(b) && r.get(conv) && r.get(rec.iterations);
    if (!ok) return fail(EINVAL, at + ": truncated or non-finite value");
    rec.nme_3d = float(a);
    rec.nme_sliding = float(b);
    rec.converged = conv != 0;
  }
  if (r.remaining() != 0) return fail(EINVAL, w + ": trailing bytes after the records");
  return out;
}

FitRecord fit_record(const std::string& name, const PinholeCamera& camera, const FitResult& fit, size_t image) {
  FitRecord rec;
  rec.name = name;
  rec.camera = camera;
  const ImageFit& f = fit.images.at(image);
  rec.shape = f.shape;
  rec.identity = fit.identity;
  rec.contour = f.contour;
  rec.nme_3d = float(f.nme_3d);
  rec.nme_sliding = float(f.nme_sliding);
  rec.converged = fit.converged;
  rec.iterations = uint32_t(fit.iterations);
  return rec;
}

}  // namespace facet::tracker
