#include "facet/tracker/refit.h"

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>

#include "facet/tracker/fitter.h"

namespace facet::tracker {
namespace {

using State = Refitter::State;
constexpr int kP = kPoseExprParams;
using Vec = Eigen::Matrix<double, kP, 1>;
using Residual = Eigen::Matrix<double, 2 * kNumLandmarks, 1>;
constexpr int kFirstEyeLandmark = 36;  // iBUG 68: right eye 36–41, left eye 42–47

DdeShape to_shape(const State& x, double f) {
  DdeShape p;
  p.rotation = x.rotation;
  const double s = std::exp(x.image_pose.z());
  p.translation_mm = Eigen::Vector3d(x.image_pose.x() / s, x.image_pose.y() / s, f / s);
  p.expression = x.expression;
  return p;
}

State to_state(const DdeShape& p, double f) {
  State x;
  x.rotation = p.rotation;
  const double s = f / p.translation_mm.z();
  x.image_pose = Eigen::Vector3d(p.translation_mm.x() * s, p.translation_mm.y() * s, std::log(s));
  x.expression = p.expression;
  return x;
}

// Re-orthonormalised: the prediction 2·x₋₁ − x₋₂ multiplies three rotations per frame, which
// triples any rounding drift each frame (measured: |q|² = 1.46 after 40 frames without this).
Eigen::Matrix3d orthonormal(const Eigen::Matrix3d& r) {
  return Eigen::Quaterniond(r).normalized().toRotationMatrix();
}

// ICT's (and ARKit's) mouthClose closes the lips of an OPEN jaw: its delta brings the lips
// together from the jawOpen pose, so mouthClose > jawOpen pushes the upper lip through the lower
// on any face rig (the franck clip reported mouthClose ≈ 1 with jawOpen ≈ 0.3). The constraint
// mouthClose ≤ jawOpen, by Euclidean projection (both to their mean) after each step.
void project_expression(ExpressionVector& e) {
  static const int jaw = ict_index("jawOpen"), close = ict_index("mouthClose");
  if (e(close) > e(jaw)) e(close) = e(jaw) = 0.5 * (e(close) + e(jaw));
}

State step_state(const State& x, const Vec& d) {
  State y;
  y.rotation = orthonormal(exp_so3(d.segment<3>(0)) * x.rotation);
  y.image_pose = x.image_pose + d.segment<3>(3);
  y.image_pose.z() = x.image_pose.z() + std::clamp(d(5), -1.0, 1.0);
  y.expression = (x.expression + d.segment<kNumIctExpressions>(6)).cwiseMax(0.0).cwiseMin(1.0);
  project_expression(y.expression);
  return y;
}

// x − x̂ in the solver's variables.
Vec difference(const State& x, const State& pred) {
  Vec d;
  d.segment<3>(0) = log_so3(x.rotation * pred.rotation.transpose());
  d.segment<3>(3) = x.image_pose - pred.image_pose;
  d.segment<kNumIctExpressions>(6) = x.expression - pred.expression;
  return d;
}

// The depth prior's Huber ρ on a change d of log s (d² within ±band, 2·band·|d| − band² beyond),
// ψ = ρ'/2 and the curvature its Gauss–Newton step uses (IRLS beyond the band).
double depth_rho(double d, double band) { return std::fabs(d) <= band ? d * d : 2 * band * std::fabs(d) - band * band; }
double depth_psi(double d, double band) { return std::clamp(d, -band, band); }
double depth_curv(double d, double band) { return std::fabs(d) <= band ? 1.0 : band / std::fabs(d); }

// The lower triangle of JᵀJ, column pairs as dot products: at 136 × ~20, Eigen's blocked GEMM
// and rank-update kernels spend more on packing than on arithmetic (callgrind: 7× the instructions).
template <class Jac, class Gram>
void gram_lower(const Jac& j, Gram& g) {
  for (Eigen::Index c = 0; c < j.cols(); ++c)
    for (Eigen::Index r = c; r < j.cols(); ++r) g(r, c) = j.col(r).dot(j.col(c));
}

}  // namespace

std::array<bool, kNumIctExpressions> default_held_expressions() {
  std::array<bool, kNumIctExpressions> held{};
  for (const char* n : {"eyeLookDown_L", "eyeLookDown_R", "eyeLookIn_L", "eyeLookIn_R", "eyeLookOut_L",
                        "eyeLookOut_R", "eyeLookUp_L", "eyeLookUp_R", "jawForward"})
    held[size_t(ict_index(n))] = true;
  return held;
}

RefitOptions shipped_refit_options() {
  RefitOptions r;
  r.jaw_weight = 0.5;
  r.eye_weight = 2;
  r.lambda_depth = 100;  // docs/still-head.md "The depth prior"
  r.depth_band_pct = 0.25;
  r.rigid_depth = true;  // docs/still-head.md "The rigid points' depth"
  return r;
}

Refitter::Refitter(const FaceModel& model, const RefitOptions& options) : model_(&model), opt_(options) {
  root_weight_.fill(1.0);
  for (int i = 0; i < kNumJawLandmarks; ++i) root_weight_[size_t(i)] = std::sqrt(std::max(0.0, opt_.jaw_weight));
  for (int i = kFirstEyeLandmark; i < kFirstEyeLandmark + 12; ++i)
    root_weight_[size_t(i)] = std::sqrt(std::max(0.0, opt_.eye_weight));
  weighted_ = opt_.jaw_weight != 1 || opt_.eye_weight != 1;
}

namespace {

// The variables the step may move: all but the expressions held by the options and those at a bound
// with the gradient pushing outward (the L1 prior keeps most at 0). Returns their count.
int free_variables(const State& x, const Vec& g, const std::array<bool, kNumIctExpressions>& held,
                   std::array<int, kP>& free_vars) {
  int n = 0;
  for (int v = 0; v < kP; ++v) {
    if (v >= 6) {
      const int j = v - 6;
      const double e = x.expression(j);
      if (held[size_t(j)] || (e <= 0 && g(v) > 0) || (e >= 1 && g(v) < 0)) continue;
    }
    free_vars[size_t(n++)] = v;
  }
  return n;
}

}  // namespace

State Refitter::start_state(const Landmarks2d& s, const PinholeCamera& cam, State* pred, int* iters) const {
  *iters = opt_.iterations;
  if (frames_ == 0) {
    DdeShape p0 = initial_pose(*model_, FitObservation{s, cam});
    p0.expression.setZero();
    *iters = opt_.initial_iterations;
    return to_state(p0, cam.focal_px);
  }
  if (frames_ < 2) return prev_;
  // Constant-velocity prediction x̂ = 2·x₋₁ − x₋₂ (rotation on SO(3)).
  pred->rotation = orthonormal((prev_.rotation * prev2_.rotation.transpose()) * prev_.rotation);
  pred->image_pose = 2 * prev_.image_pose - prev2_.image_pose;
  pred->expression = (2 * prev_.expression - prev2_.expression).cwiseMax(0.0).cwiseMin(1.0);
  project_expression(pred->expression);
  return *pred;
}

ExpressionVector Refitter::expression_prior(const State& x) const {
  ExpressionVector lambda = ExpressionVector::Constant(opt_.lambda_expression);
  if (opt_.turn_prior_gain > 0) {
    const double yaw = std::fabs(euler_deg_from_rotation(x.rotation).x());  // at the frame's start
    const double span = std::max(1e-6, opt_.turn_prior_full_deg - opt_.turn_prior_from_deg);
    lambda *= 1 + opt_.turn_prior_gain * std::clamp((yaw - opt_.turn_prior_from_deg) / span, 0.0, 1.0);
  }
  return lambda;
}

void Refitter::rigid_image_pose(State& x, Landmarks2d& p, const Landmarks2d& s, const PinholeCamera& cam,
                                double ld, double log_s_prev) const {
  // The rigid points' projections under x, about the head origin's image o = c + (a_x, a_y): a change
  // (d, log σ) of the image pose moves them to o + d + σ·(p − o) (weak perspective about the origin,
  // exact for points at the origin's depth). Least squares in % of the outer-eye distance, as the
  // joint fit's data term, plus its depth prior on log s: a 3 × 3 system, one step. `p` is moved
  // with x.
  const double k = 100.0 / std::max(1e-6, (s.col(36) - s.col(45)).norm());
  const Eigen::Vector2d o(cam.cx() + x.image_pose.x(), cam.cy() + x.image_pose.y());
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
  Eigen::Vector3d g = Eigen::Vector3d::Zero();
  for (int i : kDepthLandmarks) {
    const double w2 = k * k * root_weight_[size_t(i)] * root_weight_[size_t(i)];
    const Eigen::Vector2d q = p.col(i) - o, r = p.col(i) - s.col(i);
    for (int c = 0; c < 2; ++c) {
      const Eigen::Vector3d j(c == 0, c == 1, q(c));  // ∂p/∂(d_x, d_y, log σ) at 0
      H += w2 * j * j.transpose();
      g += w2 * j * r(c);
    }
  }
  // The depth prior with the joint fit's weight: against the 13 rigid points' hold on the scale it
  // holds harder than among all 68. Scaled to the same relative pull, the still-head runs at
  // franck's geometry read z ranges of median / max 11.5 / 28.5 mm, against 3.7 / 8.7 mm as it is
  // (a lean's depth error 4.9 % against the joint fit's 2.0 %: docs/still-head.md "The rigid points' depth").
  const double band = opt_.depth_band_pct / 100, dz = x.image_pose.z() - log_s_prev;
  g(2) += ld * depth_psi(dz, band);
  H(2, 2) += ld * depth_curv(dz, band);
  const Eigen::Vector3d d = -H.ldlt().solve(g);
  if (!d.allFinite()) return;
  const double log_sigma = std::clamp(d(2), -1.0, 1.0), sigma = std::exp(log_sigma);
  x.image_pose += Eigen::Vector3d(d(0), d(1), log_sigma);
  // The projection moved by the same model (the full one would cost 0.1 M instructions a frame).
  for (int i = 0; i < kNumLandmarks; ++i) p.col(i) = o + d.head<2>() + sigma * (p.col(i) - o);
}

DdeShape Refitter::fit(const Landmarks2d& s, const Eigen::VectorXd& u, const PinholeCamera& cam, double* nme_3d) {
  State pred;
  int iters = 0;
  State x = start_state(s, cam, &pred, &iters);
  const bool temporal = frames_ >= 2 && opt_.lambda_temporal > 0;
  proj_.set_identity(*model_, u);
  // The data term: residual k·w_i·(projection − observed) over the 68 landmarks (k: 100 / the outer-eye
  // distance, so the energy is in % of it; w_i: the landmark weights' square roots) and its Jacobian
  // in the solver's variables (rotation, image pose a_x, a_y, log s, expression).
  const double k = 100.0 / std::max(1e-6, (s.col(36) - s.col(45)).norm());
  const double f = cam.focal_px;
  const std::array<double, kNumLandmarks>& w = root_weight_;
  ProjectionJacobian jac;
  auto linearise = [&](const State& at, Residual& r, Eigen::Matrix<double, 2 * kNumLandmarks, kP>* J) {
    const DdeShape p = to_shape(at, f);
    const Landmarks2d pr = proj_.project(cam, p, J ? &jac : nullptr);
    for (int i = 0; i < kNumLandmarks; ++i) {
      r(2 * i) = k * w[size_t(i)] * (pr(0, i) - s(0, i));
      r(2 * i + 1) = k * w[size_t(i)] * (pr(1, i) - s(1, i));
    }
    if (!J) return;
    const double scale = f / p.translation_mm.z();
    *J = k * jac;
    if (weighted_)
      for (int i = 0; i < kNumLandmarks; ++i) J->middleRows<2>(2 * i) *= w[size_t(i)];
    const Eigen::Matrix<double, 2 * kNumLandmarks, 3> jt = J->middleCols<3>(3);
    J->col(3) = jt.col(0) / scale;
    J->col(4) = jt.col(1) / scale;
    J->col(5) = -(jt * p.translation_mm);
  };
  Eigen::Matrix<double, 2 * kNumLandmarks, kP> J, J0;
  Residual r;
  linearise(x, r, &J);
  J0 = J;
  const ExpressionVector lambda = expression_prior(x);
  // The depth prior in log s, toward the last frame's scale: ld·ρ(Δ), ρ Huber's (Δ² within the band,
  // 2·band·|Δ| − band² beyond); ψ = ρ'/2 and its curvature for the Gauss–Newton step (IRLS beyond).
  const double ld = frames_ >= 1 ? opt_.lambda_depth * 1e4 : 0, log_s_prev = prev_.image_pose.z();
  const double band = opt_.depth_band_pct / 100;
  // J₀·(x − x̂), over the variables that differ: most expressions sit at 0 in both (a dense product
  // was a sixth of the refit's instructions).
  auto predicted_motion = [&](const State& at) {
    const Vec d = difference(at, pred);
    Residual m = Residual::Zero();
    for (int v = 0; v < kP; ++v)
      if (d(v) != 0) m += J0.col(v) * d(v);
    return m;
  };
  auto energy = [&](const State& at, const Residual& res) {
    double e = res.squaredNorm() + lambda.dot(at.expression);
    if (temporal) e += opt_.lambda_temporal * predicted_motion(at).squaredNorm();
    return e + ld * depth_rho(at.image_pose.z() - log_s_prev, band);
  };
  double E = energy(x, r);
  double mu = 1e-3;
  // Levenberg–Marquardt on the normal equations over the free variables only: ~6 + 10 wide instead
  // of 59 (the 59-wide J^T J was most of the frame's cost). Fixed maximum sizes: nothing here allocates.
  using Compact = Eigen::Matrix<double, 2 * kNumLandmarks, Eigen::Dynamic, Eigen::ColMajor, 2 * kNumLandmarks, kP>;
  using Square = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::ColMajor, kP, kP>;
  using Column = Eigen::Matrix<double, Eigen::Dynamic, 1, Eigen::ColMajor, kP, 1>;
  std::array<int, kP> free_vars{}, ht_vars{};
  Square Ht;  // the temporal term's J₀ᵀJ₀ over ht_vars
  int ht_n = -1;
  for (int it = 0; it < iters; ++it) {
    Vec g = J.transpose() * r;
    g.segment<kNumIctExpressions>(6) += 0.5 * lambda;
    if (temporal) g += opt_.lambda_temporal * (J0.transpose() * predicted_motion(x));
    g(5) += ld * depth_psi(x.image_pose.z() - log_s_prev, band);
    const int n = free_variables(x, g, opt_.held, free_vars);
    Compact Jc(2 * kNumLandmarks, n);
    Column gc(n);
    for (int i = 0; i < n; ++i) Jc.col(i) = J.col(free_vars[size_t(i)]), gc(i) = g(free_vars[size_t(i)]);
    Square H(n, n);
    gram_lower(Jc, H);
    if (temporal) {
      // J₀ is fixed for the frame: its Gram matrix is rebuilt only when the free set changes (at
      // the first iteration J = J₀, so it is H itself).
      if (it == 0) {
        Ht = H;
      } else if (n != ht_n || !std::equal(free_vars.begin(), free_vars.begin() + n, ht_vars.begin())) {
        for (int i = 0; i < n; ++i) Jc.col(i) = J0.col(free_vars[size_t(i)]);
        Ht.resize(n, n);
        gram_lower(Jc, Ht);
      }
      ht_n = n;
      ht_vars = free_vars;
      H += opt_.lambda_temporal * Ht;
    }
    // log s is variable 5 and always free (free_variables() keeps 0–5 at 0–5).
    H(5, 5) += ld * depth_curv(x.image_pose.z() - log_s_prev, band);
    H.triangularView<Eigen::StrictlyUpper>() = H.transpose();
    bool accepted = false;
    for (int tries = 0; tries < 6 && !accepted; ++tries) {
      Square A = H;
      A.diagonal().array() += mu * (H.diagonal().array() + 1e-6);
      const Column dc = -A.llt().solve(gc);  // A is positive definite: H ⪰ 0 plus damping
      if (!dc.allFinite()) break;
      Vec d = Vec::Zero();
      for (int i = 0; i < n; ++i) d(free_vars[size_t(i)]) = dc(i);
      const State c = step_state(x, d);
      Residual rc;
      linearise(c, rc, nullptr);
      const double Ec = energy(c, rc);
      if (std::isfinite(Ec) && Ec < E) {
        accepted = true;
        const bool small = (E - Ec) < 1e-6 * E;
        x = c;
        E = Ec;
        mu = std::max(mu / 3, 1e-7);
        if (small) it = iters;
      } else {
        mu *= 4;
      }
    }
    if (!accepted) break;
    if (it + 1 < iters) linearise(x, r, &J);
  }
  DdeShape out = to_shape(x, f);
  Landmarks2d proj = proj_.project(cam, out);
  // The fit's residual is the joint fit's (what the confidence reads), whatever the depth below.
  if (nme_3d) *nme_3d = nme_percent(s, proj);
  if (opt_.rigid_depth) {
    rigid_image_pose(x, proj, s, cam, ld, log_s_prev);
    out = to_shape(x, f);  // rotation and expression as fitted
  }
  out.displacement = s - proj;
  prev2_ = frames_ >= 1 ? prev_ : x;
  prev_ = x;
  ++frames_;
  return out;
}

}  // namespace facet::tracker
