// Levenberg–Marquardt fit of (u, R, t, e) to 2D landmarks, and DEM adaptation (fitter.h).
//
// Per image the solver's variables are ω (3, left-multiplicative rotation increment), (a_x, a_y,
// log s) with t = (a_x/s, a_y/s, f/s) — an image offset and a scale, so that the translation is
// well conditioned under near-orthographic cameras (fit-feasibility halved the iterations with
// it) — and e (53, bounded by an active set). The identity u is shared by all images of a subject.
#include "facet/tracker/fitter.h"

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <cmath>

namespace facet::tracker {

namespace {

constexpr int kImageVars = kPoseExprParams;  // ω 3, a_x a_y log s 3, e 53

struct ImageState {
  DdeShape shape;
  ContourParams contour;
  double scale_norm = 1;  // 100 / observed outer-eye distance
};

double energy_of(const FaceModel& m, std::span<const FitObservation> obs, const std::vector<ImageState>& st,
                 const Eigen::VectorXd& u, const FitOptions& opt) {
  double e = opt.lambda_identity * u.squaredNorm();
  for (size_t i = 0; i < obs.size(); ++i) {
    const Landmarks2d p = project_3d(m, u, obs[i].camera, st[i].shape, st[i].contour);
    e += (st[i].scale_norm * (p - obs[i].points)).squaredNorm();
    e += opt.lambda_expression * st[i].shape.expression.sum();
    if (!opt.expression_priors.empty()) {
      const ExpressionPrior& q = opt.expression_priors[i];
      e += (q.weight.array() * (st[i].shape.expression - q.target).array().square()).sum();
    }
  }
  return e;
}

Eigen::Matrix3d nearest_rotation(const Eigen::Matrix3d& m) {
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d r = svd.matrixU() * svd.matrixV().transpose();
  if (r.determinant() < 0) {
    Eigen::Matrix3d u = svd.matrixU();
    u.col(2) *= -1;
    r = u * svd.matrixV().transpose();
  }
  return r;
}

}  // namespace

DdeShape initial_pose(const FaceModel& m, const FitObservation& obs) {
  const Eigen::VectorXd x3 = landmarks_3d(m, Eigen::VectorXd(), ExpressionVector::Zero(), default_contour());
  constexpr int n = int(kRigidLandmarks.size());
  Eigen::Matrix<double, 3, n> X;
  Eigen::Matrix<double, 2, n> x;
  for (int i = 0; i < n; ++i) {
    X.col(i) = x3.segment<3>(3 * kRigidLandmarks[size_t(i)]);
    x.col(i) = obs.points.col(kRigidLandmarks[size_t(i)]);
  }
  const Eigen::Vector3d Xm = X.rowwise().mean();
  const Eigen::Vector2d xm = x.rowwise().mean();
  const Eigen::Matrix<double, 3, n> dX = X.colwise() - Xm;
  const Eigen::Matrix<double, 2, n> dx = x.colwise() - xm;
  // Affine camera M (2×3) by least squares, then its nearest scaled orthonormal rows.
  const Eigen::Matrix<double, 2, 3> M = (dx * dX.transpose()) * (dX * dX.transpose()).inverse();
  Eigen::JacobiSVD<Eigen::Matrix<double, 2, 3>> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const double s = 0.5 * (svd.singularValues()[0] + svd.singularValues()[1]);
  const Eigen::Matrix<double, 2, 3> Q = svd.matrixU() * svd.matrixV().leftCols<2>().transpose();
  Eigen::Matrix3d R;
  R.row(0) = Q.row(0);
  R.row(1) = Q.row(1);
  R.row(2) = Q.row(0).cross(Q.row(1));
  DdeShape p;
  p.rotation = nearest_rotation(R);
  const double scale = s > 1e-9 ? s : 1e-3;
  const double tz = obs.camera.focal_px / scale;
  const Eigen::Vector2d c(obs.camera.cx(), obs.camera.cy());
  const Eigen::Vector3d rxm = p.rotation * Xm;
  const Eigen::Vector2d a = xm - c - scale * rxm.head<2>();
  p.translation_mm = Eigen::Vector3d(a.x() / scale, a.y() / scale, tz - rxm.z());
  return p;
}

Result<FitResult> fit_subject(const FaceModel& m, std::span<const FitObservation> obs, const FitOptions& opt,
                              const Eigen::VectorXd* identity) {
  if (obs.empty()) return fail(EINVAL, "fit: no observations");
  if (!opt.expression_priors.empty() && opt.expression_priors.size() != obs.size())
    return fail(EINVAL, "fit: " + std::to_string(opt.expression_priors.size()) + " expression priors for " +
                            std::to_string(obs.size()) + " observations");
  const int K = opt.num_identity < 0 ? m.num_identity() : std::min(opt.num_identity, m.num_identity());
  const int nu = opt.solve_identity ? K : 0;
  const int N = int(obs.size());
  const int nvar = N * kImageVars + nu;

  Eigen::VectorXd u = Eigen::VectorXd::Zero(K);
  if (identity) {
    if (identity->size() < K) return fail(EINVAL, "fit: identity has fewer modes than requested");
    u = identity->head(K);
  }
  std::vector<ImageState> st(static_cast<size_t>(N));
  for (int i = 0; i < N; ++i) {
    const FitObservation& o = obs[size_t(i)];
    const double d = (o.points.col(36) - o.points.col(45)).norm();
    if (!(d > 1e-6) || !o.points.allFinite() || !(o.camera.focal_px > 0))
      return fail(EINVAL, "fit: image " + std::to_string(i) + ": degenerate landmarks or camera");
    st[size_t(i)].scale_norm = 100.0 / d;
    st[size_t(i)].shape = initial_pose(m, o);
  }

  FitResult res;
  ProjectionJacobian jac;
  Eigen::MatrixXd jac_u;
  Eigen::MatrixXd H(nvar, nvar);
  Eigen::VectorXd g(nvar);
  double mu = 1e-3;
  const int rounds = std::max(1, opt.contour_rounds);
  for (int round = 0; round < rounds; ++round) {
    const bool last = round == rounds - 1;
    for (int i = 0; i < N; ++i)
      st[size_t(i)].contour = contour_nearest(m, u, obs[size_t(i)].camera, st[size_t(i)].shape, obs[size_t(i)].points);
    double E = energy_of(m, obs, st, u, opt);
    const int cap = last ? opt.final_iterations : opt.iterations_per_round;
    bool round_converged = false;
    for (int it = 0; it < cap && !round_converged; ++it) {
      if (opt.cancel && opt.cancel->load(std::memory_order_relaxed)) return fail(ECANCELED, "fit: cancelled");
      ++res.iterations;
      // Normal equations.
      H.setZero();
      g.setZero();
      for (int i = 0; i < N; ++i) {
        const FitObservation& o = obs[size_t(i)];
        ImageState& s = st[size_t(i)];
        const Landmarks2d p = project_3d(m, u, o.camera, s.shape, s.contour, &jac, nu > 0 ? &jac_u : nullptr);
        Eigen::Matrix<double, 2 * kNumLandmarks, 1> r;
        for (int k = 0; k < kNumLandmarks; ++k) r.segment<2>(2 * k) = s.scale_norm * (p.col(k) - o.points.col(k));
        // Chain rule from t to (a_x, a_y, log s): scale = f / t_z.
        const double scale = o.camera.focal_px / s.shape.translation_mm.z();
        Eigen::Matrix<double, 2 * kNumLandmarks, kImageVars> J = jac * s.scale_norm;
        const Eigen::Matrix<double, 2 * kNumLandmarks, 3> jt = J.middleCols<3>(3);
        J.col(3) = jt.col(0) / scale;
        J.col(4) = jt.col(1) / scale;
        J.col(5) = -(jt * s.shape.translation_mm);
        const int off = i * kImageVars;
        H.block<kImageVars, kImageVars>(off, off) = J.transpose() * J;
        g.segment<kImageVars>(off) = J.transpose() * r;
        g.segment<kNumIctExpressions>(off + 6).array() += 0.5 * opt.lambda_expression;
        if (!opt.expression_priors.empty()) {  // half the prior's gradient and Hessian, as J'r and J'J
          const ExpressionPrior& q = opt.expression_priors[size_t(i)];
          g.segment<kNumIctExpressions>(off + 6) += q.weight.cwiseProduct(s.shape.expression - q.target);
          H.block<kNumIctExpressions, kNumIctExpressions>(off + 6, off + 6).diagonal() += q.weight;
        }
        if (nu > 0) {
          const Eigen::MatrixXd Ju = jac_u * s.scale_norm;
          H.block(off, N * kImageVars, kImageVars, nu) = J.transpose() * Ju;
          H.block(N * kImageVars, off, nu, kImageVars) = H.block(off, N * kImageVars, kImageVars, nu).transpose();
          H.block(N * kImageVars, N * kImageVars, nu, nu) += Ju.transpose() * Ju;
          g.tail(nu) += Ju.transpose() * r;
        }
      }
      if (nu > 0) {
        H.block(N * kImageVars, N * kImageVars, nu, nu).diagonal().array() += opt.lambda_identity;
        g.tail(nu) += opt.lambda_identity * u;
      }
      // Active set: expression weights at a bound whose gradient points outward are frozen.
      std::vector<int> free;
      free.reserve(size_t(nvar));
      for (int v = 0; v < nvar; ++v) {
        const int local = v - (v / kImageVars) * kImageVars;
        if (v < N * kImageVars && local >= 6) {
          const double ev = st[size_t(v / kImageVars)].shape.expression[local - 6];
          if ((ev <= 0 && g[v] > 0) || (ev >= 1 && g[v] < 0)) continue;
        }
        free.push_back(v);
      }
      const int nf = int(free.size());
      Eigen::MatrixXd Hf(nf, nf);
      Eigen::VectorXd gf(nf);
      for (int a = 0; a < nf; ++a) {
        gf[a] = g[free[size_t(a)]];
        for (int b = 0; b < nf; ++b) Hf(a, b) = H(free[size_t(a)], free[size_t(b)]);
      }
      bool accepted = false;
      while (!accepted) {
        Eigen::MatrixXd A = Hf;
        A.diagonal() += mu * (Hf.diagonal().array() + 1e-6).matrix();
        const Eigen::VectorXd df = -A.ldlt().solve(gf);
        Eigen::VectorXd delta = Eigen::VectorXd::Zero(nvar);
        for (int a = 0; a < nf; ++a) delta[free[size_t(a)]] = df[a];
        std::vector<ImageState> cand = st;
        for (int i = 0; i < N; ++i) {
          DdeShape& sh = cand[size_t(i)].shape;
          const auto d = delta.segment<kImageVars>(i * kImageVars);
          sh.rotation = exp_so3(d.head<3>()) * sh.rotation;
          const double f = obs[size_t(i)].camera.focal_px;
          const double scale = f / sh.translation_mm.z();
          const double ax = sh.translation_mm.x() * scale + d[3], ay = sh.translation_mm.y() * scale + d[4];
          const double ns = scale * std::exp(std::clamp(d[5], -2.0, 2.0));
          sh.translation_mm = Eigen::Vector3d(ax / ns, ay / ns, f / ns);
          sh.expression = (sh.expression + d.tail<kNumIctExpressions>()).cwiseMax(0.0).cwiseMin(1.0);
        }
        const Eigen::VectorXd cu = nu > 0 ? Eigen::VectorXd(u + delta.tail(nu)) : u;
        const double En = energy_of(m, obs, cand, cu, opt);
        if (std::isfinite(En) && En < E) {
          accepted = true;
          round_converged = (E - En) < opt.tolerance * E;
          st = std::move(cand);
          u = cu;
          E = En;
          mu = std::max(mu / 3, 1e-9);
        } else {
          mu *= 4;
          if (mu > 1e8) {  // no descent direction left: at a (bounded) minimum
            round_converged = true;
            mu = 1e-3;
            break;
          }
        }
      }
    }
    res.energy = E;
    if (last) res.converged = round_converged;
  }

  res.identity = u;
  res.images.resize(size_t(N));
  for (int i = 0; i < N; ++i) {
    const FitObservation& o = obs[size_t(i)];
    ImageFit& f = res.images[size_t(i)];
    f.shape = st[size_t(i)].shape;
    const Landmarks2d slid = project_3d(m, u, o.camera, f.shape, st[size_t(i)].contour);
    f.nme_sliding = nme_percent(o.points, slid);
    f.contour = contour_from_pose(m, u, o.camera, f.shape);
    const Landmarks2d p = project_3d(m, u, o.camera, f.shape, f.contour);
    f.nme_3d = nme_percent(o.points, p);
    f.shape.displacement = o.points - p;
  }
  return res;
}

Result<FitResult> fit_image(const FaceModel& m, const FitObservation& obs, const FitOptions& opt) {
  return fit_subject(m, std::span<const FitObservation>(&obs, 1), opt);
}

// ---------------------------------------------------------------------------------------------

DemAdapter::DemAdapter(const FaceModel& model, const DemOptions& opt, const PinholeCamera& camera)
    : model_(&model), opt_(opt), camera_(camera), identity_(Eigen::VectorXd::Zero(model.num_identity())) {
  reserve();
}

DemAdapter::DemAdapter(const DemAdapter& o)
    : model_(o.model_), opt_(o.opt_), camera_(o.camera_), identity_(o.identity_), updates_(o.updates_) {
  reserve();
  frames_ = o.frames_;
  expressions_ = o.expressions_;
}

void DemAdapter::reserve() {
  frames_.reserve(size_t(std::max(opt_.max_frames, 1)));
  expressions_.reserve(size_t(std::max(opt_.max_frames, 1)));
}

bool DemAdapter::offer(const Landmarks2d& points, const DdeShape& shape) {
  double nearest = 1e300;
  size_t nearest_i = 0;
  for (size_t i = 0; i < expressions_.size(); ++i) {
    const double d = (expressions_[i] - shape.expression).norm();
    if (d < nearest) { nearest = d; nearest_i = i; }
  }
  if (!expressions_.empty() && nearest <= opt_.min_expression_distance) return false;
  FitObservation o{points, camera_};
  if (int(frames_.size()) < opt_.max_frames) {
    frames_.push_back(o);
    expressions_.push_back(shape.expression);
  } else {
    frames_[nearest_i] = o;
    expressions_[nearest_i] = shape.expression;
  }
  return true;
}

void DemAdapter::adopt(const DemAdapter& solved) {
  identity_ = solved.identity_;
  camera_.focal_px = solved.camera_.focal_px;
  updates_ = solved.updates_;
}

Result<double> DemAdapter::update(const std::atomic<bool>* cancel) {
  if (frames_.empty()) return fail(EINVAL, "dem: no representative frames held");
  FitOptions fo;
  // The prior grows with the held frames: regressed landmarks of one person in one session are
  // correlated, not independent views, and with a fixed prior u drifted to |u| ≈ 24 on the franck
  // clip (the training fits average |u| ≈ 6) to absorb regression noise.
  fo.lambda_identity = opt_.lambda_identity * double(frames_.size());
  fo.contour_rounds = opt_.contour_rounds;
  fo.iterations_per_round = opt_.iterations;
  fo.final_iterations = opt_.iterations;
  fo.cancel = cancel;
  auto solve = [&](double f) -> Result<FitResult> {
    std::vector<FitObservation> obs = frames_;
    for (FitObservation& o : obs) o.camera.focal_px = f;
    return fit_subject(*model_, obs, fo, &identity_);
  };
  double best_f = camera_.focal_px;
  auto best = solve(best_f);
  if (!best) return unexpected<Error>(best.error());
  if (opt_.adapt_focal && updates_ < opt_.focal_updates) {
    // Golden-section search on log f; the energy is a smooth function of f through the fit.
    double lo = std::log(opt_.min_focal_px), hi = std::log(opt_.max_focal_px);
    const double gr = 0.5 * (std::sqrt(5.0) - 1);
    double x1 = hi - gr * (hi - lo), x2 = lo + gr * (hi - lo);
    auto e1 = solve(std::exp(x1)), e2 = solve(std::exp(x2));
    if (!e1 || !e2) return unexpected<Error>((e1 ? e2 : e1).error());
    for (int it = 0; it < opt_.focal_steps; ++it) {
      if (e1->energy < e2->energy) {
        hi = x2; x2 = x1; e2 = std::move(e1);
        x1 = hi - gr * (hi - lo);
        e1 = solve(std::exp(x1));
        if (!e1) return unexpected<Error>(e1.error());
      } else {
        lo = x1; x1 = x2; e1 = std::move(e2);
        x2 = lo + gr * (hi - lo);
        e2 = solve(std::exp(x2));
        if (!e2) return unexpected<Error>(e2.error());
      }
    }
    const double xf = e1->energy < e2->energy ? x1 : x2;
    auto& ef = e1->energy < e2->energy ? e1 : e2;
    if (ef->energy < best->energy) {
      best_f = std::exp(xf);
      best = std::move(ef);
    }
  }
  camera_.focal_px = best_f;
  identity_ = best->identity;
  ++updates_;
  return best->energy;
}

}  // namespace facet::tracker
