// facet-eval synthetic: the Tracker on re-posed, re-expressed renders with exact truth (eval_synthetic.h).
#include "eval/eval_synthetic.h"

#include "eval/eval_robustness.h"
#include "eval/eval_user.h"
#include "eval/evaluation_tracker.h"
#include "eval/rest_jitter.h"
#include "eval/synthetic_gaze.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <numbers>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <optional>

#include "facet/hal/data.h"
#include "facet/tracker/fitter.h"
#include "facet/tracker/regressor.h"
#include "facet/tracker/tracker.h"
#include "train/face_set.h"

namespace facet::tracker::tools {
namespace {

constexpr const char* kHelp = R"(usage: facet-eval synthetic [options]
Tracks synthetic sequences with known head pose and expression and compares the Tracker's output with
the truth. Each sequence is one real face of a face folder (its 68-point annotation fitted with the
face model) re-rendered per frame at a scripted absolute pose and ICT expression by the profiler's mesh
warp: the pixels of the photo travel with the re-posed, re-expressed mesh; the mouth interior is shaded.
Script per face (S frames each): yaw sweep 0 -> +Y -> -Y -> 0, pitch sweep (P), roll sweep (R), ramps
0 -> 1 -> 0 of jawOpen, eyeBlink_L+R, mouthSmile_L+R, browInnerUp_L+R, mouthPucker, eyeBlink_L alone,
and a yaw sweep with the jaw half open. Each face is tracked from the searching state.
  --data DIR          face folder (landmarks.tsv + images/; default $FACET_DATA/faces-300w/dev)
  --faces N           number of faces (default 8): the fits closest to neutral and frontal
                      (|yaw|, |pitch|, |roll| < 12 deg, jawOpen < 0.15; smallest sum of ICT weights)
  --face NAME         this face only (any pose)
  --render face|model face: the photo re-posed (default); model: the bare model mesh, procedural texture
  --segment S         frames per exercise (default 24)
  --script default|robustness|calibration  robustness: occluders (hands, an object), a shadow, brightness steps and
                      fast head motion on a still face instead of the exercises (eval_robustness.h);
                      prints per-event lines (NME before / during on the visible points / after, frames
                      until recovery, confidence) and the confidence AUC; calibration: the per-user
                      capture's 17 prompts (eval_user.h calibration_script; segments "capture:NAME"
                      and "move"), for what the generic tracker reads at each prompt (--per-frame)
  --focal F           the camera of the fits and renders, px (default 1000, as facet-model fit)
  --known-focal       tell the Tracker that camera (TrackerOptions::camera): f is not estimated
  --still N           append N frames of rest (frontal, neutral: segment "still") to the script and
                      print a "rest_jitter" line: RMS of landmarks (% eye distance), rotation (deg),
                      translation (mm) around the mean and frame to frame, before and after facetd's
                      One-Euro filter, after 8 settling frames (rest_jitter.h; default 0 = none)
  --yaw Y --pitch P --roll R   sweep amplitudes in degrees (default 30, 15, 10)
  --gaze              the gaze script instead (synthetic_gaze.h): painted eyes looking up to +-25 deg
                      across and +-15 deg up/down, the head still, then turning +-20 deg; blinks of
                      both eyes, the left, the right; adds "gaze" lines (per segment: median and 90th
                      percentile angular error of each eye, yaw/pitch gain) and "gaze_summary"
  --per-user          the per-user mode (issue 34, docs/per-user.md): per face, calibrate on the capture
                      prompts (neutral head poses, mouth stretch, smile, brow raise, a left wink; the
                      generic Tracker's landmarks, no truth), fit the user's identity and f, train the
                      user's tracking cascade on the captured frames and their re-posed views, then
                      track this script three ways: generic, generic cascades with the user's u and f
                      (identity), the user cascade with them (user). Prints per_user_face lines,
                      per_user_mode lines (NME, rotation error, expr_mae, each exercise's gain) and a
                      per_user line (user / generic ratios, seconds per face of fit, set and training)
  --user-lambda L     identity prior per captured frame (default 5)
  --user-views N      re-posed views per captured frame (default 6)
  --user-keep-d S     share of the fit's D kept in the training landmarks, 0-1 (default 0.5)
  --user-no-eye-views the views take another captured frame's expression (p 0.5) and never close the
                      eyes (default: facet-profile's expression views, eyes closed in 60 %)
  --user-prompt-prior W  the prompted expression as a prior in the user fit: an expression prompt's
                      frame toward the weights asked for, W per weight (default 3000; 0: none)
  --user-neutral-prior W  a pose prompt's frame toward the neutral face, W per weight but the eyes'
                      (default 100; 0: none)
  --user-model-expressions P  share of the views with one of the face model's own expressions (one
                      ICT expression, both sides with p 0.7, at U(0.3, 1)) (default 0.5)
  --user-keep-d-expression S  --user-keep-d for the expression prompts' frames, -1 = the same
                      (default 0.25)
  --user-capture-inits N  the still look at each captured frame: the detection cascade's starts, each
                      mirrored (default 9; 0 = the tracked points alone)
  --user-capture-weight W  the tracked points' share in a captured frame's points (default 0.5)
  --user-rounds N     rounds of fit and training; from the second on, the captured points are averaged
                      with the last user cascade's look at them (default 1)
  --user-ferns K --user-stages T --user-oversample N --user-threads N   the user cascade's training
                      (default 100, 10, 20 pairs per image, 2 threads)
  --user-write-calibration DIR  write each face's calibration renders (the prompts followed) as
                      DIR/<face>/NNNN.png, a replay camera source for facetd --calibrate; then stop
  --user-switch       the fallback (user_tracker.h): the first face's user model on a sequence that
                      switches faces (the first face's script, the second's, the first's again), tracked by
                      create_user_tracker and by the generic Tracker: per segment the frames on the user
                      model, NME and expr_mae (needs --faces 2 or more)
  --user-brow-views P  share of the views with a brow movement alone (UserSetOptions::p_brow_expression)
  --user-label-oracle none|bias|systematic|truth  a diagnostic: the captured points replaced before the
                      fit by the truth plus their error's bias (the face's mean, truth-normalised), plus
                      bias and condition (the prompt's mean: the noise removed), or the truth itself;
                      every run prints per_user_label_error lines (eval/label_error.h: the tracked and
                      looked points' and the labels' error split into bias, condition and noise)
  --user-label-source tracker|dlib|mean  the user fit's input points: the looked points (tracker, the
                      shipped pipeline), dlib's 68-point predictor on each captured frame (its HOG box
                      overlapping the tracked points' box best, else a box from the tracked points), or
                      their mean; given at all, also prints the split of dlib's points, the mean and the
                      labels averaged with dlib's (points=dlib, mean, labels_dlib_mean); --dlib-model FILE
  --user-labels-only  per face stop after the training labels and their split (no cascade, no test)
  --user-starts L[,L..]  also the 2013 runtime (tracker_tuning.h shape_starts): the user cascade from the L
                      training shapes nearest the previous frame's, their median ("user_startsL" lines);
                      with --still N each mode's rest jitter ("per_user_rest" lines)
)" FACET_EVALUATION_TRACKER_HELP R"(  --frames-dir DIR    write every frame with overlays as PNG (truth red, tracked green)
  --raw               with --frames-dir, also each frame as rendered (NAME_NNN_raw.png)
  --video FILE        the same frames as a video (.mp4: mp4v, else MJPG)
  --per-frame FILE    per-frame table: truth and tracked pose, NME, confidence and its measures (TrackResult), focal and
                      translation z (truth, tracked), truth/tracked ARKit weights
  --landmarks FILE    per-frame table: the truth and the tracked 68 points (tx0 ty0 .. x0 y0 ..; tracked
                      empty when not tracking), for scripts that look at where the points went
Stdout: one "face" line per sequence, "axis" lines (per Euler angle: mean abs error, bias = mean
tracked - truth, max, and gain/corr of tracked vs truth within that angle's sweep), "shape" lines (per
ARKit output ramped: truth peak, mean tracked value at the peak frames, gain, offset, corr, mean abs error in the
ramp, the other observed output that moved most, and lm_slope_truth / lm_slope_tracked: the change of the
exercise's landmark distance per unit truth weight, % of the outer-eye distance, in the truth landmarks
and in the tracked ones: did the regressor see it?), "neutral_truth_outputs" (the 5 largest mean outputs
during the pose sweeps, where the truth is neutral, and mean_observed: the mean over the observed
outputs), "rest_truth_outputs" (the same over the rests between the later exercises: truth weights all
below 0.02), "still_pose_depth" (translation z while the head is still and the face moves: per run of
frames with one scripted pose, its range and sigma, raw and One-Euro filtered, mm; rest_jitter.h),
then the summary line, last:
rot_err_deg=<mean> rot_err_median_deg=<m> rot_err_max_deg=<x> rot_rel_err_deg=<> yaw_err_deg=<>
pitch_err_deg=<> roll_err_deg=<> pitch_bias_deg=<> expr_mae=<> expr_mae_pose=<> nme=<%> tracked=<%> frames=<n>
over tracked frames; rotation error = angle of R_tracked R_truth^T; rot_rel_err_deg: the same for the
rotation since each face's first tracked frame (the per-face constant offset removed); expr_mae = mean |tracked - truth|
ARKit weight over the observed outputs (not eyeLook*, jawForward, tongueOut); expr_mae_pose the same
over the pose sweeps only (truth all 0); nme = landmark error vs the rendered truth, % of its outer-eye
distance. The renders use the fit's camera (--focal); the Tracker estimates its own f (DEM) unless
--known-focal (or --hfov) gives it.
)";

constexpr double kPi = std::numbers::pi;

double wrap_deg(double a) {
  while (a > 180) a -= 360;
  while (a < -180) a += 360;
  return a;
}

double median_of(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

// Which ARKit outputs a segment ramps (their truth varies within it).
std::vector<int> ramped_outputs(const std::vector<SequenceStep>& steps, const std::string& segment) {
  std::vector<int> out;
  std::array<double, kNumBlendshapes> lo, hi;
  lo.fill(1e9), hi.fill(-1e9);
  for (const SequenceStep& s : steps) {
    if (s.segment != segment) continue;
    const auto a = ict_to_arkit(std::span<const double, kNumIctExpressions>(s.expression.data(), kNumIctExpressions));
    for (int k = 0; k < kNumBlendshapes; ++k) lo[size_t(k)] = std::min(lo[size_t(k)], double(a[size_t(k)])),
                                           hi[size_t(k)] = std::max(hi[size_t(k)], double(a[size_t(k)]));
  }
  for (int k = 0; k < kNumBlendshapes; ++k)
    if (hi[size_t(k)] - lo[size_t(k)] > 0.05) out.push_back(k);
  return out;
}

bool is_pose_segment(const std::string& s) { return s == "yaw" || s == "pitch" || s == "roll"; }

void draw_points(cv::Mat& img, const Landmarks2d& p, const cv::Scalar& colour) {
  for (int k = 0; k < kNumLandmarks; ++k)
    cv::circle(img, {int(std::lround(p(0, k))), int(std::lround(p(1, k)))}, 1, colour, -1, cv::LINE_AA);
}

}  // namespace

std::vector<SequenceStep> default_sequence(const SequenceOptions& o) {
  const int n = std::max(2, o.segment_frames);
  std::vector<SequenceStep> steps;
  auto add = [&](const std::string& name, auto&& set) {
    for (int i = 0; i < n; ++i) {
      const double t = double(i) / double(n);  // [0, 1): the segment ends where the next starts (rest)
      SequenceStep s;
      s.segment = name;
      set(s, std::sin(2 * kPi * t), 0.5 * (1 - std::cos(2 * kPi * t)));
      steps.push_back(s);
    }
  };
  auto ramp = [&](const std::string& name, std::initializer_list<const char*> shapes, double peak) {
    add(name, [&](SequenceStep& s, double, double bump) {
      for (const char* sh : shapes) s.expression[ict_index(sh)] = peak * bump;
    });
  };
  add("yaw", [&](SequenceStep& s, double sweep, double) { s.yaw = o.yaw_deg * sweep; });
  add("pitch", [&](SequenceStep& s, double sweep, double) { s.pitch = o.pitch_deg * sweep; });
  add("roll", [&](SequenceStep& s, double sweep, double) { s.roll = o.roll_deg * sweep; });
  ramp("jawOpen", {"jawOpen"}, 1.0);
  ramp("eyeBlink", {"eyeBlink_L", "eyeBlink_R"}, 1.0);
  ramp("mouthSmile", {"mouthSmile_L", "mouthSmile_R"}, 1.0);
  ramp("browInnerUp", {"browInnerUp_L", "browInnerUp_R"}, 1.0);
  ramp("mouthPucker", {"mouthPucker"}, 1.0);
  ramp("eyeBlink_L", {"eyeBlink_L"}, 1.0);
  add("yaw_jawOpen", [&](SequenceStep& s, double sweep, double bump) {
    s.yaw = o.yaw_deg * sweep;
    s.expression[ict_index("jawOpen")] = 0.5 * bump;
  });
  return steps;
}

SequenceRenderer::SequenceRenderer(const train::Profiler& profiler, cv::Mat image, FitRecord fit, RenderMode mode)
    : profiler_(&profiler), eyeball_(profiler.model()), image_(std::move(image)), fit_(std::move(fit)), mode_(mode) {}

Result<SyntheticFrame> SequenceRenderer::render(const SequenceStep& step) const {
  SyntheticFrame f;
  if (mode_ == RenderMode::kRealFace) {
    const Eigen::Vector3d eu = euler_deg_from_rotation(fit_.shape.rotation);
    train::ViewChange c;
    c.offset = {step.yaw - eu.x(), step.pitch - eu.y(), step.roll - eu.z()};
    c.expression = step.expression;
    auto v = profiler_->render_changes(image_, fit_, std::span<const train::ViewChange>(&c, 1));
    if (!v) return unexpected<Error>(v.error());
    f.image = std::move(v->front().image);
    f.landmarks = v->front().landmarks;
    f.truth = v->front().fit.shape;
    if (step.eyes)
      paint_eyes(f.image, profiler_->model(), eyeball_, fit_, f.truth, f.landmarks, step.gaze_yaw, step.gaze_pitch);
    return f;
  }
  const FaceModel& m = profiler_->model();
  FitRecord r = fit_;
  r.shape.rotation = rotation_from_euler_deg(step.yaw, step.pitch, step.roll);
  r.shape.translation_mm =
      fit_.shape.translation_mm + (fit_.shape.rotation - r.shape.rotation) * profiler_->head_centre();
  r.shape.expression = step.expression;
  r.shape.displacement.setZero();
  r.contour = contour_from_pose(m, r.identity, r.camera, r.shape);
  f.image = profiler_->render_synthetic(r);
  f.landmarks = project_landmarks(m, r.identity, r.camera, r.shape);
  f.truth = r.shape;
  return f;
}

bool arkit_observed(int k) {
  if (k < 0 || k >= kNumBlendshapes || kArkitFromIct[size_t(k)].a < 0) return false;
  const std::string_view n = kArkitNames[size_t(k)];
  return n.rfind("eyeLook", 0) != 0 && n != "jawForward";
}

FrameEval evaluate_frame(const SyntheticFrame& truth, const TrackResult& r) {
  FrameEval e;
  e.tracked = r.state == TrackState::kTracking;
  e.confidence = e.tracked ? r.confidence : 0.0f;
  e.fit_residual = r.fit_residual;
  e.mirror_spread = r.mirror_spread;
  e.verify_distance = r.verify_distance;
  e.restarted = r.restarted;
  e.focal_px = r.focal_px;
  e.truth_z_mm = truth.truth.translation_mm.z();
  e.tracked_z_mm = r.translation_mm[2];
  e.truth_euler = euler_deg_from_rotation(truth.truth.rotation);
  e.truth_arkit = ict_to_arkit(
      std::span<const double, kNumIctExpressions>(truth.truth.expression.data(), kNumIctExpressions));
  e.truth_landmarks = truth.landmarks;
  e.truth_rotation = truth.truth.rotation;
  if (!e.tracked) return e;
  const Eigen::Matrix3d rt =
      Eigen::Quaterniond(r.rotation[0], r.rotation[1], r.rotation[2], r.rotation[3]).normalized().toRotationMatrix();
  e.tracked_rotation = rt;
  e.tracked_euler = euler_deg_from_rotation(rt);
  e.rot_err_deg = Eigen::AngleAxisd(rt * truth.truth.rotation.transpose()).angle() * 180 / kPi;
  e.tracked_arkit = r.blendshapes;
  Landmarks2d p;
  for (int k = 0; k < kNumLandmarks; ++k) p.col(k) = Eigen::Vector2d(r.landmarks[size_t(k)].x, r.landmarks[size_t(k)].y);
  e.nme = nme_percent(truth.landmarks, p);
  e.tracked_landmarks = p;
  return e;
}

double relative_rotation_error_deg(const std::vector<FrameEval>& sequence) {
  const FrameEval* first = nullptr;
  double sum = 0;
  int n = 0;
  for (const FrameEval& f : sequence) {
    if (!f.tracked) continue;
    if (!first) {
      first = &f;
      continue;
    }
    const Eigen::Matrix3d dt = f.tracked_rotation * first->tracked_rotation.transpose();
    const Eigen::Matrix3d dg = f.truth_rotation * first->truth_rotation.transpose();
    sum += Eigen::AngleAxisd(dt * dg.transpose()).angle() * 180 / kPi;
    ++n;
  }
  return n ? sum / n : 0;
}

double segment_measure(const std::string& segment, const Landmarks2d& p) {
  auto d = [&](int a, int b) { return (p.col(a) - p.col(b)).norm(); };
  const double eye = std::max(d(36, 45), 1e-9);
  const double right_eye = 0.5 * (d(37, 41) + d(38, 40)), left_eye = 0.5 * (d(43, 47) + d(44, 46));
  double v = std::nan("");
  if (segment == "jawOpen" || segment == "yaw_jawOpen") v = d(62, 66);
  else if (segment == "eyeBlink") v = 0.5 * (right_eye + left_eye);
  else if (segment == "eyeBlink_L") v = left_eye;
  else if (segment == "mouthSmile" || segment == "mouthPucker") v = d(48, 54);
  else if (segment == "browInnerUp") v = 0.5 * (d(21, 39) + d(22, 42));
  return 100 * v / eye;
}

SyntheticSummary summarise(const std::vector<FrameEval>& frames) {
  SyntheticSummary s;
  s.frames = int(frames.size());
  std::vector<double> rot, nme;
  double expr = 0;
  int expr_n = 0;
  for (const FrameEval& f : frames) {
    if (!f.tracked) continue;
    ++s.tracked;
    rot.push_back(f.rot_err_deg);
    nme.push_back(f.nme);
    for (int a = 0; a < 3; ++a) {
      const double d = wrap_deg(f.tracked_euler[a] - f.truth_euler[a]);
      s.axis_mae[a] += std::fabs(d);
      s.axis_bias[a] += d;
      s.axis_max[a] = std::max(s.axis_max[a], std::fabs(d));
    }
    for (int k = 0; k < kNumBlendshapes; ++k)
      if (arkit_observed(k)) expr += std::fabs(double(f.tracked_arkit[size_t(k)]) - double(f.truth_arkit[size_t(k)])), ++expr_n;
  }
  if (s.tracked == 0) return s;
  for (double v : rot) s.rot_mean += v, s.rot_max = std::max(s.rot_max, v);
  s.rot_mean /= double(rot.size());
  s.rot_median = median_of(rot);
  s.axis_mae /= double(s.tracked);
  s.axis_bias /= double(s.tracked);
  s.expr_mae = expr / std::max(1, expr_n);
  for (double v : nme) s.nme_mean += v;
  s.nme_mean /= double(nme.size());
  s.nme_median = median_of(nme);
  return s;
}

double auc(const std::vector<double>& good_scores, const std::vector<double>& bad_scores) {
  if (good_scores.empty() || bad_scores.empty()) return std::nan("");
  // Rank statistic (Mann–Whitney U) over the pooled, sorted scores; ties share their mean rank.
  std::vector<std::pair<double, bool>> all;  // score, is good
  for (double v : good_scores) all.push_back({v, true});
  for (double v : bad_scores) all.push_back({v, false});
  std::sort(all.begin(), all.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  double good_rank_sum = 0;
  for (size_t i = 0; i < all.size();) {
    size_t j = i;
    while (j < all.size() && all[j].first == all[i].first) ++j;
    const double rank = 0.5 * double(i + 1 + j);  // mean of ranks i+1 .. j
    for (size_t k = i; k < j; ++k)
      if (all[k].second) good_rank_sum += rank;
    i = j;
  }
  const double ng = double(good_scores.size()), nb = double(bad_scores.size());
  return (good_rank_sum - ng * (ng + 1) / 2) / (ng * nb);
}

void print_confidence_auc(const std::vector<FrameEval>& all) {
  std::vector<double> good[3], bad[3];
  for (const FrameEval& f : all) {
    if (!f.tracked || (f.nme >= 4 && f.nme <= 8)) continue;
    auto& to = f.nme < 4 ? good : bad;
    to[0].push_back(f.confidence), to[1].push_back(-f.fit_residual), to[2].push_back(-f.mirror_spread);
  }
  std::printf("confidence auc=%.3f auc_fit_residual=%.3f auc_mirror_spread=%.3f good_frames=%zu bad_frames=%zu "
              "(tracked frames: NME < 4 %% good, > 8 %% bad)\n",
              auc(good[0], bad[0]), auc(good[1], bad[1]), auc(good[2], bad[2]), good[0].size(), bad[0].size());
}

Response response(const std::vector<double>& truth, const std::vector<double>& tracked) {
  Response r;
  r.n = int(std::min(truth.size(), tracked.size()));
  if (r.n == 0) return r;
  double mt = 0, my = 0;
  for (int i = 0; i < r.n; ++i) mt += truth[size_t(i)], my += tracked[size_t(i)];
  mt /= r.n, my /= r.n;
  double stt = 0, syy = 0, sty = 0;
  int peak = 0;
  for (int i = 0; i < r.n; ++i) {
    const double dt = truth[size_t(i)] - mt, dy = tracked[size_t(i)] - my;
    stt += dt * dt, syy += dy * dy, sty += dt * dy;
    r.mae += std::fabs(truth[size_t(i)] - tracked[size_t(i)]);
    if (std::fabs(truth[size_t(i)]) > std::fabs(truth[size_t(peak)])) peak = i;
  }
  r.mae /= r.n;
  r.gain = stt > 0 ? sty / stt : 0;
  r.offset = my - r.gain * mt;
  r.corr = stt > 0 && syy > 0 ? sty / std::sqrt(stt * syy) : 0;
  r.truth_peak = truth[size_t(peak)];
  // Over every frame at the peak (within 5 %): the ramps of several faces are pooled.
  int at_peak = 0;
  for (int i = 0; i < r.n; ++i)
    if (std::fabs(truth[size_t(i)]) >= 0.95 * std::fabs(r.truth_peak)) r.tracked_at_peak += tracked[size_t(i)], ++at_peak;
  r.tracked_at_peak /= std::max(1, at_peak);
  return r;
}

std::vector<Candidate> choose_faces(const FaceModel& model, const train::FaceSet& set, const PinholeCamera& cam,
                                    const std::string& only, int want) {
  std::vector<Candidate> cands;
  for (size_t i = 0; i < set.names.size(); ++i) {
    if (!only.empty() && set.names[i] != only) continue;
    if (set.images[i].cols != cam.width || set.images[i].rows != cam.height) continue;
    Landmarks2d pts;
    for (int k = 0; k < kNumLandmarks; ++k)
      pts.col(k) = Eigen::Vector2d(set.landmarks[i][2 * size_t(k)], set.landmarks[i][2 * size_t(k) + 1]);
    auto r = fit_image(model, FitObservation{pts, cam});
    if (!r) continue;
    FitRecord rec = fit_record(set.names[i], cam, *r);
    if (train::check_fit(rec) != train::FitCheck::kOk) continue;
    const Eigen::Vector3d eu = euler_deg_from_rotation(rec.shape.rotation);
    if (only.empty() && (eu.cwiseAbs().maxCoeff() >= 12 || rec.shape.expression[ict_index("jawOpen")] >= 0.15)) continue;
    cands.push_back({i, rec, rec.shape.expression.sum()});
    if ((cands.size() % 10) == 0) std::fprintf(stderr, "\rfacet-eval synthetic: fitted %zu/%zu faces", i + 1, set.names.size());
  }
  std::fprintf(stderr, "\rfacet-eval synthetic: %zu of %zu faces pass the choice\n", cands.size(), set.names.size());
  std::stable_sort(cands.begin(), cands.end(), [](const Candidate& a, const Candidate& b) { return a.esum < b.esum; });
  if (int(cands.size()) > want) cands.resize(size_t(want));
  return cands;
}

// What the run writes besides stdout: the per-frame and landmark tables, overlay PNGs, the video.
class FrameOutputs {
 public:
  Result<void> open(const Args& args) {
    frames_dir_ = args.get("frames-dir");
    video_path_ = args.get("video");
    raw_ = args.has("raw");
    if (!frames_dir_.empty()) std::filesystem::create_directories(frames_dir_);
    if (args.has("per-frame")) {
      per_frame_.open(args.get("per-frame"));
      per_frame_ << "face\tframe\tsegment\ttracked\ttruth_yaw\ttruth_pitch\ttruth_roll\tyaw\tpitch\troll\trot_err_deg\tnme\tconfidence\tfit_residual\tmirror_spread\tverify_distance\trestarted\tfocal_px\ttruth_z_mm\tz_mm";
      for (int k = 0; k < kNumBlendshapes; ++k) per_frame_ << "\ttruth_" << kArkitNames[size_t(k)];
      for (int k = 0; k < kNumBlendshapes; ++k) per_frame_ << '\t' << kArkitNames[size_t(k)];
      per_frame_ << '\n';
      if (!per_frame_) return fail(EIO, "cannot write --per-frame '" + args.get("per-frame") + "'");
    }
    if (args.has("landmarks")) {
      landmarks_.open(args.get("landmarks"));
      landmarks_ << "face\tframe\tsegment\ttracked";
      for (int k = 0; k < kNumLandmarks; ++k) landmarks_ << "\ttx" << k << "\tty" << k;
      for (int k = 0; k < kNumLandmarks; ++k) landmarks_ << "\tx" << k << "\ty" << k;
      landmarks_ << '\n';
      if (!landmarks_) return fail(EIO, "cannot write --landmarks '" + args.get("landmarks") + "'");
    }
    return {};
  }

  // Frame i of face `name`'s sequence: its rows, and its overlay (truth red, tracked green).
  Result<void> write(const std::string& name, size_t i, const std::vector<SequenceStep>& steps,
                     const SyntheticFrame& frame, const TrackResult& r, const FrameEval& e) {
    const SequenceStep& step = steps[i];
    if (per_frame_.is_open()) {
      per_frame_ << name << '\t' << i << '\t' << step.segment << '\t' << int(e.tracked);
      for (int a = 0; a < 3; ++a) per_frame_ << '\t' << e.truth_euler[a];
      for (int a = 0; a < 3; ++a) per_frame_ << '\t' << e.tracked_euler[a];
      per_frame_ << '\t' << e.rot_err_deg << '\t' << e.nme << '\t' << e.confidence << '\t' << e.fit_residual << '\t'
                 << e.mirror_spread << '\t' << e.verify_distance << '\t' << int(e.restarted) << '\t' << e.focal_px << '\t' << e.truth_z_mm << '\t'
                 << e.tracked_z_mm;
      for (float v : e.truth_arkit) per_frame_ << '\t' << v;
      for (float v : e.tracked_arkit) per_frame_ << '\t' << v;
      per_frame_ << '\n';
    }
    if (landmarks_.is_open()) {
      landmarks_ << name << '\t' << i << '\t' << step.segment << '\t' << int(e.tracked);
      for (int k = 0; k < kNumLandmarks; ++k) landmarks_ << '\t' << e.truth_landmarks(0, k) << '\t' << e.truth_landmarks(1, k);
      for (int k = 0; k < kNumLandmarks; ++k)
        if (e.tracked) landmarks_ << '\t' << e.tracked_landmarks(0, k) << '\t' << e.tracked_landmarks(1, k);
        else landmarks_ << "\t\t";
      landmarks_ << '\n';
    }
    if (frames_dir_.empty() && video_path_.empty()) return {};
    cv::Mat o = frame.image.clone();
    if (raw_ && !frames_dir_.empty()) cv::imwrite(frame_file(name, i, "_raw"), o);
    draw_overlay(o, i, steps, frame, r, e);
    if (!frames_dir_.empty()) cv::imwrite(frame_file(name, i, ""), o);
    if (video_path_.empty()) return {};
    if (!video_.isOpened()) {
      const bool mp4 = video_path_.size() > 4 && video_path_.substr(video_path_.size() - 4) == ".mp4";
      video_.open(video_path_, mp4 ? cv::VideoWriter::fourcc('m', 'p', '4', 'v') : cv::VideoWriter::fourcc('M', 'J', 'P', 'G'),
                  15, o.size());
      if (!video_.isOpened()) return fail(EIO, "cannot write '" + video_path_ + "'");
    }
    video_.write(o);
    return {};
  }

 private:
  std::string frame_file(const std::string& name, size_t i, const char* suffix) const {
    char tail[64];
    std::snprintf(tail, sizeof tail, "_%03zu%s.png", i, suffix);
    return frames_dir_ + "/" + name + tail;
  }

  static void draw_overlay(cv::Mat& o, size_t i, const std::vector<SequenceStep>& steps, const SyntheticFrame& frame,
                           const TrackResult& r, const FrameEval& e) {
    draw_points(o, frame.landmarks, {0, 0, 255});
    if (e.tracked) {
      Landmarks2d p;
      for (int k = 0; k < kNumLandmarks; ++k) p.col(k) = Eigen::Vector2d(r.landmarks[size_t(k)].x, r.landmarks[size_t(k)].y);
      draw_points(o, p, {0, 255, 0});
      for (const EyeGaze& g : r.eyes)  // the pupils the tracker found (yellow; held: grey)
        cv::drawMarker(o, {int(std::lround(g.pupil.x)), int(std::lround(g.pupil.y))},
                       g.seen ? cv::Scalar(0, 255, 255) : cv::Scalar(128, 128, 128), cv::MARKER_CROSS, 5, 1);
    }
    char text[160];
    std::snprintf(text, sizeof text, "%zu %s %s", i, steps[i].segment.c_str(), std::string(to_string(r.state)).c_str());
    cv::putText(o, text, {4, 12}, cv::FONT_HERSHEY_SIMPLEX, 0.38, {255, 255, 255}, 1, cv::LINE_AA);
    std::snprintf(text, sizeof text, "truth y%.0f p%.0f r%.0f  trk y%.0f p%.0f r%.0f", e.truth_euler.x(),
                  e.truth_euler.y(), e.truth_euler.z(), e.tracked_euler.x(), e.tracked_euler.y(), e.tracked_euler.z());
    cv::putText(o, text, {4, 26}, cv::FONT_HERSHEY_SIMPLEX, 0.36, {255, 255, 255}, 1, cv::LINE_AA);
    const std::vector<int> ramped = ramped_outputs(steps, steps[i].segment);
    if (!ramped.empty()) {
      const size_t k = size_t(ramped.front());
      std::snprintf(text, sizeof text, "%s truth %.2f trk %.2f", std::string(kArkitNames[k]).c_str(),
                    double(e.truth_arkit[k]), double(e.tracked_arkit[k]));
      cv::putText(o, text, {4, 40}, cv::FONT_HERSHEY_SIMPLEX, 0.36, {255, 255, 255}, 1, cv::LINE_AA);
    }
  }

  std::string frames_dir_, video_path_;
  bool raw_ = false;
  std::ofstream per_frame_, landmarks_;
  cv::VideoWriter video_;
};

Result<std::vector<FrameEval>> track_sequence(Tracker& tracker, const SequenceRenderer& renderer,
                                              const std::vector<SequenceStep>& steps, const std::string& name,
                                              int progress_every, FrameOutputs* out,
                                              const FrameDisturbance& disturb, RestJitter* rest,
                                              std::vector<GazeEval>* gaze) {
  tracker.reset();
  if (rest) rest->begin();
  std::vector<FrameEval> evals;
  for (size_t i = 0; i < steps.size(); ++i) {
    auto frame = renderer.render(steps[i]);
    if (!frame) return unexpected<Error>(frame.error());
    if (disturb) disturb(i, *frame);
    cv::Mat grey;
    cv::cvtColor(frame->image, grey, cv::COLOR_BGR2GRAY);
    hal::Frame hf;
    hf.luma = {grey.data, grey.cols, grey.rows, int(grey.step)};
    hf.sequence = uint64_t(i);
    hf.capture_ns = int64_t(i) * 33'333'333;
    auto r = tracker.track(hf);
    if (!r) return unexpected<Error>(r.error());
    if (rest) rest->add(steps[i], *r, *frame);
    const FrameEval e = evaluate_frame(*frame, *r);
    evals.push_back(e);
    if (gaze) gaze->push_back(evaluate_gaze(steps[i], *r));
    if (auto w = out ? out->write(name, i, steps, *frame, *r, e) : Result<void>{}; !w) return unexpected<Error>(w.error());
    if ((i + 1) % size_t(progress_every) == 0)
      std::fprintf(stderr, "\rfacet-eval synthetic: %s %zu/%zu frames", name.c_str(), i + 1, steps.size());
  }
  std::fprintf(stderr, "\n");
  return evals;
}

namespace {

// The "axis" lines: per Euler angle, the errors over all frames and the response within its sweep.
void print_axes(const SyntheticSummary& s, const std::vector<FrameEval>& all, const std::vector<std::string>& segments) {
  const char* axis_names[3] = {"yaw", "pitch", "roll"};
  for (int a = 0; a < 3; ++a) {
    std::vector<double> t, y;
    for (size_t i = 0; i < all.size(); ++i)
      if (all[i].tracked && segments[i] == axis_names[a]) t.push_back(all[i].truth_euler[a]), y.push_back(all[i].tracked_euler[a]);
    const Response r = response(t, y);
    std::printf("axis %s mae_deg=%.2f bias_deg=%.2f max_deg=%.2f sweep_gain=%.3f sweep_offset_deg=%.2f sweep_corr=%.3f\n",
                axis_names[a], s.axis_mae[a], s.axis_bias[a], s.axis_max[a], r.gain, r.offset, r.corr);
  }
}

// The "shape" lines: the response of each ramped output within its exercise, and what else moved.
void print_shapes(const std::vector<SequenceStep>& steps, const std::vector<FrameEval>& all,
                  const std::vector<std::string>& all_segments) {
  std::vector<std::string> segments;
  for (const SequenceStep& st : steps)
    if (std::find(segments.begin(), segments.end(), st.segment) == segments.end()) segments.push_back(st.segment);
  for (const std::string& seg : segments) {
    const std::vector<int> ramped = ramped_outputs(steps, seg);
    for (int k : ramped) {
      std::vector<double> t, y, lt, ly;
      std::array<double, kNumBlendshapes> other{};
      int n = 0;
      for (size_t i = 0; i < all.size(); ++i) {
        if (!all[i].tracked || all_segments[i] != seg) continue;
        t.push_back(all[i].truth_arkit[size_t(k)]);
        y.push_back(all[i].tracked_arkit[size_t(k)]);
        lt.push_back(segment_measure(seg, all[i].truth_landmarks));
        ly.push_back(segment_measure(seg, all[i].tracked_landmarks));
        for (int j = 0; j < kNumBlendshapes; ++j)
          other[size_t(j)] += std::fabs(double(all[i].tracked_arkit[size_t(j)]) - double(all[i].truth_arkit[size_t(j)]));
        ++n;
      }
      const Response r = response(t, y);
      // The landmarks' own response: the measure's change from rest with the truth weight, as a
      // line fit over the ramp (per unit of truth weight), truth landmarks vs tracked landmarks.
      const Response lm_truth = response(t, lt), lm_tracked = response(t, ly);
      int leak = -1;
      for (int j = 0; j < kNumBlendshapes; ++j)
        if (arkit_observed(j) && std::find(ramped.begin(), ramped.end(), j) == ramped.end() &&
            (leak < 0 || other[size_t(j)] > other[size_t(leak)]))
          leak = j;
      std::printf("shape %s segment=%s truth_peak=%.2f tracked_at_peak=%.2f gain=%.3f offset=%.3f corr=%.3f mae=%.3f "
                  "most_moved_other=%s(%.3f) lm_slope_truth=%.2f lm_slope_tracked=%.2f n=%d\n",
                  std::string(kArkitNames[size_t(k)]).c_str(), seg.c_str(), r.truth_peak, r.tracked_at_peak, r.gain,
                  r.offset, r.corr, r.mae, leak >= 0 ? std::string(kArkitNames[size_t(leak)]).c_str() : "-",
                  leak >= 0 && n ? other[size_t(leak)] / n : 0.0, std::isnan(lm_truth.gain) ? 0.0 : lm_truth.gain,
                  std::isnan(lm_tracked.gain) ? 0.0 : lm_tracked.gain, n);
    }
  }
}

// Which outputs the tracker reports while the truth is neutral (its biases): the 5 largest means
// over the frames `chosen_frame` picks.
template <class Pick>
void print_neutral(const char* label, const std::vector<FrameEval>& all, Pick&& chosen_frame) {
  std::array<double, kNumBlendshapes> mean{};
  int n = 0;
  for (size_t i = 0; i < all.size(); ++i)
    if (all[i].tracked && chosen_frame(i)) {
      for (int k = 0; k < kNumBlendshapes; ++k) mean[size_t(k)] += all[i].tracked_arkit[size_t(k)];
      ++n;
    }
  std::vector<int> order;
  double observed_mean = 0;
  for (int k = 0; k < kNumBlendshapes; ++k)
    if (arkit_observed(k)) order.push_back(k), observed_mean += mean[size_t(k)];
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return mean[size_t(a)] > mean[size_t(b)]; });
  std::printf("%s", label);
  for (size_t j = 0; j < std::min<size_t>(5, order.size()); ++j)
    std::printf(" %s=%.3f", std::string(kArkitNames[size_t(order[j])]).c_str(), n ? mean[size_t(order[j])] / n : 0.0);
  std::printf(" mean_observed=%.4f frames=%d\n", n ? observed_mean / double(n) / double(order.size()) : 0.0, n);
}

// Mean |tracked − truth| of the observed outputs over the pose sweeps (truth all 0).
double pose_expression_error(const std::vector<FrameEval>& all, const std::vector<std::string>& segments) {
  double sum = 0;
  int n = 0;
  for (size_t i = 0; i < all.size(); ++i)
    if (all[i].tracked && is_pose_segment(segments[i]))
      for (int k = 0; k < kNumBlendshapes; ++k)
        if (arkit_observed(k)) sum += std::fabs(double(all[i].tracked_arkit[size_t(k)]) - double(all[i].truth_arkit[size_t(k)])), ++n;
  return n ? sum / n : 0.0;
}

}  // namespace

int run_synthetic(const Args& args, const SecondSourceFactory& second) {
  if (args.has("help")) {
    std::cout << kHelp;
    return 0;
  }
  auto error = [](const std::string& what, int code) {
    std::cerr << "facet-eval synthetic: " << what << "\n";
    return code;
  };
  const std::string mode_name = args.get("render", "face");
  if (mode_name != "face" && mode_name != "model") return error("--render must be face or model", 2);
  const std::string script = args.get("script", "default");
  if (script != "default" && script != "robustness" && script != "calibration")
    return error("--script must be default, robustness or calibration, not '" + script + "'", 2);
  const RenderMode mode = mode_name == "face" ? RenderMode::kRealFace : RenderMode::kModel;
  std::optional<PerUserOptions> per_user;
  if (args.has("per-user")) per_user = per_user_options(args);  // before the fits: bad numbers fail now
  if (per_user && per_user->second_look) {
    std::string why = "no second landmark source in this tool";
    if (second) per_user->second = second(why);
    if (!per_user->second) return error("--user-label-source: " + why, 1);
  }
  auto model = FaceModel::load(args.get("face-model", default_face_model_path()));
  if (!model) return error(model.error().to_string(), 1);
  const std::string dir = args.get("data", hal::data_dir() + "/faces-300w/dev");
  auto set = train::load_face_set(dir, true);
  if (!set) return error(set.error().to_string(), 1);
  SequenceOptions so;
  so.segment_frames = int(args.integer("segment", 24, 2, 10000));
  so.yaw_deg = args.number("yaw", 30, 0, 80);
  so.pitch_deg = args.number("pitch", 15, 0, 80);
  so.roll_deg = args.number("roll", 10, 0, 80);
  if (so.segment_frames < 4) return error("--segment must be >= 4", 2);
  const bool with_gaze = args.has("gaze");
  std::vector<SequenceStep> steps = script == "calibration" ? calibration_script()
                                    : with_gaze              ? gaze_sequence(so)
                                                             : default_sequence(so);
  const int still_frames = int(args.integer("still", 0, 0, 10000));
  append_still(steps, still_frames);

  PinholeCamera cam;  // default f = 1000 px, the crops' camera of facet-model fit
  cam.focal_px = args.number("focal", 1000);
  if (!(cam.focal_px > 0)) return error("--focal must be > 0", 2);
  const std::string only = args.get("face");
  const std::vector<Candidate> chosen = choose_faces(*model, *set, cam, only, std::max(1, int(args.number("faces", 8))));
  if (chosen.empty()) return error("no usable face in " + dir + (only.empty() ? "" : " named " + only), 1);

  CameraIntrinsics known;  // the render camera, when --known-focal: hfov across the crop's width
  if (args.has("known-focal")) known.hfov_deg = 2 * std::atan(0.5 * cam.width / cam.focal_px) * 180 / kPi;
  auto tracker = evaluation_tracker(args, known);
  if (!tracker) return error(tracker.error().to_string(), 1);
  const train::Profiler profiler(*model);
  FrameOutputs out;
  if (auto o = out.open(args); !o) return error(o.error().message, 1);
  if (script == "robustness") return run_robustness({chosen, *set, profiler, mode, **tracker, out});
  if (per_user) return run_per_user(*per_user, args, chosen, *set, profiler, mode, **tracker, steps);

  std::vector<FrameEval> all;
  std::vector<GazeEval> all_gaze;
  std::vector<std::string> all_segments;
  RestJitter rest;
  double rel_sum = 0;
  for (const Candidate& c : chosen) {
    SequenceRenderer renderer(profiler, set->images[c.index], c.fit, mode);
    auto evals = track_sequence(**tracker, renderer, steps, c.fit.name, so.segment_frames, &out, {}, &rest,
                                with_gaze ? &all_gaze : nullptr);
    if (!evals) return error(evals.error().to_string(), 1);
    for (size_t i = 0; i < evals->size(); ++i) all.push_back((*evals)[i]), all_segments.push_back(steps[i].segment);
    const SyntheticSummary s = summarise(*evals);
    const Eigen::Vector3d eu = euler_deg_from_rotation(c.fit.shape.rotation);
    const double rel = relative_rotation_error_deg(*evals);
    rel_sum += rel;
    std::printf("face %s source_yaw=%.1f source_pitch=%.1f source_roll=%.1f tracked=%.1f%% rot_err_deg=%.2f "
                "rot_rel_err_deg=%.2f pitch_bias_deg=%.2f expr_mae=%.3f nme=%.2f%% focal_px=%.0f\n",
                c.fit.name.c_str(), eu.x(), eu.y(), eu.z(), 100.0 * s.tracked / std::max(1, s.frames), s.rot_mean,
                rel, s.axis_bias.y(), s.expr_mae, s.nme_mean, double(evals->back().focal_px));
  }

  const SyntheticSummary s = summarise(all);
  print_axes(s, all, all_segments);
  print_shapes(steps, all, all_segments);
  // During the pose sweeps (the first frames of each face), and at the rests between the later
  // exercises (truth weights all below 0.02: the ends of each ramp), where the tracker has seen the face longer.
  print_neutral("neutral_truth_outputs", all, [&](size_t i) { return is_pose_segment(all_segments[i]); });
  print_neutral("rest_truth_outputs", all, [&](size_t i) {
    if (is_pose_segment(all_segments[i])) return false;
    for (float v : all[i].truth_arkit)
      if (v >= 0.02f) return false;
    return true;
  });
  print_confidence_auc(all);
  rest.finish();
  if (still_frames > 0) std::printf("%s\n", rest.summary().c_str());
  std::printf("%s\n", rest.pose_depth_summary().c_str());
  if (with_gaze) print_gaze(steps, all_gaze, all_segments);
  std::fprintf(stderr, "facet-eval synthetic: %zu faces, %s render, %s cascade\n", chosen.size(), mode_name.c_str(),
               args.has("float") ? "float" : "fixed-point");
  if (s.tracked == 0) {
    std::cerr << "facet-eval synthetic: the tracker tracked no frame\n";
    std::printf("rot_err_deg=nan expr_mae=nan nme=nan tracked=0.0%% frames=%d\n", s.frames);
    return 1;
  }
  std::printf("rot_err_deg=%.2f rot_err_median_deg=%.2f rot_err_max_deg=%.2f rot_rel_err_deg=%.2f yaw_err_deg=%.2f "
              "pitch_err_deg=%.2f roll_err_deg=%.2f pitch_bias_deg=%.2f expr_mae=%.3f expr_mae_pose=%.3f nme=%.2f%% "
              "tracked=%.1f%% frames=%d\n",
              s.rot_mean, s.rot_median, s.rot_max, rel_sum / double(chosen.size()), s.axis_mae.x(), s.axis_mae.y(),
              s.axis_mae.z(), s.axis_bias.y(), s.expr_mae, pose_expression_error(all, all_segments), s.nme_mean,
              100.0 * s.tracked / std::max(1, s.frames), s.frames);
  return 0;
}

}  // namespace facet::tracker::tools
