// Landmark-offset and contour-fraction calibration (calibration.h).
#include "model/calibration.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <atomic>
#include <thread>

#include "facet/tracker/fmodel_format.h"

namespace facet::tracker {

void parallel_for(int n, int threads, const std::function<void(int)>& fn) {
  std::atomic<int> next{0};
  auto work = [&] {
    for (int i = next++; i < n; i = next++) fn(i);
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < std::max(1, threads); ++t) pool.emplace_back(work);
  work();
  for (auto& t : pool) t.join();
}

namespace {

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

struct FaceFit {
  bool ok = false;
  DdeShape shape;
  Eigen::VectorXd u;
  ContourParams nearest;
  double nme = 0;
};

std::vector<FaceFit> fit_all(const FaceModel& m, const std::vector<FitObservation>& faces, const FitOptions& fo,
                             int threads) {
  std::vector<FaceFit> out(faces.size());
  parallel_for(int(faces.size()), threads, [&](int i) {
    auto r = fit_image(m, faces[size_t(i)], fo);
    if (!r) return;
    FaceFit& f = out[size_t(i)];
    f.ok = true;
    f.shape = r->images[0].shape;
    f.u = r->identity;
    f.nearest = contour_nearest(m, f.u, faces[size_t(i)].camera, f.shape, faces[size_t(i)].points);
    f.nme = r->images[0].nme_sliding;
  });
  return out;
}

double median_nme(const std::vector<FaceFit>& fits) {
  std::vector<double> v;
  for (const FaceFit& f : fits)
    if (f.ok) v.push_back(f.nme);
  return median(v);
}

}  // namespace

Result<CalibrationStats> calibrate(FaceModel& m, const std::vector<FitObservation>& faces, const CalibrationOptions& opt,
                                   const std::function<void(const std::string&)>& progress) {
  if (faces.empty()) return fail(EINVAL, "calibrate: no faces");
  FitOptions fo;
  fo.lambda_expression = opt.lambda_expression;
  CalibrationStats stats;
  Eigen::VectorXd& delta = FmodelCodec::offsets(m);
  std::vector<FaceFit> fits;
  for (int round = 0; round < opt.rounds; ++round) {
    fits = fit_all(m, faces, fo, opt.threads);
    if (round == 0) stats.median_nme_before = median_nme(fits);
    std::vector<Eigen::Matrix3d> A(kNumLandmarks, Eigen::Matrix3d::Zero());
    std::vector<Eigen::Vector3d> b(kNumLandmarks, Eigen::Vector3d::Zero());
    ProjectionJacobian jac;
    for (size_t i = 0; i < faces.size(); ++i) {
      const FaceFit& f = fits[i];
      if (!f.ok) continue;
      const FitObservation& o = faces[i];
      const double sn = 100.0 / (o.points.col(36) - o.points.col(45)).norm();
      const Landmarks2d p = project_3d(m, f.u, o.camera, f.shape, f.nearest, &jac);
      for (int k = 0; k < kNumLandmarks; ++k) {
        const Eigen::Matrix<double, 2, 3> J = sn * jac.block<2, 3>(2 * k, 3) * f.shape.rotation;
        const Eigen::Vector2d r = sn * (o.points.col(k) - p.col(k));
        A[size_t(k)] += J.transpose() * J;
        b[size_t(k)] += J.transpose() * r;
      }
    }
    Eigen::VectorXd next(3 * kNumLandmarks);
    for (int k = 0; k < kNumLandmarks; ++k) {
      const Eigen::Vector3d old = delta.segment<3>(3 * k);
      next.segment<3>(3 * k) =
          (A[size_t(k)] + opt.ridge * Eigen::Matrix3d::Identity()).ldlt().solve(A[size_t(k)] * old + b[size_t(k)]);
    }
    for (int k = 0; k < kNumLandmarks; ++k) {  // mirror symmetry: x ↦ −x between partners
      const Eigen::Vector3d a = next.segment<3>(3 * k);
      Eigen::Vector3d mb = next.segment<3>(3 * kMirrorLandmark[size_t(k)]);
      mb.x() = -mb.x();
      delta.segment<3>(3 * k) = (0.5 * (a + mb)).cast<float>().cast<double>();
    }
    if (progress)
      progress("calibrate: round " + std::to_string(round + 1) + "/" + std::to_string(opt.rounds) +
               " median NME (sliding) " + std::to_string(median_nme(fits)) + " %");
  }
  fits = fit_all(m, faces, fo, opt.threads);
  stats.median_nme_after = median_nme(fits);
  // Contour fractions: the median fraction at which the fitted (nearest-point) jaw points sit.
  auto& frac = FmodelCodec::fractions(m);
  std::vector<std::vector<double>> per(kNumJawLandmarks);
  for (size_t i = 0; i < faces.size(); ++i) {
    if (!fits[i].ok) continue;
    const auto f = contour_fractions_of(m, fits[i].u, faces[i].camera, fits[i].shape, fits[i].nearest);
    for (int k = 0; k < kNumJawLandmarks; ++k) per[size_t(k)].push_back(f[size_t(k)]);
  }
  for (int k = 0; k < kNumJawLandmarks; ++k)
    frac[size_t(k)] = k == kChinLandmark ? 0.0 : double(float(median(per[size_t(k)])));
  std::vector<double> mags;
  for (int k = 0; k < kNumLandmarks; ++k) mags.push_back(delta.segment<3>(3 * k).norm());
  stats.median_offset_mm = median(mags);
  stats.max_offset_mm = *std::max_element(mags.begin(), mags.end());
  return stats;
}

}  // namespace facet::tracker
