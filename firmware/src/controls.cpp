#include "facet/firmware/controls.h"

#include <algorithm>

namespace facet::firmware {

Controls::Controls(const ControlsConfig& config) : config_(config), smoother_(config_.smoothing) {}

void Controls::reset() { smoother_.reset(); }

void Controls::apply(tracker::TrackResult& r) {
  if (r.state != tracker::TrackState::kTracking) {
    reset();
  } else if (config_.smoothing.enabled) {
    smoother_.smooth(r);
  }
  for (int i = 0; i < tracker::kNumBlendshapes; ++i) {
    r.blendshapes[size_t(i)] = std::clamp(r.blendshapes[size_t(i)] * config_.gain[size_t(i)], 0.0f, 1.0f);
  }
}

}  // namespace facet::firmware
