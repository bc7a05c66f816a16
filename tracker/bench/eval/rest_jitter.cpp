#include "eval/rest_jitter.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>

namespace facet::tracker::tools {

void append_still(std::vector<SequenceStep>& steps, int frames) {
  for (int i = 0; i < frames; ++i) {
    SequenceStep s;
    s.segment = "still";
    steps.push_back(s);
  }
}

RestJitter::RestJitter(int settle, const SmoothingOptions& smoothing)
    : settle_(settle), smoother_(smoothing), pose_depth_(settle) {}

namespace {

bool same_step(const SequenceStep& a, const SequenceStep& b) {
  return a.yaw == b.yaw && a.pitch == b.pitch && a.roll == b.roll && a.expression == b.expression;
}

Eigen::Quaterniond quat(const std::array<float, 4>& q) { return Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized(); }

double angle_deg(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  return 2 * std::acos(std::min(1.0, std::fabs(a.dot(b)))) * 180 / M_PI;
}

}  // namespace

void RestJitter::begin() {
  pose_depth_.begin();
  close_run();
  smoother_.reset();
  has_prev_step_ = false;
}

void RestJitter::add(const SequenceStep& step, const TrackResult& r, const SyntheticFrame& truth) {
  TrackResult filtered = r;
  if (r.state == TrackState::kTracking) smoother_.smooth(filtered);
  else smoother_.reset();
  pose_depth_.add(step, r, filtered, truth);
  const bool still = has_prev_step_ && same_step(step, prev_step_);
  prev_step_ = step;
  has_prev_step_ = true;
  if (!still || r.state != TrackState::kTracking) {
    close_run();  // a lost frame ends the run too: the filter restarts after it
    run_length_ = still ? 0 : 1;
    return;
  }
  if (++run_length_ <= settle_) return;
  run_[0].push_back({r.rotation, r.translation_mm, r.landmarks});
  run_[1].push_back({filtered.rotation, filtered.translation_mm, filtered.landmarks});
  run_eye_.push_back((truth.landmarks.col(36) - truth.landmarks.col(45)).norm());
}

void RestJitter::close_run() {
  const size_t n = run_[0].size();
  if (n >= 2) {
    ++runs_;
    for (int w = 0; w < 2; ++w) {
      const std::vector<Sample>& v = run_[w];
      // Means: the quaternions sign-aligned to the first and averaged (a still run spans a few degrees).
      Eigen::Vector4d qs = Eigen::Vector4d::Zero();
      Eigen::Vector3d ts = Eigen::Vector3d::Zero();
      std::vector<Eigen::Vector2d> ls(kNumLandmarks, Eigen::Vector2d::Zero());
      const Eigen::Quaterniond q0 = quat(v[0].q);
      for (const Sample& s : v) {
        Eigen::Quaterniond q = quat(s.q);
        if (q.dot(q0) < 0) q.coeffs() = -q.coeffs();
        qs += q.coeffs();
        ts += Eigen::Vector3d(s.t[0], s.t[1], s.t[2]);
        for (int k = 0; k < kNumLandmarks; ++k) ls[size_t(k)] += Eigen::Vector2d(s.lm[size_t(k)].x, s.lm[size_t(k)].y);
      }
      Eigen::Quaterniond qm;
      qm.coeffs() = qs / double(n);
      qm.normalize();
      ts /= double(n);
      for (auto& l : ls) l /= double(n);
      for (size_t i = 0; i < n; ++i) {
        const Sample& s = v[i];
        const double eye = run_eye_[i];
        const double a = angle_deg(quat(s.q), qm);
        mean_sq_[w][1] += a * a;
        mean_sq_[w][2] += (Eigen::Vector3d(s.t[0], s.t[1], s.t[2]) - ts).squaredNorm();
        for (int k = 0; k < kNumLandmarks; ++k) {
          const double d = 100 * (Eigen::Vector2d(s.lm[size_t(k)].x, s.lm[size_t(k)].y) - ls[size_t(k)]).norm() / eye;
          mean_sq_[w][0] += d * d;
        }
        if (i == 0) continue;
        const Sample& p = v[i - 1];
        const double b = angle_deg(quat(s.q), quat(p.q));
        step_sq_[w][1] += b * b;
        step_sq_[w][2] += (Eigen::Vector3d(s.t[0] - p.t[0], s.t[1] - p.t[1], s.t[2] - p.t[2])).squaredNorm();
        for (int k = 0; k < kNumLandmarks; ++k) {
          const double d = 100 * std::hypot(double(s.lm[size_t(k)].x - p.lm[size_t(k)].x),
                                            double(s.lm[size_t(k)].y - p.lm[size_t(k)].y)) / eye;
          step_sq_[w][0] += d * d;
        }
      }
    }
    mean_n_ += long(n);
    step_n_ += long(n) - 1;
  }
  run_[0].clear(), run_[1].clear(), run_eye_.clear();
  run_length_ = 0;
}

std::string RestJitter::summary() const {
  auto rms = [](double sq, long n) { return n > 0 ? std::sqrt(sq / double(n)) : 0.0; };
  const long lm = mean_n_ * kNumLandmarks, lm_step = step_n_ * kNumLandmarks;
  char line[600];
  std::snprintf(line, sizeof line,
                "rest_jitter frames=%ld runs=%d settle=%d around_mean landmarks_pct raw=%.3f filtered=%.3f rotation_deg "
                "raw=%.3f filtered=%.3f translation_mm raw=%.2f filtered=%.2f frame_to_frame landmarks_pct raw=%.3f "
                "filtered=%.3f rotation_deg raw=%.3f filtered=%.3f translation_mm raw=%.2f filtered=%.2f",
                mean_n_, runs_, settle_, rms(mean_sq_[0][0], lm), rms(mean_sq_[1][0], lm), rms(mean_sq_[0][1], mean_n_),
                rms(mean_sq_[1][1], mean_n_), rms(mean_sq_[0][2], mean_n_), rms(mean_sq_[1][2], mean_n_),
                rms(step_sq_[0][0], lm_step), rms(step_sq_[1][0], lm_step), rms(step_sq_[0][1], step_n_),
                rms(step_sq_[1][1], step_n_), rms(step_sq_[0][2], step_n_), rms(step_sq_[1][2], step_n_));
  return line;
}

void StillPoseDepth::begin() {
  close_run();
  has_prev_ = false;
}

void StillPoseDepth::add(const SequenceStep& step, const TrackResult& r, const TrackResult& filtered,
                         const SyntheticFrame& truth) {
  const bool same_pose = has_prev_ && step.yaw == prev_.yaw && step.pitch == prev_.pitch && step.roll == prev_.roll;
  prev_ = step;
  has_prev_ = true;
  if (!same_pose || r.state != TrackState::kTracking) {
    close_run();
    run_length_ = same_pose ? 0 : 1;
    return;
  }
  if (++run_length_ <= settle_) return;
  if (run_[0].empty()) f0_ = r.focal_px;
  const double k = r.focal_px > 0 ? f0_ / r.focal_px : 1;
  run_[0].push_back(k * r.translation_mm[2]);
  run_[1].push_back(k * filtered.translation_mm[2]);
  run_[2].push_back(truth.truth.translation_mm.z());
}

void StillPoseDepth::close_run() {
  const size_t n = run_[0].size();
  if (n >= 2) {
    for (int w = 0; w < 3; ++w) {
      const auto [lo, hi] = std::minmax_element(run_[w].begin(), run_[w].end());
      ranges_[w].push_back(*hi - *lo);
      if (w == 2) continue;
      double mean = 0;
      for (double z : run_[w]) mean += z;
      mean /= double(n);
      for (double z : run_[w]) sq_[w] += (z - mean) * (z - mean);
    }
    n_ += long(n);
  }
  for (auto& v : run_) v.clear();
  run_length_ = 0;
}

std::string StillPoseDepth::summary() const {
  auto median = [](std::vector<double> v) {
    if (v.empty()) return 0.0;
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
  };
  auto max = [](const std::vector<double>& v) { return v.empty() ? 0.0 : *std::max_element(v.begin(), v.end()); };
  auto sd = [&](int w) { return n_ > 0 ? std::sqrt(sq_[w] / double(n_)) : 0.0; };
  char line[400];
  std::snprintf(line, sizeof line,
                "still_pose_depth runs=%zu frames=%ld settle=%d z_range_mm median raw=%.1f filtered=%.1f truth=%.1f max "
                "raw=%.1f filtered=%.1f truth=%.1f z_sd_mm raw=%.2f filtered=%.2f",
                ranges_[0].size(), n_, settle_, median(ranges_[0]), median(ranges_[1]), median(ranges_[2]),
                max(ranges_[0]), max(ranges_[1]), max(ranges_[2]), sd(0), sd(1));
  return line;
}

}  // namespace facet::tracker::tools
