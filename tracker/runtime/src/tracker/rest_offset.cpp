#include "facet/tracker/rest_offset.h"

#include <algorithm>

#include "facet/tracker/face_model.h"

namespace facet::tracker {

RestOffset::RestOffset(const RestOffsetOptions& options) : opt_(options) {
  quantile_.fill(opt_.quantile);
  for (const char* n : {"jawOpen", "mouthClose", "eyeBlink_L", "eyeBlink_R"}) quantile_[size_t(ict_index(n))] = opt_.active_quantile;
  reset();
}

void RestOffset::reset() {
  for (auto& h : hist_) h.fill(0.0);
  zero_.fill(opt_.prior_frames);
  rest_.setZero();
  increment_ = 1;
  total_ = opt_.prior_frames;
  frames_ = 0;
}

void RestOffset::observe(const ExpressionVector& e) {
  const double decay = 1.0 - 1.0 / std::max(opt_.window_frames, 1.0);
  increment_ /= decay;
  if (increment_ > 1e200) {
    // Rescale to keep the masses finite (the shape of the distribution is unchanged).
    const double s = 1.0 / increment_;
    for (auto& h : hist_)
      for (double& m : h) m *= s;
    for (double& m : zero_) m *= s;
    total_ *= s;
    increment_ = 1;
  }
  total_ += increment_;
  ++frames_;
  for (int k = 0; k < kNumIctExpressions; ++k) {
    const double target = quantile_[size_t(k)] * total_;
    const double v = e(k);
    auto& h = hist_[size_t(k)];
    if (v <= 0.0) zero_[size_t(k)] += increment_;
    else h[size_t(std::min(int(v * kBins), kBins - 1))] += increment_;
    // The quantile: the point mass at 0, then each bin spread evenly over its width.
    double n = 0, cum = zero_[size_t(k)];
    if (cum < target) {
      for (int b = 0; b < kBins; ++b) {
        if (cum + h[size_t(b)] >= target) {
          n = (b + (target - cum) / h[size_t(b)]) / kBins;
          break;
        }
        cum += h[size_t(b)];
        n = double(b + 1) / kBins;  // rounding: target beyond the last bin
      }
    }
    rest_(k) = std::min(n, opt_.max_rest);
  }
}

ExpressionVector RestOffset::relative(const ExpressionVector& e) const {
  return ((e - rest_).array() / (1.0 - rest_.array())).cwiseMax(0.0).cwiseMin(1.0).matrix();
}

}  // namespace facet::tracker
