#pragma once
// HealthMonitor: when a slot booting on trial counts as healthy (DESIGN §7): the camera delivers
// frames, the tracker runs and the outputs publish without new errors, continuously for
// `healthy_for_ns`, measured on the caller's clock (tests pass their own; facetd passes
// CLOCK_MONOTONIC). Any unhealthy observation restarts the count.
// Thread safety: none; facetd's main thread owns it.

#include <cstdint>
#include <string>

namespace facet::firmware::update {

struct HealthSample {
  bool camera_up = false;      // frames captured since the previous sample
  bool tracker_running = false;  // the tracker thread's heartbeat advanced
  bool outputs_up = false;     // no sink error since the previous sample (and USB bound if used)
  bool healthy() const { return camera_up && tracker_running && outputs_up; }
};

class HealthMonitor {
 public:
  explicit HealthMonitor(int64_t healthy_for_ns) : need_ns_(healthy_for_ns) {}
  // True exactly once: on the first sample that completes healthy_for_ns of healthy samples.
  bool observe(int64_t now_ns, const HealthSample& s);
  bool reported() const { return reported_; }
  // What is missing, for the status line ("camera", "tracker", "outputs" or "").
  std::string missing() const { return missing_; }

 private:
  int64_t need_ns_;
  int64_t healthy_since_ = -1;
  bool reported_ = false;
  std::string missing_ = "camera tracker outputs";
};

}  // namespace facet::firmware::update
