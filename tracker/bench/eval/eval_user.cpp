// facet-eval synthetic --per-user (eval_user.h).
#include "eval/eval_user.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <iostream>
#include <map>
#include <numbers>
#include <random>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>

#include "eval/evaluation_tracker.h"
#include "eval/label_error.h"
#include "eval/rest_jitter.h"
#include "facet/tracker/dde_shape.h"
#include "facet/tracker/face_detector.h"
#include "facet/tracker/tracker_tuning.h"
#include "facet/tracker/user_tracker.h"
#include <unistd.h>
#include <fstream>
#include <opencv2/imgproc.hpp>
#include "train/quantize.h"
#include "train/user_model.h"

namespace facet::tracker::tools {

namespace {

constexpr const char* kCapture = "capture:";

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// This thread's CPU time in seconds (the second looks' cost, whatever the machine's load).
double thread_cpu_s() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return double(t.tv_sec) + 1e-9 * double(t.tv_nsec);
}

// The main ARKit output each exercise of the default script ramps (its gain is the exercise's).
int exercise_output(const std::string& segment) {
  const char* name = segment == "jawOpen"       ? "jawOpen"
                     : segment == "eyeBlink"    ? "eyeBlinkRight"
                     : segment == "mouthSmile"  ? "mouthSmileLeft"
                     : segment == "browInnerUp" ? "browInnerUp"
                     : segment == "mouthPucker" ? "mouthPucker"
                     : segment == "eyeBlink_L"  ? "eyeBlinkLeft"
                                                : nullptr;
  if (!name) return -1;
  for (int k = 0; k < kNumBlendshapes; ++k)
    if (kArkitNames[size_t(k)] == name) return k;
  return -1;
}

struct ModeFigures {
  std::vector<FrameEval> frames;
  std::vector<std::string> segments;
  void add(const std::vector<FrameEval>& e, const std::vector<SequenceStep>& steps) {
    for (size_t i = 0; i < e.size(); ++i) frames.push_back(e[i]), segments.push_back(steps[i].segment);
  }
  // The gain of tracked vs truth of an exercise's main output over its frames.
  double gain(const std::string& segment) const {
    const int k = exercise_output(segment);
    std::vector<double> t, y;
    for (size_t i = 0; i < frames.size(); ++i)
      if (frames[i].tracked && segments[i] == segment)
        t.push_back(frames[i].truth_arkit[size_t(k)]), y.push_back(frames[i].tracked_arkit[size_t(k)]);
    return response(t, y).gain;
  }
};

const char* kExercises[] = {"jawOpen", "eyeBlink", "mouthSmile", "browInnerUp", "mouthPucker", "eyeBlink_L"};

void print_mode(const char* label, const ModeFigures& m) {
  const SyntheticSummary s = summarise(m.frames);
  std::printf("per_user_mode %s nme=%.2f%% rot_err_deg=%.2f expr_mae=%.4f tracked=%.1f%% frames=%d", label, s.nme_mean,
              s.rot_mean, s.expr_mae, 100.0 * s.tracked / std::max(1, s.frames), s.frames);
  for (const char* e : kExercises) std::printf(" gain_%s=%.3f", e, m.gain(e));
  std::printf("\n");
}

}  // namespace

bool is_capture(const SequenceStep& s) { return s.segment.rfind(kCapture, 0) == 0; }

