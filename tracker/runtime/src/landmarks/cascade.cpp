#include "facet/tracker/cascade.h"

#include <cstdint>
#include <fstream>

namespace facet::tracker {

Result<Cascade> Cascade::load(const std::string& path, bool fixed_point) {
  uint8_t magic[8] = {};
  std::ifstream(path, std::ios::binary).read(reinterpret_cast<char*>(magic), sizeof magic);
  if (is_fixed_regressor(std::span<const uint8_t>(magic, sizeof magic))) {
    auto q = load_fixed_regressor(path);
    if (!q) return fail(q.error().code, q.error().message);
    return Cascade(FixedRegressor(std::move(*q)));
  }
  auto m = load_regressor(path);
  if (!m) return fail(m.error().code, m.error().message);
  if (m->kind != ShapeKind::kLandmarks2d) return fail(EINVAL, "regressor '" + path + "' is not a landmark (ESR) model");
  if (fixed_point) {
    return fail(EINVAL, "'" + path + "' is a float model; the firmware runs fixed-point models (quantise it with " +
                            "facet-train quantize --in " + path + " --out FILE.qmodel)");
  }
  return Cascade(Regressor(std::move(*m)));
}

}  // namespace facet::tracker
