// facet-eval synthetic --gaze: painted eyes with exact gaze truth, and its scoring (synthetic_gaze.h).
#include "eval/synthetic_gaze.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>

namespace facet::tracker::tools {
namespace {

constexpr double kPi = std::numbers::pi, kRad = kPi / 180;

bool inside(const std::array<cv::Point2d, 6>& poly, double x, double y) {
  bool in = false;
  for (size_t i = 0, j = poly.size() - 1; i < poly.size(); j = i++)
    if ((poly[i].y > y) != (poly[j].y > y) &&
        x < (poly[j].x - poly[i].x) * (y - poly[i].y) / (poly[j].y - poly[i].y) + poly[i].x)
      in = !in;
  return in;
}

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, size_t(q * double(v.size() - 1) + 0.5))];
}

}  // namespace

Eigen::Vector3d gaze_vector(double yaw_deg, double pitch_deg) {
  return {std::sin(yaw_deg * kRad) * std::cos(pitch_deg * kRad), std::sin(pitch_deg * kRad),
          std::cos(yaw_deg * kRad) * std::cos(pitch_deg * kRad)};
}

std::vector<SequenceStep> gaze_sequence(const SequenceOptions& o) {
  const int n = std::max(2, o.segment_frames);
  std::vector<SequenceStep> steps;
  auto add = [&](const std::string& name, int frames, auto&& set) {
    for (int i = 0; i < frames; ++i) {
      SequenceStep s;
      s.segment = name;
      s.eyes = true;
      set(s, double(i) / double(frames));
      steps.push_back(s);
    }
  };
  // A Lissajous path over ±25° × ±15°, starting and ending at the centre.
  auto path = [](SequenceStep& s, double t) {
    s.gaze_yaw = 25 * std::sin(2 * kPi * 2 * t);
    s.gaze_pitch = 15 * std::sin(2 * kPi * 3 * t);
  };
  add("gaze", 3 * n, [&](SequenceStep& s, double t) { path(s, t); });
  add("gaze_head", 4 * n, [&](SequenceStep& s, double t) {
    s.yaw = 20 * std::sin(2 * kPi * t);
    path(s, t);
  });
  auto blink = [&](const std::string& name, std::initializer_list<const char*> shapes) {
    add(name, n, [&](SequenceStep& s, double t) {
      s.gaze_yaw = 12, s.gaze_pitch = -6;  // held through the blink
      for (const char* sh : shapes) s.expression[ict_index(sh)] = 0.5 * (1 - std::cos(2 * kPi * t));
    });
  };
  blink("eyeBlink", {"eyeBlink_L", "eyeBlink_R"});
  blink("eyeBlink_L", {"eyeBlink_L"});
  blink("eyeBlink_R", {"eyeBlink_R"});
  return steps;
}

