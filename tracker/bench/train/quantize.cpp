// Float model -> fixed-point model (quantize.h).
#include "train/quantize.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

#include "facet/tracker/model_io_util.h"

namespace facet::tracker {
namespace {

int16_t round16(double v) { return int16_t(std::clamp(std::lround(v), -32767L, 32767L)); }

}  // namespace

Result<FixedModel> quantize(const RegressorModel& m, const QuantizeOptions& o, QuantizeReport* report) {
  if (auto ok = validate(m); !ok) return fail(EINVAL, "quantize: " + ok.error().message);
  if (m.kind != ShapeKind::kLandmarks2d || m.dim != 2 * kNumLandmarks)
    return fail(EINVAL, "quantize: only the landmark (ESR) model runs fixed-point");
  if (o.rank < 1 || o.rank > m.dim) return fail(EINVAL, "quantize: rank " + std::to_string(o.rank) + " out of 1..dim");
  FixedModel q;
  q.kind = m.kind;
  q.stages = m.stages;
  q.ferns = m.ferns;
  q.depth = m.depth;
  q.points = m.points;
  q.dim = m.dim;
  q.rank = o.rank;
  q.mean_shape = m.mean_shape;
  q.box_to_shape = m.box_to_shape;
  q.landmark_box_to_box = m.landmark_box_to_box;
  QuantizeReport rep;
  rep.energy_kept = 1;

  q.point.resize(m.point.size());
  for (size_t i = 0; i < m.point.size(); ++i) {
    const IndexedPoint& p = m.point[i];
    FixedPoint& f = q.point[i];
    std::array<int, 3> w{};
    size_t big = 0;
    for (size_t j = 0; j < 3; ++j) {
      f.corner[j] = p.corner[j];
      if (std::fabs(p.weight[j]) >= 7.99f) return fail(ERANGE, "quantize: point " + std::to_string(i) + " weight beyond Q4.12");
      w[j] = int(std::lround(double(p.weight[j]) * (1 << kWeightFrac)));
      if (std::fabs(p.weight[j]) > std::fabs(p.weight[big])) big = j;
    }
    w[big] += (1 << kWeightFrac) - (w[0] + w[1] + w[2]);
    for (size_t j = 0; j < 3; ++j) {
      f.weight[j] = int16_t(w[j]);
      rep.max_weight_error =
          std::max(rep.max_weight_error, int(std::abs(w[j] - std::lround(double(p.weight[j]) * (1 << kWeightFrac)))));
    }
  }
  q.test.resize(m.test.size());
  for (size_t i = 0; i < m.test.size(); ++i)
    q.test[i] = {m.test[i].a, m.test[i].b, int16_t(std::floor(m.test[i].threshold))};

  const size_t T = size_t(m.stages), N = size_t(m.ferns) * size_t(m.bins_per_fern()), D = size_t(m.dim);
  const size_t R = size_t(o.rank);
  q.coef.resize(T * N * R);
  q.basis.resize(T * D * R);
  q.basis_shift.resize(T);
  double sq_err = 0;
  for (size_t t = 0; t < T; ++t) {
    // The stage's bins (times output_scale) as an N×D matrix.
    Eigen::MatrixXd X(static_cast<Eigen::Index>(N), static_cast<Eigen::Index>(D));
    const float* bins = m.fern_bins(int(t), 0);
    for (size_t n = 0; n < N; ++n)
      for (size_t d = 0; d < D; ++d) X(Eigen::Index(n), Eigen::Index(d)) = double(bins[n * D + d]) * m.output_scale[d];
    const Eigen::MatrixXd G = X.transpose() * X;
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(G);
    if (es.info() != Eigen::Success) return fail(EDOM, "quantize: eigensolver failed on stage " + std::to_string(t));
    // Eigenvalues ascending: the leading R are the last R columns.
    Eigen::MatrixXd V = es.eigenvectors().rightCols(Eigen::Index(R)).rowwise().reverse();
    // Sign convention (an eigenvector's sign is arbitrary): the sum of the column is positive, so
    // a rebuild on another machine gives the same coefficients up to rounding.
    for (Eigen::Index r = 0; r < V.cols(); ++r)
      if (V.col(r).sum() < 0) V.col(r) *= -1;
    const double total = std::max(G.trace(), 1e-30);
    rep.energy_kept = std::min(rep.energy_kept, es.eigenvalues().tail(Eigen::Index(R)).sum() / total);
    const Eigen::MatrixXd A = X * V;  // N×R coefficients
    Eigen::VectorXd step(static_cast<Eigen::Index>(R));
    for (Eigen::Index r = 0; r < Eigen::Index(R); ++r) {
      const double mx = A.col(r).cwiseAbs().maxCoeff();
      step(r) = mx > 0 ? mx / 32767.0 : 1.0;
    }
    Eigen::MatrixXi Aq(static_cast<Eigen::Index>(N), static_cast<Eigen::Index>(R));
    for (Eigen::Index n = 0; n < Eigen::Index(N); ++n)
      for (Eigen::Index r = 0; r < Eigen::Index(R); ++r) {
        Aq(n, r) = round16(A(n, r) / step(r));
        q.coef[(t * N + size_t(n)) * R + size_t(r)] = int16_t(Aq(n, r));
      }
    const Eigen::MatrixXd B = V * step.asDiagonal();  // D×R, model units per coefficient LSB
    const double bmax = std::max(B.cwiseAbs().maxCoeff(), 1e-300);
    const int shift = std::clamp(int(std::floor(std::log2(32767.0 / bmax))), 16, 62);
    q.basis_shift[t] = shift;
    Eigen::MatrixXd Bq(static_cast<Eigen::Index>(D), static_cast<Eigen::Index>(R));
    for (Eigen::Index d = 0; d < Eigen::Index(D); ++d)
      for (Eigen::Index r = 0; r < Eigen::Index(R); ++r) {
        const int16_t v = round16(std::ldexp(B(d, r), shift));
        q.basis[(t * D + size_t(d)) * R + size_t(r)] = v;
        Bq(d, r) = std::ldexp(double(v), -shift);
      }
    const Eigen::MatrixXd err = Aq.cast<double>() * Bq.transpose() - X;
    rep.max_bin_error = std::max(rep.max_bin_error, err.cwiseAbs().maxCoeff());
    sq_err += err.squaredNorm();
  }
  rep.rms_bin_error = std::sqrt(sq_err / double(T * N * D));
  if (auto ok = validate(q); !ok) return fail(EINVAL, "quantize: result invalid: " + ok.error().message);
  if (report) *report = rep;
  return q;
}

Result<FixedModel> load_fixed_model(const std::string& path, const QuantizeOptions& options) {
  auto bytes = io::read_file(path, "regressor");
  if (!bytes) return fail(bytes.error().code, bytes.error().message);
  if (is_fixed_regressor(*bytes)) return parse_fixed_regressor(*bytes, "fixed regressor '" + path + "'");
  auto model = parse_regressor(*bytes, "regressor '" + path + "'");
  if (!model) return fail(model.error().code, model.error().message);
  return quantize(*model, options);
}

Result<Cascade> load_cascade(const std::string& path, bool fixed_point, const QuantizeOptions& options) {
  if (!fixed_point) return Cascade::load(path, false);
  auto q = load_fixed_model(path, options);
  if (!q) return fail(q.error().code, q.error().message);
  return Cascade(FixedRegressor(std::move(*q)));
}

}  // namespace facet::tracker
