#include "facet/firmware/update/health.h"

namespace facet::firmware::update {

bool HealthMonitor::observe(int64_t now_ns, const HealthSample& s) {
  missing_.clear();
  if (!s.camera_up) missing_ += "camera ";
  if (!s.tracker_running) missing_ += "tracker ";
  if (!s.outputs_up) missing_ += "outputs ";
  if (!missing_.empty()) missing_.pop_back();
  if (reported_) return false;
  if (!s.healthy()) {
    healthy_since_ = -1;
    return false;
  }
  if (healthy_since_ < 0) healthy_since_ = now_ns;
  if (now_ns - healthy_since_ < need_ns_) return false;
  reported_ = true;
  return true;
}

}  // namespace facet::firmware::update