void paint_eyes(cv::Mat& image, const FaceModel& model, const EyeballModel& eyeball, const FitRecord& fit,
                const DdeShape& truth, const Landmarks2d& landmarks, double yaw_deg, double pitch_deg) {
  const auto centres = eyeball.centres(model, fit.identity, truth.expression);
  const Eigen::Vector3d g = truth.rotation * gaze_vector(yaw_deg, pitch_deg);
  const double cos_iris = std::cos(kIrisHalfAngleDeg * kRad), cos_limbus = std::cos((kIrisHalfAngleDeg - 2.5) * kRad),
               cos_pupil = std::cos(kPupilHalfAngleDeg * kRad);
  const PinholeCamera& cam = fit.camera;
  for (int eye = 0; eye < 2; ++eye) {
    const int k0 = kEyeFirstLandmark[eye];
    std::array<cv::Point2d, 6> poly;
    double x0 = 1e9, y0 = 1e9, x1 = -1e9, y1 = -1e9;
    for (int k = 0; k < 6; ++k) {
      poly[size_t(k)] = {landmarks(0, k0 + k), landmarks(1, k0 + k)};
      x0 = std::min(x0, poly[size_t(k)].x), x1 = std::max(x1, poly[size_t(k)].x);
      y0 = std::min(y0, poly[size_t(k)].y), y1 = std::max(y1, poly[size_t(k)].y);
    }
    const int ix0 = std::max(0, int(std::floor(x0)) - 1), iy0 = std::max(0, int(std::floor(y0)) - 1);
    const int ix1 = std::min(image.cols - 1, int(std::ceil(x1)) + 1), iy1 = std::min(image.rows - 1, int(std::ceil(y1)) + 1);
    if (ix1 <= ix0 || iy1 <= iy0) continue;
    // The opening's colours: the sclera is the mean of its brightest third.
    std::vector<std::pair<int, cv::Vec3b>> px;
    for (int y = iy0; y <= iy1; ++y)
      for (int x = ix0; x <= ix1; ++x)
        if (inside(poly, x, y)) {
          const cv::Vec3b c = image.at<cv::Vec3b>(y, x);
          px.push_back({c[0] + 2 * c[1] + c[2], c});
        }
    if (px.size() < 3) continue;
    std::sort(px.begin(), px.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
    cv::Vec3d sclera(0, 0, 0);
    const size_t top = std::max<size_t>(1, px.size() / 3);
    for (size_t i = 0; i < top; ++i) sclera += cv::Vec3d(px[i].second);
    sclera /= double(top);
    const cv::Vec3d iris = sclera * 0.36, limbus = sclera * 0.22, pupil = sclera * 0.08;
    const Eigen::Vector3d c = truth.rotation * centres[size_t(eye)] + truth.translation_mm;
    const Eigen::Vector2d shift = 0.5 * (truth.displacement.col(k0) + truth.displacement.col(k0 + 3));
    for (int y = iy0; y <= iy1; ++y)
      for (int x = ix0; x <= ix1; ++x) {
        cv::Vec3d sum(0, 0, 0);
        int cover = 0;
        for (int sy = 0; sy < 3; ++sy)
          for (int sx = 0; sx < 3; ++sx) {
            const double px_x = x + (sx - 1) / 3.0, px_y = y + (sy - 1) / 3.0;
            if (!inside(poly, px_x, px_y)) continue;
            ++cover;
            const Eigen::Vector3d ray =
                Eigen::Vector3d((px_x - shift.x() - cam.cx()) / cam.focal_px, (px_y - shift.y() - cam.cy()) / cam.focal_px, 1)
                    .normalized();
            const double rc = ray.dot(c), disc = rc * rc - c.squaredNorm() + kEyeballRadiusMm * kEyeballRadiusMm;
            cv::Vec3d col = sclera;
            if (disc >= 0) {
              const Eigen::Vector3d hit = (rc - std::sqrt(disc)) * ray;
              const double cos_t = (hit - c).dot(g) / kEyeballRadiusMm;
              col = cos_t > cos_pupil ? pupil : cos_t > cos_limbus ? iris : cos_t > cos_iris ? limbus : sclera;
            }
            sum += col;
          }
        if (cover == 0) continue;
        const double a = cover / 9.0;
        cv::Vec3b& dst = image.at<cv::Vec3b>(y, x);
        for (int ch = 0; ch < 3; ++ch)
          dst[ch] = cv::saturate_cast<uint8_t>(a * sum[ch] / cover + (1 - a) * dst[ch]);
      }
  }
}

GazeEval evaluate_gaze(const SequenceStep& step, const TrackResult& r) {
  GazeEval e;
  e.truth_yaw = step.gaze_yaw, e.truth_pitch = step.gaze_pitch;
  const bool open = step.expression[ict_index("eyeBlink_L")] < 0.3 && step.expression[ict_index("eyeBlink_R")] < 0.3;
  const bool tracked = r.state == TrackState::kTracking;
  e.scored = tracked && open;
  if (!tracked) return e;
  const Eigen::Vector3d t = gaze_vector(step.gaze_yaw, step.gaze_pitch);
  for (int eye = 0; eye < 2; ++eye) {
    const EyeGaze& g = r.eyes[size_t(eye)];
    e.yaw[size_t(eye)] = g.yaw_deg, e.pitch[size_t(eye)] = g.pitch_deg, e.seen[size_t(eye)] = g.seen;
    e.err_deg[size_t(eye)] = std::acos(std::clamp(gaze_vector(g.yaw_deg, g.pitch_deg).dot(t), -1.0, 1.0)) / kRad;
  }
  return e;
}

void print_gaze(const std::vector<SequenceStep>& steps, const std::vector<GazeEval>& all,
                const std::vector<std::string>& segments) {
  (void)steps;
  std::vector<double> err_all, held;
  for (const char* seg : {"gaze", "gaze_head", "eyeBlink", "eyeBlink_L", "eyeBlink_R"}) {
    std::vector<double> err, ty, yy, tp, yp;
    int seen = 0, n = 0;
    for (size_t i = 0; i < all.size(); ++i) {
      if (segments[i] != seg) continue;
      const GazeEval& e = all[i];
      for (int eye = 0; eye < 2; ++eye) {
        if (!e.scored) {
          // Closed (or not tracked): how far the held gaze is from where the eyes were looking.
          if (e.yaw[size_t(eye)] != 0 || e.pitch[size_t(eye)] != 0) held.push_back(e.err_deg[size_t(eye)]);
          continue;
        }
        err.push_back(e.err_deg[size_t(eye)]);
        ty.push_back(e.truth_yaw), yy.push_back(e.yaw[size_t(eye)]);
        tp.push_back(e.truth_pitch), yp.push_back(e.pitch[size_t(eye)]);
        seen += e.seen[size_t(eye)], ++n;
      }
    }
    err_all.insert(err_all.end(), err.begin(), err.end());
    const Response ry = response(ty, yy), rp = response(tp, yp);
    std::printf("gaze %s median_deg=%.2f p90_deg=%.2f yaw_gain=%.3f yaw_offset_deg=%.2f yaw_corr=%.3f pitch_gain=%.3f "
                "pitch_offset_deg=%.2f pitch_corr=%.3f seen=%.1f%% n=%d\n",
                seg, quantile(err, 0.5), quantile(err, 0.9), ry.gain, ry.offset, ry.corr, rp.gain, rp.offset, rp.corr,
                n ? 100.0 * seen / n : 0.0, n);
  }
  std::printf("gaze_summary gaze_median_deg=%.2f gaze_p90_deg=%.2f held_median_deg=%.2f held_n=%zu n=%zu\n",
              quantile(err_all, 0.5), quantile(err_all, 0.9), quantile(held, 0.5), held.size(), err_all.size());
}

}  // namespace facet::tracker::tools