std::vector<SequenceStep> calibration_script(const CaptureScriptOptions& o) {
  std::mt19937_64 rng(o.seed);
  std::uniform_real_distribution<double> u01(0, 1);
  auto sym = [&](double a) { return a * (2 * u01(rng) - 1); };
  std::vector<SequenceStep> steps;
  SequenceStep last;  // the rest the capture starts from
  for (const train::CalibrationPrompt& p : train::calibration_prompts()) {
    const bool expression = p.is_expression();
    const int hold = expression ? o.expression_hold : o.pose_hold;
    std::vector<SequenceStep> held;
    for (int h = 0; h < hold; ++h) {
      SequenceStep s;
      s.segment = kCapture + p.name;
      const double pose = expression ? o.expression_pose_deg : o.jitter_deg;
      s.yaw = p.yaw_deg + sym(pose);
      s.pitch = p.pitch_deg + sym(expression ? pose * 2 / 3 : pose);
      s.roll = p.roll_deg + sym(o.jitter_deg);
      const double level = 0.7 + 0.3 * u01(rng);
      for (const auto& [name, w] : p.expression) s.expression[ict_index(name)] = w * level;
      held.push_back(s);
    }
    // The user moves from the last held frame to the first of this prompt.
    for (int m = 1; m <= o.move_frames; ++m) {
      const double t = double(m) / double(o.move_frames + 1);
      SequenceStep s;
      s.segment = "move";
      s.yaw = last.yaw + t * (held.front().yaw - last.yaw);
      s.pitch = last.pitch + t * (held.front().pitch - last.pitch);
      s.roll = last.roll + t * (held.front().roll - last.roll);
      s.expression = last.expression + t * (held.front().expression - last.expression);
      steps.push_back(s);
    }
    steps.insert(steps.end(), held.begin(), held.end());
    last = held.back();
  }
  return steps;
}

PerUserOptions per_user_options(const Args& args) {
  PerUserOptions o;
  o.fit.lambda_identity = args.number("user-lambda", o.fit.lambda_identity, 0, 1e6);
  o.set.views_per_frame = int(args.integer("user-views", o.set.views_per_frame, 0, 1000));
  o.set.keep_displacement = args.number("user-keep-d", o.set.keep_displacement, 0, 1);
  o.set.profiler_expressions = !args.has("user-no-eye-views");
  o.fit.prompt_prior = args.number("user-prompt-prior", o.fit.prompt_prior, 0, 1e9);
  o.fit.neutral_prior = args.number("user-neutral-prior", o.fit.neutral_prior, 0, 1e9);
  o.set.p_model_expression = args.number("user-model-expressions", o.set.p_model_expression, 0, 1);
  o.set.p_brow_expression = args.number("user-brow-views", o.set.p_brow_expression, 0, 1);
  o.set.keep_displacement_expression = args.number("user-keep-d-expression", o.set.keep_displacement_expression, -1, 1);
  o.train.train.ferns = int(args.integer("user-ferns", o.train.train.ferns, 1, 2000));
  o.train.train.stages = int(args.integer("user-stages", o.train.train.stages, 1, 50));
  o.train.pairs.oversample = int(args.integer("user-oversample", o.train.pairs.oversample, 1, 1000));
  o.train.train.threads = int(args.integer("user-threads", o.train.train.threads, 1, 64));
  o.rounds = int(args.integer("user-rounds", o.rounds, 1, 5));
  o.capture_inits = int(args.integer("user-capture-inits", o.capture_inits, 0, 9));
  o.capture_weight = args.number("user-capture-weight", o.capture_weight, 0, 1);
  o.write_calibration = args.get("user-write-calibration");
  if (const std::string oracle = args.get("user-label-oracle"); !oracle.empty()) {
    for (LabelOracle k : {LabelOracle::kNone, LabelOracle::kBias, LabelOracle::kSystematic, LabelOracle::kTruth})
      if (oracle == label_oracle_name(k)) o.label_oracle = k;
    if (oracle != label_oracle_name(o.label_oracle))
      throw std::runtime_error("--user-label-oracle: '" + oracle + "' is not none, bias, systematic or truth");
  }
  if (args.has("user-label-source")) {
    const std::string source = args.get("user-label-source");
    o.second_look = true;
    for (LabelSource k : {LabelSource::kTracker, LabelSource::kDlib, LabelSource::kMean})
      if (source == label_source_name(k)) o.label_source = k;
    if (source != label_source_name(o.label_source))
      throw std::runtime_error("--user-label-source: '" + source + "' is not tracker, dlib or mean");
    if (o.label_oracle != LabelOracle::kNone)
      throw std::runtime_error("--user-label-source: not with --user-label-oracle (the oracle replaces the points)");
  }
  o.labels_only = args.has("user-labels-only");
  o.switch_faces = args.has("user-switch");
  for (std::string rest = args.get("user-starts"); !rest.empty();) {
    const size_t comma = rest.find(',');
    const std::string item = rest.substr(0, comma);
    char* end = nullptr;
    const long v = std::strtol(item.c_str(), &end, 10);
    if (item.empty() || *end || v < 1 || v > 1000)
      throw std::runtime_error("--user-starts: '" + item + "' is not a whole number in [1, 1000]");
    o.starts.push_back(int(v));
    rest = comma == std::string::npos ? "" : rest.substr(comma + 1);
  }
  return o;
}

