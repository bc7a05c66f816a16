#pragma once
// Small pieces shared by the sink implementations (private to output/).

#include <cstdint>

#include "facet/tracker/track_result.h"

namespace facet::output {

// Lets through at most `rate_hz` results per second of capture time (0 = all). Uses the capture
// timestamps, not the wall clock, so it is deterministic under replay.
class RateLimiter {
 public:
  explicit RateLimiter(double rate_hz = 0) : period_ns_(rate_hz > 0 ? int64_t(1e9 / rate_hz) : 0) {}
  bool admit(int64_t capture_ns) {
    if (period_ns_ == 0) return true;
    if (has_last_ && capture_ns - last_ns_ < period_ns_ && capture_ns >= last_ns_) return false;
    has_last_ = true;
    last_ns_ = capture_ns;
    return true;
  }

 private:
  int64_t period_ns_;
  bool has_last_ = false;
  int64_t last_ns_ = 0;
};

inline bool is_tracking(const tracker::TrackResult& r) {
  return r.state == tracker::TrackState::kTracking;
}

}  // namespace facet::output
