#include "facet/firmware/controls.h"

#include <algorithm>
#include <cmath>
#include <string>

namespace facet::firmware {

namespace {

using Quat = std::array<float, 4>;  // w, x, y, z

Quat mul(const Quat& a, const Quat& b) {
  return {a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
          a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
          a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
          a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]};
}

Quat conj(const Quat& q) { return {q[0], -q[1], -q[2], -q[3]}; }

Quat normalized(Quat q) {
  float n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  if (n < 1e-12f) return {1, 0, 0, 0};
  for (auto& c : q) c /= n;
  return q;
}

constexpr Quat kLookingIntoCamera = {0, 1, 0, 0};  // 180° about x (DESIGN §2)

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

Controls::Controls(const ControlsConfig& config) : config_(config) {
  for (int i = 0; i < tracker::kNumBlendshapes; ++i) {
    std::string n(tracker::kArkitNames[size_t(i)]);
    mirror_of_[size_t(i)] = i;
    for (auto [from, to] : {std::pair{"Left", "Right"}, std::pair{"Right", "Left"}}) {
      auto p = n.find(from);
      if (p != std::string::npos) {
        std::string partner = n.substr(0, p) + to + n.substr(p + std::string(from).size());
        int j = tracker::arkit_index(partner);
        if (j >= 0) mirror_of_[size_t(i)] = j;
      }
    }
  }
  const auto& s = config_.smoothing;
  for (auto& f : filters_) f = OneEuroFilter(s.min_cutoff_hz, s.beta, s.d_cutoff_hz);
  if (config_.recenter == RecenterMode::kFirstTracked) recenter_requested_ = true;
}

void Controls::reset() {
  for (auto& f : filters_) f.reset();
  filtering_ = false;
}

void Controls::smooth(tracker::TrackResult& r) {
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
  for (auto& v : r.translation_mm) v = float(filters_[k++].filter(v, t));
  for (auto& v : r.blendshapes) v = std::clamp(float(filters_[k++].filter(v, t)), 0.0f, 1.0f);
  for (auto& p : r.landmarks) {
    p.x = float(filters_[k++].filter(p.x, t));
    p.y = float(filters_[k++].filter(p.y, t));
  }
  filtering_ = true;
}

void Controls::apply(tracker::TrackResult& r) {
  const bool tracking = r.state == tracker::TrackState::kTracking;
  if (!tracking) {
    reset();
  } else if (config_.smoothing.enabled) {
    smooth(r);
  }
  if (tracking && recenter_requested_.exchange(false, std::memory_order_relaxed)) {
    center_ = mul(kLookingIntoCamera, conj(normalized(r.rotation)));
    have_center_ = true;
  }
  if (have_center_) r.rotation = normalized(mul(center_, r.rotation));
  if (config_.mirror) {
    auto w = r.blendshapes;
    for (int i = 0; i < tracker::kNumBlendshapes; ++i) r.blendshapes[size_t(i)] = w[size_t(mirror_of_[size_t(i)])];
    r.rotation = {r.rotation[0], r.rotation[1], -r.rotation[2], -r.rotation[3]};
    r.translation_mm[0] = -r.translation_mm[0];
  }
  for (int i = 0; i < tracker::kNumBlendshapes; ++i) {
    r.blendshapes[size_t(i)] = std::clamp(r.blendshapes[size_t(i)] * config_.gain[size_t(i)], 0.0f, 1.0f);
  }
}

}  // namespace facet::firmware
