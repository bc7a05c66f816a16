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
#include "train/user_model.h"
#include "facet/tracker/face_detector.h"
#include "facet/tracker/fixed_regressor.h"
#include "facet/tracker/tracker_tuning.h"
#include "facet/tracker/user_tracker.h"
#include "facet/tracker/dde_shape.h"
#include <filesystem>
#include <numbers>
#include <opencv2/imgcodecs.hpp>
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
  --per-user-split N  the per-user mode on the clip (issue 34, docs/per-user.md): the unguided capture
                      (train::UnguidedCapture: frames chosen for pose, expression and sharpness) of
                      frames [0, N) through this Tracker, the user model and cascade trained on them
                      (as facetd --calibrate), then frames [N, end) tracked by this Tracker, the user
                      model (the user cascade, u and f held; "user": one start, "user_startsL": the
                      2013 runtime from --per-user-starts L starts, default 3), the device's switching
                      user tracker (create_user_tracker, its defaults), and the generic cascades with the
                      user's u and f held ("identity"), each from a reset, against dlib on the same frames:
                      one "per_user_video mode=..." line each (the figures below), the switching
                      tracker's frames on each model and its decisions; --overlay then draws the test
                      part: dlib red, generic green, user magenta
  --per-user-stills DIR  with --per-user-split: that overlay as DIR/NNNNN.png every 240th test frame
  --per-user-save FILE  with --per-user-split: also write the user cascade (.qmodel), e.g. for facet-cost
  --per-user-starts L  with --per-user-split: the 2013 runtime's starts for the user_startsL mode (default 3)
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
  // The figures of one tracker (--per-user-split), one line.
  void print_mode(const char* mode, double track_ms) const {
    std::printf("per_user_video mode=%s frames=%ld tracked=%.1f%% redetections=%ld agreement_dlib=%.2f%% jitter=%.3f%% "
                "blinks_left=%ld blinks_right=%ld blink_frames_left=%ld blink_frames_right=%ld ms_per_frame=%.2f\n",
                mode, frames_, dlib_frames_ ? 100.0 * double(tracked_agree_) / double(dlib_frames_) : 0.0, redetections_,
                agree_n_ ? agree_sum_ / double(agree_n_) : 0.0, jitter_n_ ? 100.0 * std::sqrt(jitter_sq_ / double(jitter_n_)) : 0.0,
                blink_events_[0], blink_events_[1], blink_frames_[0], blink_frames_[1], track_ms / double(std::max(1L, frames_)));
  }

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

// One test frame's points into (x0 y0 ...) floats.
std::vector<float> points(const TrackResult& r) {
  std::vector<float> p(136);
  for (int i = 0; i < 68; ++i) p[2 * size_t(i)] = r.landmarks[size_t(i)].x, p[2 * size_t(i) + 1] = r.landmarks[size_t(i)].y;
  return p;
}

hal::Frame luma_frame(const cv::Mat& grey, long frame, double fps) {
  hal::Frame f;
  f.luma = {grey.data, grey.cols, grey.rows, int(grey.step)};
  f.sequence = uint64_t(frame);
  f.capture_ns = int64_t(double(frame) * 1e9 / fps);
  return f;
}

// The test part's overlay at `scale` × the frame: dlib red, the generic tracker green, the user
// model magenta (a blue dot is lost on franck's backdrop), the frame number and both confidences.
cv::Mat compare_frame(const cv::Mat& bgr, long frame, const TrackResult& generic, const TrackResult& user,
                      const std::vector<float>& ref, int scale) {
  cv::Mat o;
  cv::resize(bgr, o, bgr.size() * scale, 0, 0, cv::INTER_LINEAR);
  auto dot = [&](float x, float y, const cv::Scalar& c) {
    cv::circle(o, {int(std::lround(x * float(scale))), int(std::lround(y * float(scale)))}, scale, c, -1);
  };
  for (size_t i = 0; i < 68 && ref.size() == 136; ++i) dot(ref[2 * i], ref[2 * i + 1], {0, 0, 255});
  for (const auto& [r, c] : {std::pair{&generic, cv::Scalar(0, 255, 0)}, std::pair{&user, cv::Scalar(255, 0, 255)}})
    for (size_t i = 0; i < 68 && r->state == TrackState::kTracking; ++i) dot(r->landmarks[i].x, r->landmarks[i].y, c);
  char text[96];
  std::snprintf(text, sizeof text, "%ld generic(green) %.2f user(magenta) %.2f dlib red", frame, double(generic.confidence),
                double(user.confidence));
  cv::putText(o, text, {5, 15 * scale}, cv::FONT_HERSHEY_SIMPLEX, 0.45 * scale, {255, 255, 255}, 1, cv::LINE_AA);
  return o;
}