namespace {

// --user-switch: the first face's user model on A, B, A (each the first `n` steps of `test`), tracked
// by create_user_tracker and by the generic Tracker. Per segment: the frames whose result came from
// the user model, and both trackers' NME (% of the truth's outer-eye distance) and expr_mae.
int run_switch(const std::vector<const SequenceRenderer*>& renderers, const std::vector<std::string>& names,
               const TrackerOptions& options, Tracker& generic, const train::UserModel& user, const FixedModel& cascade,
               const std::vector<std::vector<float>>& shapes, const std::vector<SequenceStep>& test) {
  const std::string tmp = (std::filesystem::temp_directory_path() / ("facet-user-switch-" + std::to_string(::getpid()) + ".qmodel")).string();
  if (auto s = save_fixed_regressor(cascade, tmp); !s) {
    std::cerr << "facet-eval synthetic --user-switch: " << s.error().message << "\n";
    return 1;
  }
  UserProfile profile;
  {
    std::ifstream in(tmp, std::ios::binary);
    profile.tracking_cascade.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  std::filesystem::remove(tmp);
  profile.identity.assign(user.identity.data(), user.identity.data() + user.identity.size());
  profile.focal_px = user.camera.focal_px, profile.width = user.camera.width, profile.height = user.camera.height;
  profile.start_shapes = shapes;
  auto ut = create_user_tracker(options, profile);
  if (!ut) {
    std::cerr << "facet-eval synthetic --user-switch: " << ut.error().message << "\n";
    return 1;
  }
  const size_t n = std::min<size_t>(test.size(), 120);
  const int order[] = {0, 1, 0};
  (*ut)->reset();
  generic.reset();
  int64_t t_ns = 0;
  uint64_t seq = 0;
  for (int seg = 0; seg < 3; ++seg) {
    const SequenceRenderer& r = *renderers[size_t(order[seg])];
    int on_user = 0;
    std::vector<FrameEval> eu, eg;
    for (size_t i = 0; i < n; ++i) {
      auto f = r.render(test[i]);
      if (!f) {
        std::cerr << "facet-eval synthetic --user-switch: " << f.error().message << "\n";
        return 1;
      }
      cv::Mat grey;
      cv::cvtColor(f->image, grey, cv::COLOR_BGR2GRAY);
      hal::Frame frame;
      frame.luma = {grey.data, grey.cols, grey.rows, int(grey.step)};
      frame.sequence = seq++, frame.capture_ns = t_ns += 33'333'333;
      auto ru = (*ut)->track(frame);
      auto rg = generic.track(frame);
      if (!ru || !rg) {
        std::cerr << "facet-eval synthetic --user-switch: " << (!ru ? ru.error() : rg.error()).message << "\n";
        return 1;
      }
      on_user += (*ut)->active() == ActiveModel::kUser;
      eu.push_back(evaluate_frame(*f, *ru)), eg.push_back(evaluate_frame(*f, *rg));
    }
    const SyntheticSummary su = summarise(eu), sg = summarise(eg);
    std::printf("per_user_switch segment=%d face=%s is_user=%d frames=%zu on_user_model=%d tracked=%d/%d "
                "nme switching=%.2f%% generic=%.2f%% expr_mae switching=%.4f generic=%.4f decisions=%llu user_decisions=%llu last_ratio=%.3f\n",
                seg + 1, names[size_t(order[seg])].c_str(), order[seg] == 0, n, on_user, su.tracked, sg.tracked,
                su.nme_mean, sg.nme_mean, su.expr_mae, sg.expr_mae, (unsigned long long)(*ut)->decisions(),
                (unsigned long long)(*ut)->user_decisions(), (*ut)->last_ratio());
    std::fflush(stdout);
  }
  return 0;
}

}  // namespace

int run_per_user(const PerUserOptions& options, const Args& args, const std::vector<Candidate>& faces,
                 const train::FaceSet& set, const train::Profiler& profiler, RenderMode mode, Tracker& generic,
                 const std::vector<SequenceStep>& test) {
  auto error = [](const std::string& what, int code) {
    std::cerr << "facet-eval synthetic --per-user: " << what << "\n";
    return code;
  };
  const FaceModel& model = profiler.model();
  CaptureScriptOptions co;
  // Written as a replay source, the user holds each prompt longer (a third of a second at 30 fps), as
  // a person waits for the device to accept the pose.
  if (!options.write_calibration.empty()) co.pose_hold = 10, co.expression_hold = 12;
  const std::vector<SequenceStep> cal = calibration_script(co);
  const train::UserFitOptions& fo = options.fit;
  const train::UserSetOptions& so = options.set;
  const train::UserTrainOptions& to = options.train;
  const int rounds = options.rounds;
  const int capture_inits = options.capture_inits;
  const double capture_weight = options.capture_weight;
  const EvaluationSetup base = evaluation_setup(args, {});
  const TrackerModelPaths paths = tracker_model_paths(base.options);
  auto detect = load_cascade(paths.detect, base.options.fixed_point, base.quantize);
  if (!detect) return error("--model: " + detect.error().message, 1);
  std::optional<Cascade> generic_track;
  if (!paths.tracking.empty()) {
    auto t = load_cascade(paths.tracking, base.options.fixed_point, base.quantize);
    if (!t) return error("--track-model: " + t.error().message, 1);
    generic_track.emplace(std::move(*t));
  }
  auto detector = FaceDetector::create();
  if (!detector) return error(detector.error().to_string(), 1);
  std::fprintf(stderr,
               "facet-eval synthetic --per-user: calibration %zu frames (%d captured prompts' frames); user set: %d views "
               "per frame, keep D %.2f; cascade T=%d K=%d, %d pairs per image, rank %d\n",
               cal.size(), int(std::count_if(cal.begin(), cal.end(), is_capture)), so.views_per_frame,
               so.keep_displacement, to.train.stages, to.train.ferns, to.pairs.oversample, to.rank);

  ModeFigures all_generic, all_identity, all_user;
  RestJitter rest[3];  // generic, identity, user: the still frames (--still N)
  std::vector<ModeFigures> all_starts(options.starts.size());  // the user cascade from L starts, per L
  std::vector<RestJitter> rest_starts(options.starts.size());
  double fit_s = 0, set_s = 0, train_s = 0;
  // Per face, the error split of each set of points: the tracked, the looked, the labels, and with a
  // second source its points, their mean with the looked ones and with the labels.
  const std::vector<std::string> split_names = {"tracked", "looked", "dlib", "mean", "labels", "labels_dlib_mean"};
  std::map<std::string, std::vector<LabelErrorSplit>> splits;
  int second_detected = 0, second_frames = 0;
  double second_cpu_s = 0;  // the second looks' CPU time (this thread's), all faces
  for (const Candidate& c : faces) {
    const std::string& name = c.fit.name;
    SequenceRenderer renderer(profiler, set.images[c.index], c.fit, mode);
    // 1. The capture: the generic Tracker on the prompts; the captured frames' images are kept.
    std::vector<cv::Mat> shown(cal.size());
    const std::string write_dir = options.write_calibration.empty() ? "" : options.write_calibration + "/" + name;
    if (!write_dir.empty()) std::filesystem::create_directories(write_dir);
    const FrameDisturbance keep = [&](size_t i, SyntheticFrame& f) {
      if (is_capture(cal[i])) shown[i] = f.image.clone();
      if (!write_dir.empty()) {
        char file[32];
        std::snprintf(file, sizeof file, "/%04zu.png", i);
        cv::imwrite(write_dir + file, f.image);
      }
    };
    auto cal_evals = track_sequence(generic, renderer, cal, name + " calibration", int(cal.size()), nullptr, keep);
    if (!cal_evals) return error(cal_evals.error().to_string(), 1);
    std::vector<train::CapturedFrame> captured;
    std::vector<Landmarks2d> captured_truth, captured_tracked;
    double capture_nme = 0;
    for (size_t i = 0; i < cal.size(); ++i)
      if (is_capture(cal[i]) && (*cal_evals)[i].tracked) {
        const Landmarks2d& tracked = (*cal_evals)[i].tracked_landmarks;
        captured.push_back({cal[i].segment.substr(std::string(kCapture).size()), shown[i],
                            capture_inits > 0 ? train::capture_landmarks(*detect, shown[i], tracked, capture_inits, capture_weight)
                                              : tracked});
        capture_nme += (*cal_evals)[i].nme;
        captured_truth.push_back((*cal_evals)[i].truth_landmarks);
        captured_tracked.push_back(tracked);
      }
    double looked_nme = 0;
    for (size_t i = 0; i < captured.size(); ++i) looked_nme += nme_percent(captured_truth[i], captured[i].landmarks) / double(captured.size());
    if (!write_dir.empty()) {
      std::printf("per_user_calibration_frames face=%s dir=%s frames=%zu captured_by_generic=%zu\n", name.c_str(),
                  write_dir.c_str(), cal.size(), captured.size());
      continue;
    }
    if (captured.size() < 10) return error(name + ": only " + std::to_string(captured.size()) + " frames captured", 1);
    capture_nme /= double(captured.size());
    // The captured points' error split by what the face's frames share (label_error.h), the tracked
    // and the looked points; --user-label-oracle then replaces the looked points by a part of it.
    std::vector<std::string> conditions;
    std::vector<Landmarks2d> looked;
    for (const train::CapturedFrame& f : captured) conditions.push_back(f.prompt), looked.push_back(f.landmarks);
    auto add_split = [&](const std::string& points, const std::vector<Landmarks2d>& l) {
      splits[points].push_back(split_label_error(l, captured_truth, conditions));
      for (int g = 0; g < kNumGroups; ++g)
        std::printf("per_user_label_error face=%s points=%s %s\n", name.c_str(), points.c_str(),
                    describe(splits[points].back().groups[size_t(g)], g).c_str());
      return splits[points].back();
    };
    add_split("tracked", captured_tracked);
    const LabelErrorSplit looked_split = add_split("looked", looked);
    // --user-label-source: the second source's look at each captured frame (from the tracked points'
    // box, no truth), and the fit's input it selects.
    std::vector<Landmarks2d> second_points;
    if (options.second) {
      std::vector<Landmarks2d> mean(captured.size());
      int detected = 0;
      const double cpu0 = thread_cpu_s();
      for (size_t i = 0; i < captured.size(); ++i) {
        const SecondLook s = options.second(captured[i].image, captured_tracked[i]);
        second_points.push_back(s.points), detected += s.detected;
        mean[i] = 0.5 * (looked[i] + s.points);
      }
      const double cpu_s = thread_cpu_s() - cpu0;
      second_detected += detected, second_frames += int(captured.size()), second_cpu_s += cpu_s;
      add_split("dlib", second_points);
      add_split("mean", mean);
      std::printf("per_user_label_source face=%s source=%s frames=%zu detected_by_dlib=%d dlib_cpu_s=%.2f nme_by_dlib_share",
                  name.c_str(), label_source_name(options.label_source), captured.size(), detected, cpu_s);
      for (double w : {0.0, 0.25, 0.5, 0.75, 1.0}) {
        double e = 0;
        for (size_t i = 0; i < captured.size(); ++i)
          e += nme_percent(captured_truth[i], (1 - w) * looked[i] + w * second_points[i]) / double(captured.size());
        std::printf(" %.2f:%.2f%%", w, e);
      }
      std::printf("\n");
      for (size_t i = 0; i < captured.size(); ++i)
        if (options.label_source != LabelSource::kTracker)
          captured[i].landmarks = options.label_source == LabelSource::kDlib ? second_points[i] : mean[i];
    }
    for (size_t i = 0; i < captured.size(); ++i)
      if (options.label_oracle != LabelOracle::kNone)
        captured[i].landmarks = options.label_oracle == LabelOracle::kTruth  ? captured_truth[i]
                                : options.label_oracle == LabelOracle::kBias ? looked_split.truth_plus_bias[i]
                                                                             : looked_split.truth_plus_systematic[i];

    // 2. The user model, its training set and cascade; from the second round on, each captured
    // frame's points are averaged with the last round's user cascade's look at it (self-training).
    const cv::Mat& img = set.images[c.index];
    PinholeCamera start{1.2 * std::max(img.cols, img.rows), img.cols, img.rows};  // the Tracker's start guess
    std::optional<train::UserModel> user;
    std::optional<FixedModel> cascade;
    std::optional<train::UserTrainingSet> tset;
    train::UserTrainReport rep;
    double t_fit = 0, t_set = 0, t_train = 0, label_nme = 0, label_nme_expr = 0;
    const std::vector<train::CalibrationPrompt> prompts = train::calibration_prompts();
    auto expression_frame = [&](const train::CapturedFrame& f) {
      return std::any_of(prompts.begin(), prompts.end(), [&](const auto& p) { return p.name == f.prompt && p.is_expression(); });
    };
    const size_t n_expr = size_t(std::count_if(captured.begin(), captured.end(), expression_frame));
    for (int round = 0; round < rounds; ++round) {
      if (round > 0) {
        const Cascade last(FixedRegressor(std::move(*cascade)));
        for (train::CapturedFrame& f : captured)
          f.landmarks = train::capture_landmarks(last, f.image, f.landmarks, 1, 0.5, true);
      }
      auto t0 = std::chrono::steady_clock::now();
      auto u = train::fit_user(model, captured, start, fo);
      if (!u) return error(name + ": user fit: " + u.error().to_string(), 1);
      user.emplace(std::move(*u));
      t_fit += seconds_since(t0);
      t0 = std::chrono::steady_clock::now();
      auto ts = train::user_training_set(profiler, captured, *user, so);
      if (!ts) return error(name + ": user training set: " + ts.error().to_string(), 1);
      tset.emplace(std::move(*ts));
      t_set += seconds_since(t0);
      // The training labels of the captured frames against the render's truth (what the cascade can learn at best).
      label_nme = label_nme_expr = 0;
      for (size_t i = 0; i < captured.size(); ++i) {
        std::vector<float> t(2 * kNumLandmarks);
        for (int k = 0; k < kNumLandmarks; ++k) t[2 * size_t(k)] = float(captured_truth[i](0, k)), t[2 * size_t(k) + 1] = float(captured_truth[i](1, k));
        const double e = train::nme_percent(t, tset->landmarks[i]);
        label_nme += e / double(captured.size());
        if (expression_frame(captured[i])) label_nme_expr += e / double(std::max<size_t>(1, n_expr));
      }
      {
        // The labels' error against the truth for other shares of D kept (what --user-keep-d would give).
        std::string by_d;
        for (double kd : {0.0, 0.25, 0.5, 0.75, 1.0}) {
          double e = 0;
          for (size_t i = 0; i < captured.size(); ++i) {
            FitRecord rec = user->frames[i];
            rec.shape.displacement *= kd;
            const Landmarks2d l = profiler.view_landmarks(rec, {});
            e += nme_percent(captured_truth[i], l) / double(captured.size());
          }
          char b[48];
          std::snprintf(b, sizeof b, " %.2f:%.2f%%", kd, e);
          by_d += b;
        }
        std::fprintf(stderr, "facet-eval synthetic --per-user: %s label NME by the share of D kept:%s\n", name.c_str(), by_d.c_str());
      }
      t0 = std::chrono::steady_clock::now();
      auto cas = train::train_user_cascade(*tset, *detector, to, &rep);
      if (!cas) return error(name + ": user cascade: " + cas.error().to_string(), 1);
      cascade.emplace(std::move(*cas));
      t_train += seconds_since(t0);
      std::fprintf(stderr, "facet-eval synthetic --per-user: %s round %d: label NME %.2f%% (expression prompts' %zu frames %.2f%%)\n",
                   name.c_str(), round + 1, label_nme, n_expr, label_nme_expr);
    }
    {
      std::vector<Landmarks2d> labels(captured.size());
      for (size_t i = 0; i < captured.size(); ++i)
        for (int k = 0; k < kNumLandmarks; ++k) labels[i].col(k) << tset->landmarks[i][2 * size_t(k)], tset->landmarks[i][2 * size_t(k) + 1];
      add_split("labels", labels);
      if (!second_points.empty()) {
        for (size_t i = 0; i < labels.size(); ++i) labels[i] = 0.5 * (labels[i] + second_points[i]);
        add_split("labels_dlib_mean", labels);
      }
    }
    fit_s += t_fit, set_s += t_set, train_s += t_train;
    if (options.labels_only) {
      std::printf("per_user_face_labels %s source=%s captured=%zu capture_nme=%.2f%% looked_nme=%.2f%% label_nme=%.2f%% "
                  "label_nme_expression=%.2f%% fit_nme3d=%.2f%% focal_px=%.0f fit_s=%.1f set_s=%.1f\n",
                  name.c_str(), label_source_name(options.label_source), captured.size(), capture_nme, looked_nme, label_nme,
                  label_nme_expr, user->mean_nme_3d, user->camera.focal_px, t_fit, t_set);
      std::fflush(stdout);
      continue;
    }

    if (options.switch_faces) {
      if (faces.size() < 2) return error("--user-switch needs --faces 2 or more", 2);
      SequenceRenderer other(profiler, set.images[faces[1].index], faces[1].fit, mode);
      return run_switch({&renderer, &other}, {name, faces[1].fit.name}, base.options, generic, *user, *cascade, tset->landmarks, test);
    }
    // 3. The test sequence, three ways.
    auto evaluate = [&](Tracker& tracker, const char* label, RestJitter& r) -> Result<std::vector<FrameEval>> {
      r.begin();
      return track_sequence(tracker, renderer, test, name + " " + label, int(test.size()), nullptr, {}, &r);
    };
    auto user_tracker = [&](std::optional<Cascade> track, int starts = 0) {
      EvaluationSetup s = base;
      s.options.camera = CameraIntrinsics{2 * std::atan(0.5 * img.cols / user->camera.focal_px) * 180 / std::numbers::pi, 0};
      s.tuning.identity = user->identity;
      s.tuning.shape_starts = starts;
      if (starts > 0) s.tuning.start_shapes = tset->landmarks;  // the user's training shapes (frames and views)
      return create_tracker(*detect, std::move(track), model, s.options, s.tuning);
    };
    auto g = evaluate(generic, "generic", rest[0]);
    if (!g) return error(g.error().to_string(), 1);
    auto ti = user_tracker(generic_track);
    if (!ti) return error(ti.error().to_string(), 1);
    auto id = evaluate(**ti, "identity", rest[1]);
    if (!id) return error(id.error().to_string(), 1);
    for (size_t k = 0; k < options.starts.size(); ++k) {
      const int L = options.starts[k];
      auto tl = user_tracker(Cascade(FixedRegressor(*cascade)), L);
      if (!tl) return error(tl.error().to_string(), 1);
      auto ls = evaluate(**tl, "user_starts", rest_starts[k]);
      if (!ls) return error(ls.error().to_string(), 1);
      all_starts[k].add(*ls, test);
      const SyntheticSummary sl = summarise(*ls);
      std::printf("per_user_face_starts %s starts=%d nme=%.2f%% rot_err_deg=%.2f expr_mae=%.4f\n", name.c_str(), L,
                  sl.nme_mean, sl.rot_mean, sl.expr_mae);
    }
    auto tu = user_tracker(Cascade(FixedRegressor(std::move(*cascade))));
    if (!tu) return error(tu.error().to_string(), 1);
    auto us = evaluate(**tu, "user", rest[2]);
    if (!us) return error(us.error().to_string(), 1);
    all_generic.add(*g, test), all_identity.add(*id, test), all_user.add(*us, test);

    const SyntheticSummary sg = summarise(*g), si = summarise(*id), su = summarise(*us);
    const double u_err = train::identity_shape_nme(model, user->identity, c.fit.identity, c.fit.camera),
                 u0_err = train::identity_shape_nme(model, Eigen::VectorXd::Zero(c.fit.identity.size()), c.fit.identity, c.fit.camera);
    std::printf("per_user_face %s captured=%zu capture_nme=%.2f%% looked_nme=%.2f%% label_nme=%.2f%% label_nme_expression=%.2f%% fit_nme3d=%.2f%% focal_px=%.0f identity_shape_nme=%.2f%% "
                "(mean face %.2f%%) train_images=%zu pairs=%zu energy_kept=%.3f fit_s=%.1f set_s=%.1f train_s=%.1f "
                "nme generic=%.2f%% identity=%.2f%% user=%.2f%% rot_err_deg %.2f/%.2f/%.2f expr_mae %.4f/%.4f/%.4f\n",
                name.c_str(), captured.size(), capture_nme, looked_nme, label_nme, label_nme_expr, user->mean_nme_3d, user->camera.focal_px, u_err, u0_err,
                rep.images, rep.pairs, rep.energy_kept, t_fit, t_set, t_train, sg.nme_mean, si.nme_mean, su.nme_mean,
                sg.rot_mean, si.rot_mean, su.rot_mean, sg.expr_mae, si.expr_mae, su.expr_mae);
    std::fflush(stdout);
  }
  if (!options.write_calibration.empty()) return 0;
  for (const std::string& points : split_names) {
    if (!splits.count(points)) continue;
    const auto m = mean_label_error(splits[points]);
    for (int g = 0; g < kNumGroups; ++g)
      std::printf("per_user_label_error_mean faces=%zu points=%s oracle=%s source=%s %s\n", splits[points].size(), points.c_str(),
                  label_oracle_name(options.label_oracle), label_source_name(options.label_source), describe(m[size_t(g)], g).c_str());
  }
  if (options.second)
    std::printf("per_user_label_source source=%s frames=%d detected_by_dlib=%d dlib_cpu_s=%.2f (%.1f ms per frame)\n",
                label_source_name(options.label_source), second_frames, second_detected, second_cpu_s,
                1e3 * second_cpu_s / std::max(1, second_frames));
  if (options.labels_only) return 0;
  print_mode("generic", all_generic);
  print_mode("identity", all_identity);
  print_mode("user", all_user);
  for (size_t k = 0; k < options.starts.size(); ++k)
    print_mode(("user_starts" + std::to_string(options.starts[k])).c_str(), all_starts[k]);
  const char* rest_names[3] = {"generic", "identity", "user"};
  for (int k = 0; k < 3; ++k) {
    rest[k].finish();
    std::printf("per_user_rest %s %s\n", rest_names[k], rest[k].summary().c_str());
  }
  for (size_t k = 0; k < options.starts.size(); ++k) {
    rest_starts[k].finish();
    std::printf("per_user_rest user_starts%d %s\n", options.starts[k], rest_starts[k].summary().c_str());
  }
  const SyntheticSummary sg = summarise(all_generic.frames), su = summarise(all_user.frames);
  const double n = double(faces.size());
  std::printf("per_user faces=%zu nme_ratio=%.3f expr_mae_ratio=%.3f rot_err_ratio=%.3f nme_generic=%.2f%% nme_user=%.2f%% "
              "expr_mae_generic=%.4f expr_mae_user=%.4f rot_err_generic_deg=%.2f rot_err_user_deg=%.2f fit_s=%.1f "
              "set_s=%.1f train_s=%.1f\n",
              faces.size(), su.nme_mean / sg.nme_mean, su.expr_mae / sg.expr_mae, su.rot_mean / sg.rot_mean, sg.nme_mean,
              su.nme_mean, sg.expr_mae, su.expr_mae, sg.rot_mean, su.rot_mean, fit_s / n, set_s / n, train_s / n);
  return 0;
}

}  // namespace facet::tracker::tools
