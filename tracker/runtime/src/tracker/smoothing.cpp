#include "facet/tracker/smoothing.h"

#include <algorithm>
#include <cmath>

namespace facet::tracker {

namespace {

using Quat = std::array<float, 4>;  // w, x, y, z

Quat normalized(Quat q) {
  float n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  if (n < 1e-12f) return {1, 0, 0, 0};
  for (auto& c : q) c /= n;
  return q;
}

double smoothing_alpha(double cutoff_hz, double dt) {
  double tau = 1.0 / (2 * M_PI * cutoff_hz);
  return 1.0 / (1.0 + tau / dt);
}

}  // namespace

double OneEuroFilter::filter(double x, double t) {
  if (!primed_) {
    primed_ = true;
    x_prev_ = x;
    dx_prev_ = 0;
    t_prev_ = t;
    return x;
  }
  double dt = t - t_prev_;
  if (dt <= 0) return x_prev_;  // same timestamp: nothing new to learn
  double dx = (x - x_prev_) / dt;
  double a_d = smoothing_alpha(d_cutoff_, dt);
  double dx_hat = a_d * dx + (1 - a_d) * dx_prev_;
  double cutoff = min_cutoff_ + beta_ * std::fabs(dx_hat);
  double a = smoothing_alpha(cutoff, dt);
  double x_hat = a * x + (1 - a) * x_prev_;
  x_prev_ = x_hat;
  dx_prev_ = dx_hat;
  t_prev_ = t;
  return x_hat;
}

ResultSmoother::ResultSmoother(const SmoothingOptions& s) {
  for (auto& f : filters_) f = OneEuroFilter(s.min_cutoff_hz, s.beta, s.d_cutoff_hz);
}

void ResultSmoother::reset() {
  for (auto& f : filters_) f.reset();
  filtering_ = false;
}

void ResultSmoother::smooth(TrackResult& r) {
  const double t = double(r.capture_ns) * 1e-9;
  size_t k = 0;
  // Keep the quaternion in the hemisphere of the previous one so the filter does not average q and -q.
  Quat q = r.rotation;
  float dot = q[0] * last_q_[0] + q[1] * last_q_[1] + q[2] * last_q_[2] + q[3] * last_q_[3];
  if (filtering_ && dot < 0) {
    for (auto& c : q) c = -c;
  }
  for (int i = 0; i < 4; ++i) q[size_t(i)] = float(filters_[k++].filter(q[size_t(i)], t));
  r.rotation = normalized(q);
  last_q_ = r.rotation;
  if (filtering_ && r.focal_px > 0 && last_focal_px_ > 0 && r.focal_px != last_focal_px_)
    filters_[k + 2].rescale(double(r.focal_px) / double(last_focal_px_));  // z; x and y stay
  last_focal_px_ = r.focal_px;
  for (auto& v : r.translation_mm) v = float(filters_[k++].filter(v, t));
  for (auto& v : r.blendshapes) v = std::clamp(float(filters_[k++].filter(v, t)), 0.0f, 1.0f);
  for (auto& p : r.landmarks) {
    p.x = float(filters_[k++].filter(p.x, t));
    p.y = float(filters_[k++].filter(p.y, t));
  }
  filtering_ = true;
}

}  // namespace facet::tracker