// --per-user-split N (the help above).
int run_video_per_user(const Args& args, cv::VideoCapture& cap) {
  auto error = [](const std::string& what) {
    std::cerr << "facet-eval video --per-user-split: " << what << "\n";
    return 1;
  };
  const long split = long(args.integer("per-user-split", 0, 1, 1L << 40));
  const long max_frames = long(args.number("frames", 1e12));
  const std::string overlay_path = args.get("overlay"), stills = args.get("per-user-stills");
  const double fps = cap.get(cv::CAP_PROP_FPS) > 0 ? cap.get(cv::CAP_PROP_FPS) : 25;
  const EvaluationSetup base = evaluation_setup(args);
  if (!base.options.fixed_point) return error("the user cascade is fixed-point: --float is not supported");
  auto generic = evaluation_tracker(args);
  if (!generic) return error(generic.error().to_string());
  DlibReference dlib;
  std::string err;
  if (!dlib.load(args.get("dlib-model", "/usr/share/dlib/shape_predictor_68_face_landmarks.dat"), err)) return error(err);
  if (!stills.empty()) std::filesystem::create_directories(stills);

  // 1. The unguided capture of frames [0, split) through the generic Tracker.
  train::UnguidedCapture pick;
  cv::Mat bgr, grey;
  long frame = 0;
  for (; frame < split && cap.read(bgr); ++frame) {
    cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
    auto r = (*generic)->track(luma_frame(grey, frame, fps));
    if (!r) return error("frame " + std::to_string(frame) + ": " + r.error().to_string());
    pick.offer(frame, grey, *r);
  }
  if (frame < split) return error("the clip has " + std::to_string(frame) + " frames, not more than the split " + std::to_string(split));
  std::vector<train::UnguidedCapture::Selected> selected = pick.frames();
  std::fprintf(stderr, "facet-eval video: unguided capture of frames 0-%ld: %ld tracked, %ld blurred, %zu pose bins, %zu expressions; %zu frames chosen\n",
               split - 1, pick.tracked(), pick.blurred(), pick.pose_bins(), pick.expression_bins(), selected.size());
  double yaw[2] = {1e9, -1e9}, pitch[2] = {1e9, -1e9};
  for (const auto& s : selected)
    yaw[0] = std::min(yaw[0], s.yaw), yaw[1] = std::max(yaw[1], s.yaw), pitch[0] = std::min(pitch[0], s.pitch), pitch[1] = std::max(pitch[1], s.pitch);
  if (selected.size() < 10) return error("only " + std::to_string(selected.size()) + " frames chosen");

  // 2. The user model and cascade, as facetd --calibrate does (the still look, the fit, the set,
  // the cascade), trained on every chosen frame.
  const TrackerModelPaths paths = tracker_model_paths(base.options);
  auto detect = load_cascade(paths.detect, true, base.quantize);
  if (!detect) return error("--model: " + detect.error().message);
  auto model = FaceModel::load(paths.face_model);
  if (!model) return error("--face-model: " + model.error().message);
  auto detector = FaceDetector::create();
  if (!detector) return error(detector.error().to_string());
  std::vector<train::CapturedFrame> frames;
  for (const auto& s : selected) {
    frames.push_back(s.frame);
    frames.back().landmarks = train::capture_landmarks(*detect, s.frame.image, s.frame.landmarks, 9, 0.5);
  }
  const int w = frames[0].image.cols, h = frames[0].image.rows;
  const bool known = base.options.camera.known();
  const PinholeCamera start{known ? base.options.camera.focal_px(w, h) : 1.2 * std::max(w, h), w, h};
  train::UserFitOptions fo;
  fo.adapt_focal = !known;
  auto t0 = std::chrono::steady_clock::now();
  auto user = train::fit_user(*model, frames, start, fo);
  if (!user) return error("user fit: " + user.error().to_string());
  const double fit_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  train::Profiler profiler(*model);
  t0 = std::chrono::steady_clock::now();
  auto set = train::user_training_set(profiler, frames, *user);
  if (!set) return error("user training set: " + set.error().to_string());
  train::UserTrainReport rep;
  auto cascade = train::train_user_cascade(*set, *detector, train::UserTrainOptions{}, &rep);
  if (!cascade) return error("user cascade: " + cascade.error().to_string());
  const double train_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("per_user_capture split=%ld chosen=%zu tracked=%ld blurred=%ld pose_bins=%zu expressions=%zu yaw=%.1f..%.1f "
              "pitch=%.1f..%.1f fit_residual=%.2f%% focal_px=%.0f train_images=%zu fit_s=%.1f set_train_s=%.1f\n",
              split, selected.size(), pick.tracked(), pick.blurred(), pick.pose_bins(), pick.expression_bins(), yaw[0], yaw[1],
              pitch[0], pitch[1], user->mean_nme_3d, user->camera.focal_px, rep.images, fit_s, train_s);
  std::fflush(stdout);

  if (args.has("per-user-save"))
    if (auto ok = save_fixed_regressor(*cascade, args.get("per-user-save")); !ok) return error(ok.error().message);
  // 3. The test part: the trackers from a reset on the same frames.
  UserProfile profile;
  profile.identity.assign(user->identity.data(), user->identity.data() + user->identity.size());
  profile.focal_px = user->camera.focal_px, profile.width = w, profile.height = h;
  profile.tracking_cascade = serialize(*cascade);
  profile.start_shapes = set->landmarks;  // as facetd --calibrate stores them
  EvaluationSetup us = base;
  if (!known) us.options.camera = CameraIntrinsics{2 * std::atan(0.5 * w / user->camera.focal_px) * 180 / std::numbers::pi, 0};
  us.tuning.identity = user->identity;
  std::optional<Cascade> generic_track;  // the shipped tracking cascade, for the identity mode
  if (!paths.tracking.empty()) {
    auto t = load_cascade(paths.tracking, true, base.quantize);
    if (!t) return error("--track-model: " + t.error().message);
    generic_track.emplace(std::move(*t));
  }
  auto identity_track = create_tracker(*detect, std::move(generic_track), *model, us.options, us.tuning);
  if (!identity_track) return error(identity_track.error().to_string());
  EvaluationSetup ls = us;  // the 2013 runtime (--per-user-starts L)
  ls.tuning.shape_starts = int(args.integer("per-user-starts", 3, 1, 1000));
  ls.tuning.start_shapes = profile.start_shapes;
  auto starts_track = create_tracker(*detect, Cascade(FixedRegressor(*cascade)), *model, ls.options, ls.tuning);
  if (!starts_track) return error(starts_track.error().to_string());
  auto user_track = create_tracker(std::move(*detect), Cascade(FixedRegressor(std::move(*cascade))), std::move(*model), us.options, us.tuning);
  if (!user_track) return error(user_track.error().to_string());
  auto switching = create_user_tracker(base.options, profile);
  if (!switching) return error(switching.error().to_string());
  (*generic)->reset();
  constexpr int kModes = 5;
  Tracker* trackers[kModes] = {generic->get(), user_track->get(), switching->get(), identity_track->get(), starts_track->get()};
  const std::string starts_name = "user_starts" + std::to_string(ls.tuning.shape_starts);
  const char* names[kModes] = {"generic", "user", "switching", "identity", starts_name.c_str()};
  VideoStats stats[kModes];
  double ms[kModes] = {0, 0, 0, 0, 0};
  long on_model[3] = {0, 0, 0};  // the switching tracker's frames by ActiveModel
  double nme_user_generic = 0;   // mean NME user vs generic where both track
  long both = 0;
  cv::VideoWriter overlay;
  for (; frame < max_frames && cap.read(bgr); ++frame) {
    cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
    const hal::Frame f = luma_frame(grey, frame, fps);
    TrackResult res[kModes];
    for (int k = 0; k < kModes; ++k) {
      const auto t = std::chrono::steady_clock::now();
      auto r = trackers[k]->track(f);
      ms[k] += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t).count();
      if (!r) return error(std::string(names[k]) + " frame " + std::to_string(frame) + ": " + r.error().to_string());
      res[k] = *r;
    }
    ++on_model[int((*switching)->active())];
    const std::vector<float> ref = dlib_points(dlib, bgr);
    for (int k = 0; k < kModes; ++k) stats[k].add(res[k], points(res[k]), ref);
    if (res[0].state == TrackState::kTracking && res[1].state == TrackState::kTracking)
      nme_user_generic += train::nme_percent(points(res[0]), points(res[1])), ++both;
    const long test_frame = frame - split;
    if (overlay_path.empty() && (stills.empty() || test_frame % 240 != 0)) continue;
    if (!overlay_path.empty()) {
      const cv::Mat o = compare_frame(bgr, frame, res[0], res[1], ref, 1);
      if (!overlay.isOpened() && !overlay.open(overlay_path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), fps, o.size()))
        return error("cannot write '" + overlay_path + "'");
      overlay.write(o);
    }
    if (!stills.empty() && test_frame % 240 == 0) {
      char name[32];
      std::snprintf(name, sizeof name, "/%05ld.png", frame);
      if (!cv::imwrite(stills + name, compare_frame(bgr, frame, res[0], res[1], ref, 3)))
        return error("cannot write '" + stills + name + "'");
    }
    if (test_frame % 200 == 0) std::fprintf(stderr, "\rfacet-eval video: test frame %ld", test_frame);
  }
  std::fprintf(stderr, "\n");
  for (int k = 0; k < kModes; ++k) stats[k].print_mode(names[k], ms[k]);
  const auto& sw = **switching;
  std::printf("per_user_switching frames=%ld on_user=%ld on_generic=%ld on_probation=%ld decisions=%llu user_decisions=%llu "
              "last_ratio=%.3f nme_user_vs_generic=%.2f%%\n",
              stats[2].frames(), on_model[int(ActiveModel::kUser)], on_model[int(ActiveModel::kGeneric)],
              on_model[int(ActiveModel::kProbation)], (unsigned long long)sw.decisions(), (unsigned long long)sw.user_decisions(),
              sw.last_ratio(), both ? nme_user_generic / double(both) : 0.0);
  return 0;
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
  if (args.has("per-user-split")) return run_video_per_user(args, cap);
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
  for (const auto& [frames, band] : {std::pair{30, 0.01}, std::pair{60, 0.01}, std::pair{150, 0.02}})
    std::printf("%s\n", still.windows_summary(frames, band).c_str());
  stats.print_summary(track_ms);
  return 0;
}

}  // namespace facet::tracker::tools
