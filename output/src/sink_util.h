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
  // Admits on a fixed schedule (one slot per period, 10% early tolerance) so a 30 fps stream
  // limited to 10 Hz gives 10 Hz, not 7.5; resynchronises after a gap or a backward jump.
  bool admit(int64_t capture_ns) {
    if (period_ns_ == 0) return true;
    if (!has_next_ || capture_ns < next_ns_ - 2 * period_ns_ || capture_ns > next_ns_ + period_ns_) {
      has_next_ = true;
      next_ns_ = capture_ns + period_ns_;
      return true;
    }
    if (capture_ns + period_ns_ / 10 < next_ns_) return false;
    next_ns_ += period_ns_;
    return true;
  }

 private:
  int64_t period_ns_;
  bool has_next_ = false;
  int64_t next_ns_ = 0;
};

inline bool is_tracking(const tracker::TrackResult& r) {
  return r.state == tracker::TrackState::kTracking;
}

}  // namespace facet::output
