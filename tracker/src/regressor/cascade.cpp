#include "facet/tracker/cascade.h"

#include <cstdint>
#include <fstream>

#include "facet/tracker/quantize.h"

namespace facet::tracker {

Result<Cascade> Cascade::load(const std::string& path, bool fixed_point, int rank) {
  Cascade c;
  uint8_t magic[8] = {};
  std::ifstream(path, std::ios::binary).read(reinterpret_cast<char*>(magic), sizeof magic);
  if (fixed_point || is_fixed_regressor(std::span<const uint8_t>(magic, sizeof magic))) {
    QuantizeOptions qo;
    qo.rank = rank;
    auto q = load_fixed_model(path, qo);
    if (!q) return fail(q.error().code, q.error().message);
    c.fixed_.emplace(std::move(*q));
    return c;
  }
  auto m = load_regressor(path);
  if (!m) return fail(m.error().code, m.error().message);
  if (m->kind != ShapeKind::kLandmarks2d) return fail(EINVAL, "regressor '" + path + "' is not a landmark (ESR) model");
  c.reg_ = Regressor(std::move(*m));
  return c;
}

}  // namespace facet::tracker
