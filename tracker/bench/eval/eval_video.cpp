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
Last stdout line: tracked=<p>% redetections=<n> agreement_dlib=<a>% jitter=<j>% ms_per_frame=<t>
  tracked: frames in state tracking whose landmarks are within 8 % NME of dlib's, over the frames
  where dlib finds the face; agreement_dlib: mean NME facet vs dlib (dlib's outer-eye distance);
  jitter: RMS frame-to-frame landmark motion after removing the best similarity (rigid head motion),
  over consecutive tracked frames, in % of the outer-eye distance; ms_per_frame: mean Tracker time.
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
  const std::string file = args.positional[1];
  cv::VideoCapture cap(file);
  if (!cap.isOpened()) {
    std::cerr << "facet-eval video: cannot open '" << file << "'\n";
    return 1;
  }
  auto tracker = evaluation_tracker(args);
  if (!tracker) {
    std::cerr << "facet-eval video: " << tracker.error().to_string() << "\n";
    return 1;
  }
  DlibReference dlib;
  std::string err;
  if (!dlib.load(args.get("dlib-model", "/usr/share/dlib/shape_predictor_68_face_landmarks.dat"), err)) {
    std::cerr << "facet-eval video: " << err << "\n";
    return 1;
  }
  const long max_frames = long(args.number("frames", 1e12));
  const std::string overlay_path = args.get("overlay");
  const double fps = cap.get(cv::CAP_PROP_FPS) > 0 ? cap.get(cv::CAP_PROP_FPS) : 25;
  cv::VideoWriter overlay;
  std::ofstream weights_out;
  if (args.has("weights")) {
    weights_out.open(args.get("weights"));
    if (!weights_out) {
      std::cerr << "facet-eval video: cannot write '" << args.get("weights") << "'\n";
      return 1;
    }
    weights_out << "frame\tstate";
    for (std::string_view n : kArkitNames) weights_out << '\t' << n;
    weights_out << '\n';
  }
  std::vector<std::vector<float>> per_weight(kNumBlendshapes);
  const double total_frames = cap.get(cv::CAP_PROP_FRAME_COUNT);

  long frames = 0, dlib_frames = 0, tracked_agree = 0, redetections = 0, agree_n = 0, jitter_n = 0;
  double agree_sum = 0, jitter_sq = 0, track_ms = 0;
  double stage_us[5] = {0, 0, 0, 0, 0}, dem_max_us = 0;
  bool ever_tracked = false, prev_tracking = false;
  std::vector<float> prev_pts, pts(136);
  cv::Mat bgr, grey;
  while (frames < max_frames && cap.read(bgr)) {
    cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
    hal::Frame f;
    f.luma = {grey.data, grey.cols, grey.rows, int(grey.step)};
    f.sequence = uint64_t(frames);
    f.capture_ns = int64_t(double(frames) * 1e9 / fps);
    const auto t0 = std::chrono::steady_clock::now();
    auto r = (*tracker)->track(f);
    track_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (!r) {
      std::cerr << "facet-eval video: frame " << frames << ": " << r.error().to_string() << "\n";
      return 1;
    }
    const bool tracking = r->state == TrackState::kTracking;
    const StageTimes& st = r->times_us;
    stage_us[0] += st.detect, stage_us[1] += st.sample, stage_us[2] += st.regress;
    stage_us[3] += st.post_process, stage_us[4] += st.dem;
    dem_max_us = std::max(dem_max_us, double(st.dem));
    for (int i = 0; i < 68; ++i) pts[2 * size_t(i)] = r->landmarks[size_t(i)].x, pts[2 * size_t(i) + 1] = r->landmarks[size_t(i)].y;
    if (tracking)
      for (int k = 0; k < kNumBlendshapes; ++k) per_weight[size_t(k)].push_back(r->blendshapes[size_t(k)]);
    if (weights_out.is_open()) {
      weights_out << frames << '\t' << to_string(r->state);
      for (float w : r->blendshapes) weights_out << '\t' << w;
      weights_out << '\n';
    }
    if (tracking && !prev_tracking) {
      if (ever_tracked) ++redetections;
      ever_tracked = true;
    }
    // dlib on the same frame: its HOG detector, the largest face.
    std::vector<float> ref;
    const auto boxes = dlib.detect(bgr);
    if (!boxes.empty()) {
      cv::Rect2f best = boxes[0];
      for (const auto& b : boxes)
        if (b.area() > best.area()) best = b;
      ref = dlib.predict(bgr, best);
      ++dlib_frames;
      if (tracking) {
        const double e = train::nme_percent(ref, pts);
        agree_sum += e;
        ++agree_n;
        tracked_agree += e <= 8.0;
      }
    }
    if (tracking && prev_tracking && !prev_pts.empty()) {
      // Non-rigid frame-to-frame motion: remove the best similarity prev -> current.
      const Similarity s = fit_similarity(prev_pts, pts);
      double sq = 0;
      for (size_t i = 0; i < 68; ++i) {
        float x, y;
        s.apply(prev_pts[2 * i], prev_pts[2 * i + 1], x, y);
        sq += (x - pts[2 * i]) * (x - pts[2 * i]) + (y - pts[2 * i + 1]) * (y - pts[2 * i + 1]);
      }
      const double iod = std::hypot(pts[72] - pts[90], pts[73] - pts[91]);
      jitter_sq += sq / 68.0 / std::max(iod * iod, 1e-6);
      ++jitter_n;
    }
    prev_tracking = tracking;
    prev_pts = tracking ? pts : std::vector<float>{};
    if (!overlay_path.empty()) {
      if (!overlay.isOpened()) {
        overlay.open(overlay_path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), fps, bgr.size());
        if (!overlay.isOpened()) {
          std::cerr << "facet-eval video: cannot write '" << overlay_path << "'\n";
          return 1;
        }
      }
      cv::Mat o = bgr.clone();
      for (size_t i = 0; i < 68 && ref.size() == 136; ++i)
        cv::circle(o, {int(std::lround(ref[2 * i])), int(std::lround(ref[2 * i + 1]))}, 1, {0, 0, 255}, -1);
      for (size_t i = 0; i < 68 && tracking; ++i)
        cv::circle(o, {int(std::lround(pts[2 * i])), int(std::lround(pts[2 * i + 1]))}, 1, {0, 255, 0}, -1);
      char text[96];
      std::snprintf(text, sizeof text, "%ld %s conf %.2f", frames, std::string(to_string(r->state)).c_str(),
                    double(r->confidence));
      cv::putText(o, text, {5, 15}, cv::FONT_HERSHEY_SIMPLEX, 0.45, {255, 255, 255}, 1, cv::LINE_AA);
      overlay.write(o);
    }
    ++frames;
    if (frames % 100 == 0)
      std::fprintf(stderr, "\rfacet-eval video: %ld/%.0f frames", frames, total_frames);
  }
  std::fprintf(stderr, "\nfacet-eval video: %ld frames, dlib found the face in %ld, overlay %s\n", frames, dlib_frames,
               overlay_path.empty() ? "not written" : overlay_path.c_str());
  if (frames > 0) {
    const double n = double(frames) * 1000.0;
    std::fprintf(stderr, "facet-eval video: mean ms per frame: detect %.3f sample %.3f regress %.3f post-process %.3f "
                 "dem %.3f (dem max %.1f)\n", stage_us[0] / n, stage_us[1] / n, stage_us[2] / n, stage_us[3] / n,
                 stage_us[4] / n, dem_max_us / 1000.0);
  }
  print_weight_summary(per_weight);
  if (frames == 0) {
    std::cerr << "facet-eval video: no frames in '" << file << "'\n";
    return 1;
  }
  std::printf("tracked=%.1f%% redetections=%ld agreement_dlib=%.2f%% jitter=%.3f%% ms_per_frame=%.2f\n",
              dlib_frames ? 100.0 * double(tracked_agree) / double(dlib_frames) : 0.0, redetections,
              agree_n ? agree_sum / double(agree_n) : 0.0, jitter_n ? 100.0 * std::sqrt(jitter_sq / double(jitter_n)) : 0.0,
              track_ms / double(frames));
  return 0;
}

}  // namespace facet::tracker::tools
