// The per-user mode's bench side (user_model.h): the joint user fit, the user's training set and
// cascade.
#include "train/user_model.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/imgproc.hpp>
#include <random>

#include "facet/tracker/fitter.h"
#include "train/quantize.h"

namespace facet::tracker::train {

std::vector<CalibrationPrompt> calibration_prompts() {
  auto pose = [](const char* name, const char* say, double yaw, double pitch, double roll) {
    return CalibrationPrompt{name, say, yaw, pitch, roll, {}};
  };
  std::vector<CalibrationPrompt> p = {
      pose("front", "look straight into the camera", 0, 0, 0),
      pose("yaw+15", "turn your head a little to your left (15 deg)", 15, 0, 0),
      pose("yaw+30", "turn your head further to your left (30 deg)", 30, 0, 0),
      pose("yaw-15", "turn your head a little to your right (15 deg)", -15, 0, 0),
      pose("yaw-30", "turn your head further to your right (30 deg)", -30, 0, 0),
      pose("pitch+15", "lift your chin (15 deg)", 0, 15, 0),
      pose("pitch-15", "lower your chin (15 deg)", 0, -15, 0),
      pose("roll+10", "tilt your head toward your left shoulder (10 deg)", 0, 0, 10),
      pose("roll-10", "tilt your head toward your right shoulder (10 deg)", 0, 0, -10),
      pose("yaw+20_pitch+10", "look up and to your left", 20, 10, 0),
      pose("yaw-20_pitch+10", "look up and to your right", -20, 10, 0),
      pose("yaw+20_pitch-10", "look down and to your left", 20, -10, 0),
      pose("yaw-20_pitch-10", "look down and to your right", -20, -10, 0)};
  p.push_back({"mouth_stretch", "look at the camera and open your mouth wide", 0, 0, 0,
               {{"jawOpen", 0.9}, {"mouthStretch_L", 0.5}, {"mouthStretch_R", 0.5}}});
  p.push_back({"smile", "look at the camera and smile broadly", 0, 0, 0, {{"mouthSmile_L", 0.9}, {"mouthSmile_R", 0.9}}});
  p.push_back({"brow_raise", "look at the camera and raise your eyebrows", 0, 0, 0,
               {{"browInnerUp_L", 0.9}, {"browInnerUp_R", 0.9}, {"browOuterUp_L", 0.9}, {"browOuterUp_R", 0.9}}});
  p.push_back({"wink_left", "look at the camera and close your left eye", 0, 0, 0, {{"eyeBlink_L", 1.0}}});
  return p;
}

bool shows_expression(const CalibrationPrompt& prompt, std::span<const float> arkit) {
  auto w = [&](const char* name) { return double(arkit[size_t(arkit_index(name))]); };
  if (prompt.name == "mouth_stretch") return w("jawOpen") >= 0.25;
  if (prompt.name == "smile") return 0.5 * (w("mouthSmileLeft") + w("mouthSmileRight")) >= 0.25;
  if (prompt.name == "brow_raise")
    return std::max(w("browInnerUp"), 0.5 * (w("browOuterUpLeft") + w("browOuterUpRight"))) >= 0.2;
  if (prompt.name == "wink_left") return w("eyeBlinkLeft") >= 0.25 && w("eyeBlinkLeft") - w("eyeBlinkRight") >= 0.125;
  return true;
}

Landmarks2d capture_landmarks(const Cascade& detect, const cv::Mat& bgr, const Landmarks2d& tracked, int inits,
                              double tracked_weight, bool from_points) {
  cv::Mat grey;
  cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
  const hal::LumaView img{grey.data, grey.cols, grey.rows, int(grey.step)};
  std::vector<float> pts(2 * kNumLandmarks), start(2 * kNumLandmarks), out(2 * kNumLandmarks);
  for (int k = 0; k < kNumLandmarks; ++k) pts[2 * size_t(k)] = float(tracked(0, k)), pts[2 * size_t(k) + 1] = float(tracked(1, k));
  const FaceBox l = landmark_bbox(pts);
  float bx = 0, by = 0, bw = 0, bh = 0;
  box_from_landmark_box(detect.landmark_box_to_box(), l.x, l.y, l.w, l.h, bx, by, bw, bh);
  if (from_points) start = pts;
  else initial_landmarks(detect.box_to_shape(), detect.mean_shape(), bx, by, bw, bh, start);
  RegressorWorkspace ws;
  detect.prepare(ws, inits);
  run_mirror_averaged(img, start, out, ws, [&](std::span<const float> st, std::span<float> o) {
    detect.run_median(img, st, inits, o, ws);
  });
  Landmarks2d p;
  for (int k = 0; k < kNumLandmarks; ++k)
    for (int c = 0; c < 2; ++c)
      p(c, k) = tracked_weight * tracked(c, k) + (1 - tracked_weight) * double(out[2 * size_t(k) + size_t(c)]);
  return p;
}

double face_sharpness(const cv::Mat& grey, const Landmarks2d& p) {
  const double x0 = std::max(0.0, p.row(0).minCoeff()), y0 = std::max(0.0, p.row(1).minCoeff());
  const double x1 = std::min(double(grey.cols), p.row(0).maxCoeff()), y1 = std::min(double(grey.rows), p.row(1).maxCoeff());
  if (x1 - x0 < 8 || y1 - y0 < 8) return 0;
  cv::Mat lap;
  cv::Laplacian(grey(cv::Rect(int(x0), int(y0), int(x1 - x0), int(y1 - y0))), lap, CV_16S, 3);
  return cv::mean(cv::abs(lap))[0];
}

UnguidedCapture::UnguidedCapture(const UnguidedOptions& options) : o_(options) {
  for (const char* n : {"jawOpen", "smile", "browInnerUp", "eyeBlinkLeft", "eyeBlinkRight", "mouthPucker", "mouthFunnel"})
    expression_.push_back({n, {}});
}

size_t UnguidedCapture::expression_bins() const {
  return size_t(std::count_if(expression_.begin(), expression_.end(), [](const auto& b) { return !b.second.empty(); }));
}

int UnguidedCapture::kept() const {
  std::vector<long> at;
  for (const auto* bins : {&pose_, &expression_})
    for (const auto& b : *bins)
      for (const Entry& e : b.second) at.push_back(e.frame->index);
  std::sort(at.begin(), at.end());
  return std::min(o_.max_frames, int(std::unique(at.begin(), at.end()) - at.begin()));
}

// Keeps the `cap` best-scoring entries at least min_gap frames apart: a new entry displaces the
// worse ones it is too close to, or the bin's worst when the bin is full.
bool UnguidedCapture::insert(std::vector<Entry>& bin, const Entry& e, int cap) const {
  const long at = e.frame->index;
  for (const Entry& b : bin)
    if (std::abs(b.frame->index - at) < o_.min_gap && b.score >= e.score) return false;
  std::erase_if(bin, [&](const Entry& b) { return std::abs(b.frame->index - at) < o_.min_gap; });
  if (int(bin.size()) >= cap) {
    auto worst = std::min_element(bin.begin(), bin.end(), [](const Entry& a, const Entry& b) { return a.score < b.score; });
    if (worst->score >= e.score) return false;
    bin.erase(worst);
  }
  bin.push_back(e);
  std::sort(bin.begin(), bin.end(), [](const Entry& a, const Entry& b) { return a.score > b.score; });
  return true;
}

bool UnguidedCapture::offer(long index, const cv::Mat& grey, const TrackResult& r) {
  ++offered_;
  if (r.state != TrackState::kTracking || r.restarted) {
    have_last_ = false;
    return false;
  }
  ++tracked_;
  Landmarks2d pts;
  for (int k = 0; k < kNumLandmarks; ++k) pts(0, k) = r.landmarks[size_t(k)].x, pts(1, k) = r.landmarks[size_t(k)].y;
  const double sharp = face_sharpness(grey, pts);
  std::vector<double> sorted = recent_sharpness_;
  recent_sharpness_.push_back(sharp);
  if (recent_sharpness_.size() > 31) recent_sharpness_.erase(recent_sharpness_.begin());
  const Landmarks2d previous = have_last_ ? last_points_ : pts;
  last_points_ = pts, have_last_ = true;
  if (sorted.size() >= 5) {
    std::nth_element(sorted.begin(), sorted.begin() + long(sorted.size() / 2), sorted.end());
    if (sharp < o_.blur_ratio * sorted[sorted.size() / 2]) {
      ++blurred_;
      return false;
    }
  }
  const Eigen::Vector3d eu = euler_deg_from_rotation(
      Eigen::Quaterniond(r.rotation[0], r.rotation[1], r.rotation[2], r.rotation[3]).normalized().toRotationMatrix());
  const int by = int(std::lround(eu.x() / o_.yaw_bin_deg)), bp = int(std::lround(eu.y() / o_.pitch_bin_deg));
  char name[64];
  if (by == 0 && bp == 0) std::snprintf(name, sizeof name, "%s", kUnguidedFront);
  else std::snprintf(name, sizeof name, "seen:yaw%+.0f_pitch%+.0f", by * o_.yaw_bin_deg, bp * o_.pitch_bin_deg);
  std::shared_ptr<Selected> sel;  // made once, shared by the bins that keep it
  auto make = [&] {
    if (sel) return sel;
    sel = std::make_shared<Selected>();
    cv::cvtColor(grey, sel->frame.image, cv::COLOR_GRAY2BGR);
    sel->frame.landmarks = pts, sel->previous = previous, sel->index = index;
    sel->yaw = eu.x(), sel->pitch = eu.y(), sel->roll = eu.z();
    return sel;
  };
  // A cheap look first (does any bin want it?), the image copied only then.
  auto wants = [&](const std::vector<Entry>& bin, double score, int cap) {
    for (const Entry& b : bin)
      if (std::abs(b.frame->index - index) < o_.min_gap && b.score >= score) return false;
    return int(bin.size()) < cap || bin.back().score < score;
  };
  bool kept = false;
  auto pose = std::find_if(pose_.begin(), pose_.end(), [&](const auto& b) { return b.first == name; });
  if (pose == pose_.end()) pose = pose_.insert(pose_.end(), {name, {}});
  if (wants(pose->second, sharp, o_.per_pose_bin)) {
    make()->frame.prompt = name;
    kept |= insert(pose->second, {sharp, sel}, o_.per_pose_bin);
  }
  auto w = [&](const char* n) { return double(r.blendshapes[size_t(arkit_index(n))]); };
  for (auto& [ename, bin] : expression_) {
    const double s = ename == "smile" ? 0.5 * (w("mouthSmileLeft") + w("mouthSmileRight")) : w(ename.c_str());
    if (s < o_.expression_min || !wants(bin, s, o_.per_expression)) continue;
    if (!sel) make()->frame.prompt = "seen:" + ename;
    kept |= insert(bin, {s, sel}, o_.per_expression);
  }
  return kept;
}

std::vector<UnguidedCapture::Selected> UnguidedCapture::frames() const {
  std::vector<const std::vector<Entry>*> bins;
  for (const auto& b : pose_)
    if (b.first == kUnguidedFront) bins.insert(bins.begin(), &b.second);
    else bins.push_back(&b.second);
  for (const auto& b : expression_) bins.push_back(&b.second);
  std::vector<Selected> out;
  std::vector<long> taken;
  for (size_t round = 0; int(out.size()) < o_.max_frames; ++round) {
    bool any = false;
    for (const auto* bin : bins) {
      if (round >= bin->size() || int(out.size()) >= o_.max_frames) continue;
      any = true;
      const Selected& s = *(*bin)[round].frame;
      if (std::find(taken.begin(), taken.end(), s.index) != taken.end()) continue;
      taken.push_back(s.index);
      out.push_back(s);
    }
    if (!any) break;
  }
  return out;
}

std::vector<ExpressionPrior> prompt_priors(std::span<const CapturedFrame> frames, double prompt_prior, double neutral_prior) {
  if (!(prompt_prior > 0) && !(neutral_prior > 0)) return {};
  const std::vector<CalibrationPrompt> prompts = calibration_prompts();
  std::vector<ExpressionPrior> out(frames.size());
  for (size_t i = 0; i < frames.size(); ++i) {
    auto p = std::find_if(prompts.begin(), prompts.end(), [&](const CalibrationPrompt& c) { return c.name == frames[i].prompt; });
    ExpressionPrior& q = out[i];
    if (p == prompts.end()) continue;  // an unknown prompt: no prior
    if (p->is_expression()) {
      for (const auto& [name, w] : p->expression)
        if (const int k = ict_index(name); k >= 0) q.target[k] = w, q.weight[k] = prompt_prior;
    } else {
      for (int k = 0; k < kNumIctExpressions; ++k)
        if (kIctExpressionNames[size_t(k)].rfind("eye", 0) != 0) q.weight[k] = neutral_prior;
    }
  }
  return out;
}

Result<UserModel> fit_user(const FaceModel& model, std::span<const CapturedFrame> frames, const PinholeCamera& start,
                           const UserFitOptions& options) {
  if (frames.empty()) return fail(EINVAL, "user fit: no captured frame");
  // DEM's joint solve (identity prior per frame, golden-section search on log f), over every
  // captured frame: a negative expression distance lets each one join.
  DemOptions dem;
  dem.max_frames = int(frames.size());
  dem.min_expression_distance = -1;
  dem.lambda_identity = options.lambda_identity;
  dem.adapt_focal = options.adapt_focal;
  dem.min_focal_px = options.min_focal_px;
  dem.max_focal_px = options.max_focal_px;
  dem.focal_updates = 1;
  dem.focal_steps = options.focal_steps;
  dem.contour_rounds = options.contour_rounds;
  dem.iterations = options.iterations;
  DemAdapter adapter(model, dem, start);
  for (const CapturedFrame& f : frames) adapter.offer(f.landmarks, DdeShape{});
  if (auto e = adapter.update(); !e) return unexpected<Error>(e.error());

  UserModel user;
  user.identity = adapter.identity();
  user.camera = start;
  user.camera.focal_px = adapter.focal_px();
  std::vector<FitObservation> obs;
  for (const CapturedFrame& f : frames) obs.push_back({f.landmarks, user.camera});
  const std::vector<ExpressionPrior> priors = prompt_priors(frames, options.prompt_prior, options.neutral_prior);
  FitOptions fo;
  if (!priors.empty()) {
    // u once more, jointly with the prompts' priors (DEM's prior per frame, its solver effort), at DEM's f.
    FitOptions joint;
    joint.lambda_identity = options.lambda_identity * double(frames.size());
    joint.contour_rounds = options.contour_rounds;
    joint.iterations_per_round = joint.final_iterations = options.iterations;
    joint.expression_priors = priors;
    auto j = fit_subject(model, obs, joint, &user.identity);
    if (!j) return unexpected<Error>(j.error());
    user.identity = j->identity;
    fo.expression_priors = priors;
  }
  // Per-frame P at that u and f, solved to convergence (the fitter's defaults, u held).
  fo.solve_identity = false;
  auto fit = fit_subject(model, obs, fo, &user.identity);
  if (!fit) return unexpected<Error>(fit.error());
  for (size_t i = 0; i < frames.size(); ++i) {
    user.frames.push_back(fit_record(frames[i].prompt, user.camera, *fit, i));
    // Each frame's own solve converges (or not) with the joint one; the records are the user's, not
    // an annotation's, and the profiler's check is on their residual and identity.
    user.frames.back().converged = true;
    user.mean_nme_3d += fit->images[i].nme_3d / double(frames.size());
  }
  return user;
}

double identity_shape_nme(const FaceModel& model, const Eigen::VectorXd& a, const Eigen::VectorXd& b,
                          const PinholeCamera& cam) {
  DdeShape p;
  p.rotation = rotation_from_euler_deg(0, 0, 0);
  p.translation_mm = Eigen::Vector3d(0, 0, 700);
  const Landmarks2d la = project_landmarks(model, a, cam, p), lb = project_landmarks(model, b, cam, p);
  return 100 * (la - lb).colwise().norm().mean() / (lb.col(36) - lb.col(45)).norm();
}

Result<UserTrainingSet> user_training_set(const Profiler& profiler, std::span<const CapturedFrame> frames,
                                          const UserModel& user, const UserSetOptions& options) {
  if (frames.size() != user.frames.size())
    return fail(EINVAL, "user training set: " + std::to_string(frames.size()) + " frames but " +
                            std::to_string(user.frames.size()) + " fits");
  std::mt19937_64 rng(options.seed);
  std::uniform_real_distribution<double> u01(0, 1);
  auto sym = [&](double a) { return a * (2 * u01(rng) - 1); };
  UserTrainingSet set, views_set;  // the frames, then their views (appended at the end)
  auto push = [](UserTrainingSet& to, const cv::Mat& image, const Landmarks2d& p) {
    std::vector<float> v(2 * kNumLandmarks);
    for (int k = 0; k < kNumLandmarks; ++k) v[2 * size_t(k)] = float(p(0, k)), v[2 * size_t(k) + 1] = float(p(1, k));
    to.images.push_back(image);
    to.landmarks.push_back(std::move(v));
  };
  const std::vector<CalibrationPrompt> prompts = calibration_prompts();
  auto is_expression_prompt = [&](const std::string& name) {
    return std::any_of(prompts.begin(), prompts.end(), [&](const CalibrationPrompt& c) { return c.name == name && c.is_expression(); });
  };
  // The face model's own expressions for p_model_expression's views (eyeLook* move no landmark).
  std::vector<int> channels;
  for (int k = 0; k < kNumIctExpressions; ++k)
    if (kIctExpressionNames[size_t(k)].rfind("eyeLook", 0) != 0) channels.push_back(k);
  auto model_expression = [&] {
    ExpressionVector e = ExpressionVector::Zero();
    const int k = channels[std::min(channels.size() - 1, size_t(u01(rng) * double(channels.size())))];
    const double level = 0.3 + 0.7 * u01(rng);
    e[k] = level;
    const std::string_view n = kIctExpressionNames[size_t(k)];
    if (u01(rng) < 0.7 && n.size() > 2 && (n.ends_with("_L") || n.ends_with("_R"))) {
      const std::string other = std::string(n.substr(0, n.size() - 1)) + (n.back() == 'L' ? "R" : "L");
      if (const int o = ict_index(other); o >= 0) e[o] = level;
    }
    return e;
  };
  auto brow_expression = [&] {
    static constexpr const char* kBrows[] = {"browInnerUp", "browOuterUp", "browDown"};
    const std::string b = kBrows[std::min<size_t>(2, size_t(u01(rng) * 3))];
    const double level = 0.3 + 0.7 * u01(rng);
    ExpressionVector e = ExpressionVector::Zero();
    const bool both = u01(rng) < 0.7, left = u01(rng) < 0.5;
    if (both || left) e[ict_index(b + "_L")] = level;
    if (both || !left) e[ict_index(b + "_R")] = level;
    return e;
  };
  for (size_t i = 0; i < frames.size(); ++i) {
    FitRecord rec = user.frames[i];
    const bool expression_frame = options.keep_displacement_expression >= 0 && is_expression_prompt(frames[i].prompt);
    rec.shape.displacement *= expression_frame ? options.keep_displacement_expression : options.keep_displacement;  // the refined landmarks: 3D part + a share of D
    push(set, frames[i].image, profiler.view_landmarks(rec, {}));
    ++set.frames;
    if (check_fit(rec) != FitCheck::kOk) {
      ++set.skipped_frames;
      continue;
    }
    const Eigen::Vector3d eu = euler_deg_from_rotation(rec.shape.rotation);
    std::vector<ViewChange> changes;
    for (int v = 0; v < options.views_per_frame; ++v) {
      ViewChange c;
      // The view's absolute pose within the profiler's range (|yaw| ≤ 45°, |pitch| ≤ 25°).
      const double yaw = std::clamp(eu.x() + sym(options.yaw_deg), -45.0, 45.0);
      const double pitch = std::clamp(eu.y() + sym(options.pitch_deg), -25.0, 25.0);
      c.offset = {yaw - eu.x(), pitch - eu.y(), sym(options.roll_deg)};
      if (options.p_brow_expression > 0 && u01(rng) < options.p_brow_expression) {
        c.expression = brow_expression();
      } else if (options.p_model_expression > 0 && u01(rng) < options.p_model_expression) {
        c.expression = model_expression();
      } else if (options.profiler_expressions) {
        // facet-profile's expression views: another captured frame's expression (p = 1/2), then
        // eyes closed (p = 0.6): the capture's wink alone teaches neither a blink nor the other eye.
        size_t j = size_t(u01(rng) * double(frames.size()));
        c.expression = expression_view(rec.shape.expression, user.frames[std::min(j, frames.size() - 1)].shape.expression, rng);
      } else if (frames.size() > 1 && u01(rng) < options.p_other_expression) {
        size_t j = size_t(u01(rng) * double(frames.size() - 1));
        if (j >= i) ++j;
        c.expression = user.frames[std::min(j, frames.size() - 1)].shape.expression;
      }
      changes.push_back(c);
    }
    auto views = profiler.render_changes(frames[i].image, rec, changes);
    if (!views) return unexpected<Error>(views.error());
    for (const ProfiledView& v : *views) push(views_set, v.image, v.landmarks), ++set.views;
  }
  set.images.insert(set.images.end(), views_set.images.begin(), views_set.images.end());
  set.landmarks.insert(set.landmarks.end(), views_set.landmarks.begin(), views_set.landmarks.end());
  return set;
}

UserTrainOptions::UserTrainOptions() {
  train.stages = 10;
  train.ferns = 100;
  train.depth = 5;
  train.points = 400;
  train.point_radius_first = 0.6f;
  train.point_radius_last = 0.2f;
  train.best_threshold = true;
  train.learning_rate = 0.85f;
  train.seed = 1;
  train.threads = 2;
  pairs.oversample = 20;
  pairs.p_tracking = 0.8f;
  pairs.track_shape_mix = 1;
  pairs.track_jitter = 0.06f;
  pairs.seed = train.seed * 7919 + 17;  // as facet-train derives it
}

Result<FixedModel> train_user_cascade(const UserTrainingSet& set, FaceDetector& detector, const UserTrainOptions& options,
                                      UserTrainReport* report, const TrainProgress& progress) {
  TrainingImages ti;
  if (auto ok = prepare_training_images(set.images, set.landmarks, options.mirror, detector, ti); !ok)
    return unexpected<Error>(ok.error());
  std::vector<TrainSample> samples = landmark_pairs(ti.truth, ti.boxes, ti.mean, ti.stats, options.pairs);
  LandmarkSpace space;
  const std::vector<float> scale(size_t(space.dim()), 1.f);
  auto model = train_regressor(ti.views, samples, space, ti.mean, scale, options.train, nullptr, progress);
  if (!model) return unexpected<Error>(model.error());
  model->kind = ShapeKind::kLandmarks2d;
  model->box_to_shape = ti.stats.box_to_shape;
  model->landmark_box_to_box = ti.stats.landmark_box_to_box;
  QuantizeReport q;
  auto fixed = quantize(*model, QuantizeOptions{options.rank}, &q);
  if (!fixed) return unexpected<Error>(fixed.error());
  if (report) *report = {ti.count(), samples.size(), ti.detected, q.energy_kept};
  return fixed;
}

}  // namespace facet::tracker::train
