// Writes the seed inputs of the model fuzz targets into a folder: a tiny valid .model (one stage,
// one fern of depth 1, two points), its .qmodel (quantised, rank 1) and a one-record .fits.
// Deterministic; tests/fuzz/corpus/{model,qmodel,fits}/tiny.* are its output:
//   build/tests/fuzz_make_model_seeds tests/fuzz/corpus

#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include "model/fits_file.h"
#include "facet/tracker/fixed_regressor.h"
#include "train/quantize.h"
#include "facet/tracker/regressor.h"

namespace {

bool write(const std::string& path, const std::vector<uint8_t>& bytes) {
  std::ofstream o(path, std::ios::binary);
  o.write(reinterpret_cast<const char*>(bytes.data()), std::streamsize(bytes.size()));
  return bool(o);
}

}  // namespace

int main(int argc, char** argv) {
  using namespace facet::tracker;
  if (argc != 2) {
    std::fprintf(stderr, "usage: fuzz_make_model_seeds CORPUS_DIR (holding model/, qmodel/, fits/)\n");
    return 2;
  }
  const std::string dir = argv[1];
  RegressorModel m;
  m.kind = ShapeKind::kLandmarks2d;
  m.stages = 1;
  m.ferns = 1;
  m.depth = 1;
  m.points = 2;
  m.dim = 2 * kNumLandmarks;
  m.mean_shape.resize(2 * kNumLandmarks);
  for (size_t i = 0; i < m.mean_shape.size(); ++i) m.mean_shape[i] = float(int(i % 7) - 3) / 4.0f;
  m.output_scale.assign(size_t(m.dim), 0.01f);
  m.point = {IndexedPoint{{0, 1, 2}, {0.5f, 0.25f, 0.25f}}, IndexedPoint{{30, 36, 45}, {1.0f, 0.0f, 0.0f}}};
  m.test = {FernTest{0, 1, 3.0f}};
  m.bins.resize(size_t(2) * size_t(m.dim));
  for (size_t i = 0; i < m.bins.size(); ++i) m.bins[i] = float(int(i % 5) - 2);
  if (auto v = validate(m); !v) {
    std::fprintf(stderr, "tiny model: %s\n", v.error().message.c_str());
    return 1;
  }
  QuantizeOptions qo;
  qo.rank = 1;
  auto q = quantize(m, qo);
  if (!q) {
    std::fprintf(stderr, "tiny qmodel: %s\n", q.error().message.c_str());
    return 1;
  }
  FitRecord r;
  r.name = "tiny";
  r.identity = Eigen::VectorXd::Zero(2);
  r.contour = default_contour();
  r.converged = true;
  r.iterations = 3;
  const bool ok = write(dir + "/model/tiny.model", serialize(m)) &&
                  write(dir + "/qmodel/tiny.qmodel", serialize(*q)) &&
                  write_fits(dir + "/fits/tiny.fits", {r}).has_value();
  std::printf("seeds=%s dir=%s\n", ok ? "written" : "failed", dir.c_str());
  return ok ? 0 : 1;
}
