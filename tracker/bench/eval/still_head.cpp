#include "eval/still_head.h"

#include <algorithm>
#include <cmath>
#include <fstream>

#include <Eigen/Geometry>

#include "facet/tracker/dde_shape.h"
#include "facet/tracker/refit.h"

namespace facet::tracker::tools {

namespace {
// The RMS distance of the rigid points (the eyes' corners, the nose) from their centroid, px.
template <class Point>
double rigid_radius(Point point) {
  double cx = 0, cy = 0;
  for (int k : kDepthLandmarks) cx += point(k).first, cy += point(k).second;
  cx /= std::size(kDepthLandmarks), cy /= std::size(kDepthLandmarks);
  double s = 0;
  for (int k : kDepthLandmarks) s += std::pow(point(k).first - cx, 2) + std::pow(point(k).second - cy, 2);
  return std::sqrt(s / std::size(kDepthLandmarks));
}
}  // namespace

void StillHead::add(const TrackResult& r, const std::vector<float>& dlib) {
  Row row{r.seq, r.state == TrackState::kTracking, r.focal_px, 0, r.translation_mm[2], 0, 0, 0, 0, NAN, NAN};
  if (dlib.size() == 2 * size_t(kNumLandmarks))
    row.dlib_rigid_px = rigid_radius([&](int k) { return std::pair{double(dlib[2 * size_t(k)]), double(dlib[2 * size_t(k) + 1])}; });
  row.rigid_px = rigid_radius([&](int k) { return std::pair{double(r.landmarks[size_t(k)].x), double(r.landmarks[size_t(k)].y)}; });
  if (row.tracked) {
    const Eigen::Quaterniond q(r.rotation[0], r.rotation[1], r.rotation[2], r.rotation[3]);
    const Eigen::Vector3d ypr = euler_deg_from_rotation(q.normalized().toRotationMatrix());
    row.yaw = ypr.x(), row.pitch = ypr.y();
    const Point2f a = r.landmarks[36], b = r.landmarks[45];
    row.eye_px = std::hypot(double(a.x - b.x), double(a.y - b.y));
    if (!has_first_) first_z_ = row.z, has_first_ = true;
    row.fixed_z = row.z - first_z_;
    TrackResult smoothed = r;
    smoother_.smooth(smoothed);
    if (!neutral_.has()) neutral_.set(smoothed);  // PoseConverter: the first tracked frame is the neutral
    row.sink_z = neutral_.offset(smoothed)[2];
  } else {
    smoother_.reset();
  }
  rows_.push_back(row);
}

namespace {
double quantile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, size_t(p * double(v.size() - 1) + 0.5))];
}
}  // namespace

