#include "eval/eval_video.h"

#include "eval/evaluation_tracker.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "eval/dlib_reference.h"
#include "eval/still_head.h"
#include "train/face_set.h"
#include "facet/tracker/regressor.h"
#include "facet/tracker/shape_space.h"
#include "facet/tracker/tracker.h"

namespace facet::tracker::tools {
namespace {

constexpr const char* kHelp = R"(usage: facet-eval video FILE [options]
Tracks a clip with the Tracker and runs dlib's 68-point predictor (HOG detector, largest face) on
every frame of the same clip.
  --frames N          stop after N frames (default: all)
)" FACET_EVALUATION_TRACKER_HELP R"(  --weights FILE      per-frame table: frame, state, the 52 ARKit weights (ARKit order, header row)
  --overlay FILE      overlay video (MJPG .avi; none by default): facet green, dlib red
  --dlib-model PATH   default /usr/share/dlib/shape_predictor_68_face_landmarks.dat
  --poses FILE        per-frame table: frame, tracked, focal_px, eye_px (outer eye corners), tz_mm, and
                      the translation z the sinks send (sink_fixed_z_mm: raw, from a neutral that
                      ignores the camera estimate; sink_z_mm: facetd's path, the One-Euro filter then
                      PoseConverter's offset, both following the camera estimate), yaw_deg, pitch_deg
Last stdout line: tracked=<p>% redetections=<n> agreement_dlib=<a>% jitter=<j>% ms_per_frame=<t>
  tracked: frames in state tracking whose landmarks are within 8 % NME of dlib's, over the frames
  where dlib finds the face; agreement_dlib: mean NME facet vs dlib (dlib's outer-eye distance);
  jitter: RMS frame-to-frame landmark motion after removing the best similarity (rigid head motion),
  over consecutive tracked frames, in % of the outer-eye distance; ms_per_frame: mean Tracker time.
Before them: "blinks left_events=N left_frames=F right_events=… right_frames=…": per eye, the runs of
tracked frames whose eyeBlink weight exceeds 0.5 (events) and those frames (no truth needed).
The line before the last: "still_head band=2% ... focal_step_mm ... z_range_mm ... z_p5_p95_mm ...": the
spread of translation z over the tracked frames whose outer-eye distance is within 2 % of its median
(the face's size unchanged), as the tracker reports it and as the sinks send it, and the step of each
at a focal re-estimate (still_head.h).
Stderr ends with one "weight NAME mean= p10= p50= p90=" line per ARKit output, over the tracked frames.
)";

// Per-weight distribution over the tracked frames, on stderr: mean and the 10/50/90 % quantiles.
void print_weight_summary(std::vector<std::vector<float>>& per_weight) {
  std::fprintf(stderr, "facet-eval video: ARKit weights over %zu tracked frames (mean p10 p50 p90):\n",
               per_weight.empty() ? size_t(0) : per_weight[0].size());
  for (size_t k = 0; k < per_weight.size(); ++k) {
    std::vector<float>& v = per_weight[k];
    if (v.empty()) continue;
    double mean = 0;
    for (float x : v) mean += x;
    mean /= double(v.size());
    std::sort(v.begin(), v.end());
    auto q = [&](double p) { return double(v[std::min(v.size() - 1, size_t(p * double(v.size() - 1) + 0.5))]); };
    std::fprintf(stderr, "weight %-20s mean=%.3f p10=%.3f p50=%.3f p90=%.3f\n", std::string(kArkitNames[k]).c_str(), mean,
                 q(0.1), q(0.5), q(0.9));
  }
}

// What facet-eval video measures over a clip, frame by frame.
class VideoStats {
 public:
  // One frame: the tracker's result `r` with its 68 points `pts` (x0 y0 ...), and dlib's points `ref`
  // on the same frame (empty when dlib found no face).
  void add(const TrackResult& r, const std::vector<float>& pts, const std::vector<float>& ref) {
    const bool tracking = r.state == TrackState::kTracking;
    const StageTimes& st = r.times_us;
    stage_us_[0] += st.detect, stage_us_[1] += st.sample, stage_us_[2] += st.regress;
    stage_us_[3] += st.post_process, stage_us_[4] += st.dem;
    dem_max_us_ = std::max(dem_max_us_, double(st.dem));
    if (tracking)
      for (int k = 0; k < kNumBlendshapes; ++k) per_weight_[size_t(k)].push_back(r.blendshapes[size_t(k)]);
    if (tracking && !prev_tracking_) {
      if (ever_tracked_) ++redetections_;
      ever_tracked_ = true;
    }
    if (!ref.empty()) {
      ++dlib_frames_;
      if (tracking) {
        const double e = train::nme_percent(ref, pts);
        agree_sum_ += e;
        ++agree_n_;
        tracked_agree_ += e <= 8.0;
      }
    }
    if (tracking && prev_tracking_ && !prev_pts_.empty()) {
      // Non-rigid frame-to-frame motion: remove the best similarity prev -> current.
      const Similarity s = fit_similarity(prev_pts_, pts);
      double sq = 0;
      for (size_t i = 0; i < 68; ++i) {
        float x, y;
        s.apply(prev_pts_[2 * i], prev_pts_[2 * i + 1], x, y);
        sq += (x - pts[2 * i]) * (x - pts[2 * i]) + (y - pts[2 * i + 1]) * (y - pts[2 * i + 1]);
      }
      const double iod = std::hypot(pts[72] - pts[90], pts[73] - pts[91]);
      jitter_sq_ += sq / 68.0 / std::max(iod * iod, 1e-6);
      ++jitter_n_;
    }
    // Blink events per eye: runs of tracked frames whose eyeBlink weight exceeds 0.5.
    static const int kBlink[2] = {arkit_index("eyeBlinkLeft"), arkit_index("eyeBlinkRight")};
    for (int e = 0; e < 2; ++e) {
      const bool closed = tracking && r.blendshapes[size_t(kBlink[e])] > 0.5f;
      blink_events_[e] += closed && !blink_closed_[e];
      blink_frames_[e] += closed;
      blink_closed_[e] = closed;
    }
    prev_tracking_ = tracking;
    prev_pts_ = tracking ? pts : std::vector<float>{};
    ++frames_;
  }

  // "blinks left_events=… left_frames=… right_events=… right_frames=…" (stdout, before the summary).
  void print_blinks() const {
    std::printf("blinks left_events=%ld left_frames=%ld right_events=%ld right_frames=%ld\n", blink_events_[0],
                blink_frames_[0], blink_events_[1], blink_frames_[1]);
  }

  long frames() const { return frames_; }
  long dlib_frames() const { return dlib_frames_; }

  // The stage times and the weight distributions (stderr; sorts the recorded weights).
  void print_details() {
    if (frames_ > 0) {
      const double n = double(frames_) * 1000.0;
      std::fprintf(stderr, "facet-eval video: mean ms per frame: detect %.3f sample %.3f regress %.3f post-process %.3f "
                   "dem %.3f (dem max %.1f)\n", stage_us_[0] / n, stage_us_[1] / n, stage_us_[2] / n, stage_us_[3] / n,
                   stage_us_[4] / n, dem_max_us_ / 1000.0);
    }
    print_weight_summary(per_weight_);
  }

  // The summary line (stdout).
  void print_summary(double track_ms) const {
    std::printf("tracked=%.1f%% redetections=%ld agreement_dlib=%.2f%% jitter=%.3f%% ms_per_frame=%.2f\n",
                dlib_frames_ ? 100.0 * double(tracked_agree_) / double(dlib_frames_) : 0.0, redetections_,
                agree_n_ ? agree_sum_ / double(agree_n_) : 0.0,
                jitter_n_ ? 100.0 * std::sqrt(jitter_sq_ / double(jitter_n_)) : 0.0, track_ms / double(frames_));
  }

 private:
  long frames_ = 0, dlib_frames_ = 0, tracked_agree_ = 0, redetections_ = 0, agree_n_ = 0, jitter_n_ = 0;
  double agree_sum_ = 0, jitter_sq_ = 0;
  double stage_us_[5] = {0, 0, 0, 0, 0}, dem_max_us_ = 0;
  bool ever_tracked_ = false, prev_tracking_ = false;
  long blink_events_[2] = {0, 0}, blink_frames_[2] = {0, 0};
  bool blink_closed_[2] = {false, false};
  std::vector<float> prev_pts_;
  std::vector<std::vector<float>> per_weight_ = std::vector<std::vector<float>>(kNumBlendshapes);
};

// dlib on the frame: its HOG detector, the largest face; empty when it finds none.
std::vector<float> dlib_points(DlibReference& dlib, const cv::Mat& bgr) {
  const auto boxes = dlib.detect(bgr);
  if (boxes.empty()) return {};
  cv::Rect2f best = boxes[0];
  for (const auto& b : boxes)
    if (b.area() > best.area()) best = b;
  return dlib.predict(bgr, best);
}

// The overlay frame: dlib's points red, the tracked ones green, the frame number, state and confidence.
cv::Mat overlay_frame(const cv::Mat& bgr, long frame, const TrackResult& r, const std::vector<float>& pts,
                      const std::vector<float>& ref) {
  cv::Mat o = bgr.clone();
  const bool tracking = r.state == TrackState::kTracking;
  for (size_t i = 0; i < 68 && ref.size() == 136; ++i)
    cv::circle(o, {int(std::lround(ref[2 * i])), int(std::lround(ref[2 * i + 1]))}, 1, {0, 0, 255}, -1);
  for (size_t i = 0; i < 68 && tracking; ++i)
    cv::circle(o, {int(std::lround(pts[2 * i])), int(std::lround(pts[2 * i + 1]))}, 1, {0, 255, 0}, -1);
  char text[96];
  std::snprintf(text, sizeof text, "%ld %s conf %.2f", frame, std::string(to_string(r.state)).c_str(), double(r.confidence));
  cv::putText(o, text, {5, 15}, cv::FONT_HERSHEY_SIMPLEX, 0.45, {255, 255, 255}, 1, cv::LINE_AA);
  return o;
}

}  // namespace

int run_video(const Args& args) {
  if (args.has("help")) {
    std::cout << kHelp;
    return 0;
  }
  if (args.positional.size() < 2) {
    std::cerr << "facet-eval video: FILE missing (see --help)\n";
    return 2;
  }
  auto error = [](const std::string& what) {
    std::cerr << "facet-eval video: " << what << "\n";
    return 1;
  };
  const std::string file = args.positional[1];
  cv::VideoCapture cap(file);
  if (!cap.isOpened()) return error("cannot open '" + file + "'");
  auto tracker = evaluation_tracker(args);
  if (!tracker) return error(tracker.error().to_string());
  DlibReference dlib;
  std::string err;
  if (!dlib.load(args.get("dlib-model", "/usr/share/dlib/shape_predictor_68_face_landmarks.dat"), err)) return error(err);
  const long max_frames = long(args.number("frames", 1e12));
  const std::string overlay_path = args.get("overlay");
  const double fps = cap.get(cv::CAP_PROP_FPS) > 0 ? cap.get(cv::CAP_PROP_FPS) : 25;
  cv::VideoWriter overlay;
  std::ofstream weights_out;
  if (args.has("weights")) {
    weights_out.open(args.get("weights"));
    if (!weights_out) return error("cannot write '" + args.get("weights") + "'");
    weights_out << "frame\tstate";
    for (std::string_view n : kArkitNames) weights_out << '\t' << n;
    weights_out << '\n';
  }
  const double total_frames = cap.get(cv::CAP_PROP_FRAME_COUNT);

  VideoStats stats;
  StillHead still;
  double track_ms = 0;
  std::vector<float> pts(136);
  cv::Mat bgr, grey;
  while (stats.frames() < max_frames && cap.read(bgr)) {
    const long frame = stats.frames();
    cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
    hal::Frame f;
    f.luma = {grey.data, grey.cols, grey.rows, int(grey.step)};
    f.sequence = uint64_t(frame);
    f.capture_ns = int64_t(double(frame) * 1e9 / fps);
    const auto t0 = std::chrono::steady_clock::now();
    auto r = (*tracker)->track(f);
    track_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (!r) return error("frame " + std::to_string(frame) + ": " + r.error().to_string());
    for (int i = 0; i < 68; ++i) pts[2 * size_t(i)] = r->landmarks[size_t(i)].x, pts[2 * size_t(i) + 1] = r->landmarks[size_t(i)].y;
    if (weights_out.is_open()) {
      weights_out << frame << '\t' << to_string(r->state);
      for (float w : r->blendshapes) weights_out << '\t' << w;
      weights_out << '\n';
    }
    const std::vector<float> ref = dlib_points(dlib, bgr);
    stats.add(*r, pts, ref);
    still.add(*r, ref);
    if (!overlay_path.empty()) {
      if (!overlay.isOpened()) {
        overlay.open(overlay_path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), fps, bgr.size());
        if (!overlay.isOpened()) return error("cannot write '" + overlay_path + "'");
      }
      overlay.write(overlay_frame(bgr, frame, *r, pts, ref));
    }
    if (stats.frames() % 100 == 0)
      std::fprintf(stderr, "\rfacet-eval video: %ld/%.0f frames", stats.frames(), total_frames);
  }
  std::fprintf(stderr, "\nfacet-eval video: %ld frames, dlib found the face in %ld, overlay %s\n", stats.frames(),
               stats.dlib_frames(), overlay_path.empty() ? "not written" : overlay_path.c_str());
  stats.print_details();
  if (stats.frames() == 0) return error("no frames in '" + file + "'");
  if (args.has("poses") && !still.write_table(args.get("poses"))) return error("cannot write '" + args.get("poses") + "'");
  stats.print_blinks();
  std::printf("%s\n", still.summary().c_str());
  stats.print_summary(track_ms);
  return 0;
}

}  // namespace facet::tracker::tools