std::string StillHead::summary() const {
  std::vector<double> eye;
  for (const Row& r : rows_)
    if (r.tracked) eye.push_back(r.eye_px);
  const double median = quantile(eye, 0.5);
  std::vector<double> z[3];
  int changes = 0;
  for (size_t i = 0; i < rows_.size(); ++i) {
    const Row& r = rows_[i];
    if (i > 0 && r.focal != rows_[i - 1].focal) ++changes;
    if (!r.tracked || !(std::fabs(r.eye_px / median - 1) <= band_)) continue;
    z[0].push_back(r.z), z[1].push_back(r.fixed_z), z[2].push_back(r.sink_z);
  }
  // The step at each focal change: the median over the 10 tracked frames after it minus the median
  // over the 10 before (the head does not move in a third of a second: what remains is the change).
  double step[3] = {0, 0, 0};
  for (size_t i = 1; i < rows_.size(); ++i) {
    if (rows_[i].focal == rows_[i - 1].focal) continue;
    std::vector<double> before[3], after[3];
    for (size_t k = i; k-- > 0 && before[0].size() < 10;)
      if (rows_[k].tracked) before[0].push_back(rows_[k].z), before[1].push_back(rows_[k].fixed_z), before[2].push_back(rows_[k].sink_z);
    for (size_t k = i; k < rows_.size() && after[0].size() < 10; ++k)
      if (rows_[k].tracked) after[0].push_back(rows_[k].z), after[1].push_back(rows_[k].fixed_z), after[2].push_back(rows_[k].sink_z);
    if (before[0].empty() || after[0].empty()) continue;
    for (int w = 0; w < 3; ++w) {
      const double d = quantile(after[w], 0.5) - quantile(before[w], 0.5);
      if (std::fabs(d) > std::fabs(step[w])) step[w] = d;
    }
  }
  auto range = [](const std::vector<double>& v) {
    return v.empty() ? 0.0 : *std::max_element(v.begin(), v.end()) - *std::min_element(v.begin(), v.end());
  };
  auto spread = [](const std::vector<double>& v) { return quantile(v, 0.95) - quantile(v, 0.05); };
  char line[512];
  std::snprintf(line, sizeof line,
                "still_head band=%.0f%% eye_px_median=%.1f frames=%zu of=%zu focal_changes=%d focal_step_mm tracker=%.1f "
                "sink_fixed=%.1f sink=%.1f z_range_mm tracker=%.1f sink_fixed=%.1f sink=%.1f z_p5_p95_mm tracker=%.1f "
                "sink_fixed=%.1f sink=%.1f",
                100 * band_, median, z[0].size(), eye.size(), changes, step[0], step[1], step[2], range(z[0]),
                range(z[1]), range(z[2]), spread(z[0]), spread(z[1]), spread(z[2]));
  return line;
}

std::string StillHead::windows_summary(int frames, double size_band) const {
  const size_t n = rows_.size(), w = size_t(std::max(1, frames));
  std::vector<double> size(n, NAN);
  for (size_t i = 0; i < n; ++i) {
    double sum = 0;
    int count = 0;
    for (size_t k = i >= 3 ? i - 3 : 0; k <= std::min(n - 1, i + 3); ++k)
      if (std::isfinite(rows_[k].dlib_rigid_px)) sum += rows_[k].dlib_rigid_px, ++count;
    if (count > 0) size[i] = sum / count;
  }
  std::vector<double> ranges;
  for (size_t i = 0; i + w <= n;) {
    double lo = INFINITY, hi = -INFINITY, zlo = INFINITY, zhi = -INFINITY, mean = 0;
    bool ok = true;
    for (size_t k = i; k < i + w && ok; ++k) {
      const Row& r = rows_[k];
      ok = r.tracked && std::isfinite(size[k]) && std::fabs(r.yaw) <= 10 && std::fabs(r.pitch) <= 10;
      lo = std::min(lo, size[k]), hi = std::max(hi, size[k]), mean += size[k] / double(w);
      zlo = std::min(zlo, r.sink_z), zhi = std::max(zhi, r.sink_z);
    }
    if (ok && hi - lo <= size_band * mean) {
      ranges.push_back(zhi - zlo);
      i += w;
    } else {
      ++i;
    }
  }
  char line[256];
  std::snprintf(line, sizeof line, "still_windows frames=%d size_within=%.1f%% windows=%zu sink_z_range_mm median=%.1f p90=%.1f max=%.1f",
                frames, 100 * size_band, ranges.size(), quantile(ranges, 0.5), quantile(ranges, 0.9),
                ranges.empty() ? 0.0 : *std::max_element(ranges.begin(), ranges.end()));
  return line;
}

bool StillHead::write_table(const std::string& path) const {
  std::ofstream o(path);
  o << "frame\ttracked\tfocal_px\teye_px\ttz_mm\tsink_fixed_z_mm\tsink_z_mm\tyaw_deg\tpitch_deg\tdlib_rigid_px\trigid_px\n";
  for (const Row& r : rows_)
    o << r.seq << '\t' << int(r.tracked) << '\t' << r.focal << '\t' << r.eye_px << '\t' << r.z << '\t' << r.fixed_z
      << '\t' << r.sink_z << '\t' << r.yaw << '\t' << r.pitch << '\t' << r.dlib_rigid_px << '\t' << r.rigid_px << '\n';
  return bool(o);
}

}  // namespace facet::tracker::tools
