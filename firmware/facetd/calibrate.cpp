// facetd --calibrate (calibrate.h).
#include "calibrate.h"

#include <sys/resource.h>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <opencv2/imgproc.hpp>

#include "facet/firmware/log.h"
#include "facet/firmware/user_file.h"
#include "facet/hal/camera.h"
#include "facet/output/pose.h"
#include "facet/tracker/cascade.h"
#include "facet/tracker/face_detector.h"
#include "facet/tracker/fixed_regressor.h"
#include "train/user_model.h"
#include "wiring.h"

namespace facet::firmware {

namespace fs = std::filesystem;
namespace trn = tracker::train;

namespace {

struct Cancelled {};

// Runs `f` on every exit of a scope.
template <class F>
struct AtExit {
  F f;
  ~AtExit() { f(); }
};

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// The process's CPU time so far (user + system, all threads), s: the budget is CPU time on
// one core, which a loaded machine's wall times do not show.
double cpu_seconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return double(u.ru_utime.tv_sec + u.ru_stime.tv_sec) + 1e-6 * double(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

tracker::Landmarks2d to_landmarks(const tracker::TrackResult& r) {
  tracker::Landmarks2d p;
  for (int k = 0; k < tracker::kNumLandmarks; ++k) p(0, k) = r.landmarks[size_t(k)].x, p(1, k) = r.landmarks[size_t(k)].y;
  return p;
}

// Mean point distance in % of the label's outer-eye distance (iBUG 36, 45).
double nme(const tracker::Landmarks2d& a, const std::vector<float>& label) {
  double sum = 0;
  for (int k = 0; k < tracker::kNumLandmarks; ++k)
    sum += std::hypot(a(0, k) - label[2 * size_t(k)], a(1, k) - label[2 * size_t(k) + 1]);
  const double eyes = std::hypot(label[72] - label[90], label[73] - label[91]);
  return 100 * sum / tracker::kNumLandmarks / std::max(eyes, 1e-6);
}

output::EulerDeg head_pose(const tracker::TrackResult& r) {
  const output::Quat q{r.rotation[0], r.rotation[1], r.rotation[2], r.rotation[3]};
  return output::to_euler_deg(output::conjugate(output::kLookingIntoCamera) * output::normalized(q));
}

struct Captured {
  trn::CapturedFrame frame;
  tracker::Landmarks2d previous;  // the last tracked frame's points before it (the check's start)
};

// Why frames were refused for one prompt.
struct PromptTally {
  int frames = 0, untracked = 0, off_pose = 0, blurred = 0, no_expression = 0, accepted = 0;
  double closest_deg = 1e9;
};

int finish(const char* status, const std::string& name, const std::string& why) {
  std::fprintf(stderr, "calibrate: %s\n", why.c_str());
  std::printf("calibrate=%s user=%s reason=\"%s\"\n", status, name.c_str(), why.c_str());
  return 1;
}

// The user tracker, logging each change of the model it runs (user / generic / probation).
class LoggedUserTracker final : public tracker::Tracker {
 public:
  LoggedUserTracker(std::unique_ptr<tracker::UserTracker> t, std::string user) : t_(std::move(t)), user_(std::move(user)) {}
  Result<tracker::TrackResult> track(const hal::Frame& frame) override {
    auto r = t_->track(frame);
    if (t_->active() != last_) {
      last_ = t_->active();
      if (last_ == tracker::ActiveModel::kProbation) FACET_LOG_INFO("user '%s': a new face: recognising it", user_.c_str());
      else
        FACET_LOG_INFO("user '%s': %s (residual ratio %.3f)", user_.c_str(),
                       last_ == tracker::ActiveModel::kUser ? "recognised: the user model" : "another face: the generic model",
                       t_->last_ratio());
    }
    return r;
  }
  void reset() override { t_->reset(); }

 private:
  std::unique_ptr<tracker::UserTracker> t_;
  std::string user_;
  tracker::ActiveModel last_ = tracker::ActiveModel::kProbation;
};

}  // namespace

nlohmann::json to_json(const CalibrationProgress& p) {
  return {{"state", p.state},         {"prompt", p.prompt},     {"instruction", p.instruction},
          {"prompt_index", p.prompt_index}, {"prompts", p.prompts}, {"accepted", p.accepted},
          {"hold", p.hold},           {"captured", p.captured}, {"progress", p.progress},
          {"watched", p.watched},     {"watch", p.watch},
          {"message", p.message},     {"finished", p.finished()}};
}

int run_calibration(const CalibrateRequest& rq, const std::atomic<bool>& cancel) {
  const auto t_start = std::chrono::steady_clock::now();
  const double cpu_start = cpu_seconds();
  CalibrationProgress prog;
  auto post = [&] {
    if (rq.on_progress) rq.on_progress(prog);
  };
  auto end = [&](const char* status, const std::string& why) {
    prog.state = status, prog.message = why;
    post();
    return finish(status, rq.name, why);
  };
  if (auto ok = check_user_name(rq.name); !ok) return end("failed", ok.error().message);
  auto cam = hal::open_camera(rq.camera_uri);
  if (!cam) return end("failed", cam.error().message);
  if (auto s = (*cam)->start(); !s) return end("failed", s.error().message);
  auto generic = tracker::Tracker::create(rq.tracker);
  if (!generic) return end("failed", "tracker: " + generic.error().message);

  // 1. The guided capture.
  const std::vector<trn::CalibrationPrompt> prompts = trn::calibration_prompts();
  std::vector<Captured> captured;
  std::vector<double> recent_sharpness;
  tracker::Landmarks2d last_points = tracker::Landmarks2d::Zero();
  bool have_last = false, source_ended = false;
  int width = 0, height = 0, total_frames = 0, prompts_done = 0;
  for (size_t pi = 0; pi < prompts.size() && !source_ended && rq.unguided_frames == 0; ++pi) {
    const trn::CalibrationPrompt& p = prompts[pi];
    const int hold = p.is_expression() ? rq.expression_hold : rq.pose_hold;
    const double tol = p.is_expression() ? rq.expression_tol_deg : rq.pose_tol_deg;
    std::fprintf(stderr, "calibrate: prompt %zu/%zu %s: %s\n", pi + 1, prompts.size(), p.name.c_str(), p.instruction.c_str());
    prog.prompt = p.name, prog.instruction = p.instruction;
    prog.prompt_index = int(pi + 1), prog.prompts = int(prompts.size());
    prog.accepted = 0, prog.hold = hold, prog.progress = double(pi) / double(prompts.size());
    post();
    PromptTally t;
    while (t.accepted < hold && t.frames < rq.prompt_frames) {
      if (cancel.load()) {
        prog.state = "cancelled", prog.message = "cancelled during the capture: nothing written";
        post();
        std::printf("calibrate=cancelled user=%s captured=%zu\n", rq.name.c_str(), captured.size());
        std::fprintf(stderr, "calibrate: cancelled: nothing written\n");
        return 1;
      }
      auto f = (*cam)->next(std::chrono::milliseconds(rq.timeout_ms));
      if (!f) {
        if (f.error().code == ETIMEDOUT || f.error().code == EBADMSG) continue;
        if (f.error().code == ENODATA) {
          source_ended = true;
          break;
        }
        return end("failed", "camera: " + f.error().message);
      }
      ++t.frames, ++total_frames;
      const hal::Frame& fr = **f;
      auto r = (*generic)->track(fr);
      if (!r) return end("failed", "tracker: " + r.error().message);
      const AtExit judged{[&] {
        if (rq.on_frame) rq.on_frame(*f, *r, prog);
      }};
      if (r->state != tracker::TrackState::kTracking) {
        ++t.untracked, have_last = false;
        continue;
      }
      const cv::Mat grey = cv::Mat(fr.luma.height, fr.luma.width, CV_8UC1, const_cast<uint8_t*>(fr.luma.data),
                                   size_t(fr.luma.stride));
      const tracker::Landmarks2d pts = to_landmarks(*r);
      const double sharp = trn::face_sharpness(grey, pts);
      std::vector<double> sorted = recent_sharpness;
      recent_sharpness.push_back(sharp);
      if (recent_sharpness.size() > 31) recent_sharpness.erase(recent_sharpness.begin());
      const tracker::Landmarks2d previous = have_last ? last_points : pts;
      last_points = pts, have_last = true;
      const output::EulerDeg e = head_pose(*r);
      // Per axis, the error beyond the tolerance (which grows with the target: the tracker reads large
      // turns short, e.g. a rendered yaw of 30 deg as ~24 on the synthetic faces).
      auto over = [&](double got, double want) { return std::abs(got - want) - std::max(tol, rq.pose_tol_share * std::abs(want)); };
      const double d = std::max({over(e.yaw, p.yaw_deg), over(e.pitch, p.pitch_deg), over(e.roll, p.roll_deg)});
      t.closest_deg = std::min(t.closest_deg, std::max({std::abs(e.yaw - p.yaw_deg), std::abs(e.pitch - p.pitch_deg),
                                                        std::abs(e.roll - p.roll_deg)}));
      if (d > 0) {
        ++t.off_pose;
        continue;
      }
      if (sorted.size() >= 5) {
        std::nth_element(sorted.begin(), sorted.begin() + long(sorted.size() / 2), sorted.end());
        if (sharp < rq.blur_ratio * sorted[sorted.size() / 2]) {
          ++t.blurred;
          continue;
        }
      }
      if (!trn::shows_expression(p, r->blendshapes)) {
        ++t.no_expression;
        continue;
      }
      cv::Mat bgr;
      cv::cvtColor(grey, bgr, cv::COLOR_GRAY2BGR);
      captured.push_back({{p.name, bgr, pts}, previous});
      width = fr.luma.width, height = fr.luma.height;
      ++t.accepted;
      prog.accepted = t.accepted, prog.captured = int(captured.size());
      post();
      std::fprintf(stderr, "calibrate:   accepted %d/%d (pose yaw %.1f pitch %.1f roll %.1f)\n", t.accepted, hold, e.yaw,
                   e.pitch, e.roll);
    }
    prompts_done += t.accepted >= hold;
    std::fprintf(stderr,
                 "calibrate: prompt %s: %s, %d/%d accepted in %d frames (untracked %d, off pose %d — closest %.1f deg, "
                 "blurred %d, no expression %d)\n",
                 p.name.c_str(), t.accepted >= hold ? "done" : source_ended ? "the source ended" : "skipped", t.accepted,
                 hold, t.frames, t.untracked, t.off_pose, t.closest_deg < 1e8 ? t.closest_deg : -1.0, t.blurred,
                 t.no_expression);
  }
  if (rq.unguided_frames > 0) {
    // The unguided capture: no prompts; frames chosen from the next unguided_frames for their poses,
    // expressions and sharpness (trn::UnguidedCapture), with the same tracked and blur checks.
    const trn::UnguidedOptions picking;
    trn::UnguidedCapture pick(picking);
    // One "prompt" for the screen and calibrate-status: watched of watch, accepted (= captured) =
    // the frames kept so far of at most hold.
    prog.prompt = "unguided", prog.instruction = "move your head and face as you like";
    prog.prompt_index = 1, prog.prompts = 1, prog.hold = picking.max_frames, prog.accepted = 0;
    prog.watch = rq.unguided_frames, prog.watched = 0;
    std::fprintf(stderr, "calibrate: unguided: watching %d frames (%s)\n", rq.unguided_frames, prog.instruction.c_str());
    post();
    while (total_frames < rq.unguided_frames && !source_ended) {
      if (cancel.load()) {
        prog.state = "cancelled", prog.message = "cancelled during the capture: nothing written";
        post();
        std::printf("calibrate=cancelled user=%s captured=0\n", rq.name.c_str());
        return 1;
      }
      auto f = (*cam)->next(std::chrono::milliseconds(rq.timeout_ms));
      if (!f) {
        if (f.error().code == ETIMEDOUT || f.error().code == EBADMSG) continue;
        if (f.error().code == ENODATA) break;
        return end("failed", "camera: " + f.error().message);
      }
      const hal::Frame& fr = **f;
      auto r = (*generic)->track(fr);
      if (!r) return end("failed", "tracker: " + r.error().message);
      const cv::Mat grey(fr.luma.height, fr.luma.width, CV_8UC1, const_cast<uint8_t*>(fr.luma.data), size_t(fr.luma.stride));
      pick.offer(total_frames++, grey, *r);
      prog.watched = total_frames, prog.accepted = prog.captured = pick.kept();
      prog.progress = double(total_frames) / rq.unguided_frames;
      if (rq.on_frame) rq.on_frame(*f, *r, prog);  // the HDMI screen (calibrate_screen.h), as for a prompt
      width = fr.luma.width, height = fr.luma.height;
      if (total_frames % std::max(1, rq.unguided_frames / 10) == 0) post();
    }
    for (trn::UnguidedCapture::Selected& s : pick.frames()) captured.push_back({std::move(s.frame), s.previous});
    prog.captured = int(captured.size());
    std::fprintf(stderr, "calibrate: unguided: %ld frames, %ld tracked, %ld blurred; %zu pose bins, %zu expressions seen\n",
                 pick.offered(), pick.tracked(), pick.blurred(), pick.pose_bins(), pick.expression_bins());
  }
  (*cam)->stop();
  std::fprintf(stderr, "calibrate: capture: %zu frames accepted, %d of %zu prompts completed, %d frames seen\n",
               captured.size(), prompts_done, prompts.size(), total_frames);
  const bool front = std::count_if(captured.begin(), captured.end(), [](const Captured& c) { return c.frame.prompt == "front" || c.frame.prompt == trn::kUnguidedFront; }) > 0;
  if (int(captured.size()) < rq.min_frames || !front)
    return end("refused",
                  "capture: " + std::to_string(captured.size()) + " frames accepted (at least " +
                      std::to_string(rq.min_frames) + " and the front prompt are needed)");

  // 2. The user model, training set and cascade, on this machine.
  try {
    auto check_cancel = [&] {
      if (cancel.load()) throw Cancelled{};
    };
    const tracker::TrackerModelPaths paths = tracker::tracker_model_paths(rq.tracker);
    auto model = tracker::FaceModel::load(paths.face_model);
    if (!model) return end("failed", model.error().message);
    auto detect = tracker::Cascade::load(paths.detect, true);
    if (!detect) return end("failed", "detection cascade: " + detect.error().message);
    auto generic_track = tracker::Cascade::load(paths.tracking.empty() ? paths.detect : paths.tracking, true);
    if (!generic_track) return end("failed", "tracking cascade: " + generic_track.error().message);
    auto t0 = std::chrono::steady_clock::now();
    double cpu0 = cpu_seconds();
    const double capture_cpu_s = cpu0 - cpu_start;  // with the start-up (models, camera)
    auto cpu_since = [&] {
      const double now = cpu_seconds(), d = now - cpu0;
      cpu0 = now;
      return d;
    };
    std::vector<trn::CapturedFrame> frames;
    auto step = [&](const char* state, double done) {
      prog.state = state, prog.progress = done;
      post();
    };
    for (Captured& c : captured) {
      step("looking", double(frames.size()) / double(captured.size()));
      c.frame.landmarks = trn::capture_landmarks(*detect, c.frame.image, c.frame.landmarks, 9, 0.5);
      frames.push_back(c.frame);
      check_cancel();
    }
    step("fitting", 0);
    const double look_s = seconds_since(t0), look_cpu_s = cpu_since();
    t0 = std::chrono::steady_clock::now();
    const bool known = rq.tracker.camera.known();
    const tracker::PinholeCamera start{known ? rq.tracker.camera.focal_px(width, height) : 1.2 * std::max(width, height),
                                       width, height};
    trn::UserFitOptions fo;
    fo.adapt_focal = !known;
    std::fprintf(stderr, "calibrate: fitting the user model to %zu frames%s...\n", frames.size(),
                 known ? " (camera known)" : " (and the camera's f)");
    auto user = trn::fit_user(*model, frames, start, fo);
    if (!user) return end("failed", "user fit: " + user.error().message);
    const double fit_s = seconds_since(t0), fit_cpu_s = cpu_since();
    std::fprintf(stderr, "calibrate: user fit: residual %.2f%%, f %.0f px (%.1f s)\n", user->mean_nme_3d,
                 user->camera.focal_px, fit_s);
    check_cancel();

    // Every 5th captured frame is held out for the check.
    std::vector<trn::CapturedFrame> train_frames, check_frames;
    trn::UserModel train_user = *user, check_user = *user;
    train_user.frames.clear(), check_user.frames.clear();
    std::vector<size_t> check_index;
    for (size_t i = 0; i < frames.size(); ++i) {
      const bool held = i % 5 == 4;
      (held ? check_frames : train_frames).push_back(frames[i]);
      (held ? check_user : train_user).frames.push_back(user->frames[i]);
      if (held) check_index.push_back(i);
    }
    t0 = std::chrono::steady_clock::now();
    trn::Profiler profiler(*model);
    auto set = trn::user_training_set(profiler, train_frames, train_user);
    if (!set) return end("failed", "training set: " + set.error().message);
    trn::UserSetOptions label_only;
    label_only.views_per_frame = 0;
    auto labels = trn::user_training_set(profiler, check_frames, check_user, label_only);
    if (!labels) return end("failed", "check labels: " + labels.error().message);
    const double set_s = seconds_since(t0), set_cpu_s = cpu_since();
    check_cancel();
    auto detector = tracker::FaceDetector::create();
    if (!detector) return end("failed", detector.error().message);
    trn::UserTrainOptions to;
    to.train.threads = rq.threads;
    const int total_ferns = to.train.stages * to.train.ferns;
    int last_pct = -1, last_posted = -1;
    step("training", 0);
    std::fprintf(stderr, "calibrate: training the user cascade on %zu images (%d stages x %d ferns, %d threads)...\n",
                 set->images.size(), to.train.stages, to.train.ferns, to.train.threads);
    t0 = std::chrono::steady_clock::now();
    trn::UserTrainReport rep;
    auto cascade = trn::train_user_cascade(*set, *detector, to, &rep, [&](int stage, int fern) {
      check_cancel();  // on the training's calling thread, between ferns: unwinds cleanly
      const int pct = 100 * (stage * to.train.ferns + fern + 1) / total_ferns;
      if (pct != last_posted) step("training", pct / 100.0), last_posted = pct;
      if (pct / 10 != last_pct / 10) {
        std::fprintf(stderr, "calibrate:   training %d%% (%.0f s)\n", pct, seconds_since(t0));
        last_pct = pct;
      }
    });
    if (!cascade) return end("failed", "training: " + cascade.error().message);
    const double train_s = seconds_since(t0), train_cpu_s = cpu_since();

    // 3. The check on the held-out frames.
    step("checking", 0);
    const tracker::Cascade user_cascade{tracker::FixedRegressor(*cascade)};
    double nme_user = 0, nme_generic = 0;
    for (size_t j = 0; j < check_frames.size(); ++j) {
      const Captured& c = captured[check_index[j]];
      nme_user += nme(trn::capture_landmarks(user_cascade, c.frame.image, c.previous, 1, 0, true), labels->landmarks[j]);
      nme_generic += nme(trn::capture_landmarks(*generic_track, c.frame.image, c.previous, 1, 0, true), labels->landmarks[j]);
    }
    nme_user /= double(std::max<size_t>(1, check_frames.size()));
    nme_generic /= double(std::max<size_t>(1, check_frames.size()));
    std::fprintf(stderr, "calibrate: check on %zu held-out frames: NME user %.2f%%, generic %.2f%%; fit residual %.2f%%\n",
                 check_frames.size(), nme_user, nme_generic, user->mean_nme_3d);
    const std::string figures = " captured=" + std::to_string(captured.size()) + " fit_residual=" +
                                std::to_string(user->mean_nme_3d) + " check_nme_user=" + std::to_string(nme_user) +
                                " check_nme_generic=" + std::to_string(nme_generic);
    if (user->mean_nme_3d > rq.max_fit_residual || !(nme_user <= nme_generic)) {
      prog.state = "refused";
      prog.message = user->mean_nme_3d > rq.max_fit_residual ? "the fit residual is above the limit"
                                                             : "the user cascade is not closer than the generic one";
      post();
      std::printf("calibrate=refused user=%s%s\n", rq.name.c_str(), figures.c_str());
      std::fprintf(stderr, "calibrate: refused: %s; nothing written\n",
                   user->mean_nme_3d > rq.max_fit_residual ? "the fit residual is above the limit"
                                                           : "the user cascade is not closer than the generic one");
      return 1;
    }
    check_cancel();

    // 4. The user file, atomically.
    std::error_code ec;
    fs::create_directories(rq.users_dir, ec);
    if (auto v = tracker::validate(*cascade); !v)
      return end("failed", "fixed regressor: " + v.error().message);
    UserFile uf;
    uf.cascade = tracker::serialize(*cascade);  // the .qmodel image, in memory
    uf.start_shapes = set->landmarks;  // the training shapes: the 2013 runtime's starts
    uf.name = rq.name;
    uf.identity.assign(user->identity.data(), user->identity.data() + user->identity.size());
    uf.focal_px = user->camera.focal_px;
    uf.width = uint32_t(width), uf.height = uint32_t(height);
    uf.created_unix_s = int64_t(std::time(nullptr));
    uf.captured_frames = uint32_t(captured.size());
    uf.fit_residual_pct = user->mean_nme_3d, uf.check_nme_user_pct = nme_user, uf.check_nme_generic_pct = nme_generic;
    check_cancel();
    if (auto s = save_user_file(rq.users_dir, uf); !s) return end("failed", s.error().message);
    const std::string path = user_file_path(rq.users_dir, rq.name);
    std::fprintf(stderr, "calibrate: wrote %s (%zu bytes); select it with the config's \"user\": \"%s\"\n", path.c_str(),
                 size_t(fs::file_size(path, ec)), rq.name.c_str());
    prog.state = "ok", prog.progress = 1, prog.message = path;
    post();
    std::printf("calibrate=ok user=%s file=%s bytes=%zu%s train_images=%zu pairs=%zu look_s=%.1f fit_s=%.1f set_s=%.1f "
                "train_s=%.1f total_s=%.1f capture_cpu_s=%.1f look_cpu_s=%.1f fit_cpu_s=%.1f set_cpu_s=%.1f train_cpu_s=%.1f cpu_s=%.1f\n",
                rq.name.c_str(), path.c_str(), size_t(fs::file_size(path, ec)), figures.c_str(), rep.images, rep.pairs,
                look_s, fit_s, set_s, train_s, seconds_since(t_start), capture_cpu_s, look_cpu_s, fit_cpu_s, set_cpu_s,
                train_cpu_s, cpu_seconds() - cpu_start);
    return 0;
  } catch (const Cancelled&) {
    prog.state = "cancelled", prog.message = "cancelled: nothing written";
    post();
    std::printf("calibrate=cancelled user=%s captured=%zu\n", rq.name.c_str(), captured.size());
    std::fprintf(stderr, "calibrate: cancelled: nothing written\n");
    return 1;
  }
}

std::string users_dir(const BoardProfile& board, const std::string& override_dir) {
  if (!override_dir.empty()) return override_dir;
  if (!board.user_config.empty()) return (fs::path(board.user_config).parent_path() / "users").string();
  return board.root + "/build/users";
}

int list_users_command(const std::string& dir, const std::string& selected) {
  const auto users = list_users(dir);
  int bad = 0;
  for (const UserEntry& u : users) {
    std::printf("%s %s %llu bytes %s%s\n", u.name == selected ? "*" : " ", u.name.c_str(), (unsigned long long)u.bytes,
                u.problem.empty() ? "ok" : "refused: ", u.problem.c_str());
    bad += !u.problem.empty();
  }
  std::printf("users=%zu refused=%d selected=%s dir=%s\n", users.size(), bad, selected.empty() ? "-" : selected.c_str(),
              dir.c_str());
  return 0;
}

int delete_user_command(const std::string& dir, const std::string& name) {
  auto r = delete_user(dir, name);
  if (!r) {
    std::fprintf(stderr, "facetd: %s\n", r.error().message.c_str());
    std::printf("delete_user=failed user=%s\n", name.c_str());
    return 1;
  }
  std::printf("delete_user=ok user=%s dir=%s\n", name.c_str(), dir.c_str());
  return 0;
}

Result<std::unique_ptr<tracker::Tracker>> make_run_tracker(const TrackerConfig& config, const std::string& user,
                                                           const std::string& dir) {
  if (user.empty()) return make_tracker(config);
  auto file = load_user_file(user_file_path(dir, user));
  if (!file) {
    FACET_LOG_WARN("user '%s': %s; running the generic model", user.c_str(), file.error().message.c_str());
    return make_tracker(config);
  }
  tracker::UserProfile profile;
  profile.identity = file->identity;
  profile.focal_px = file->focal_px;
  profile.width = int(file->width), profile.height = int(file->height);
  profile.tracking_cascade = std::move(file->cascade);
  profile.start_shapes = std::move(file->start_shapes);
  auto t = tracker::create_user_tracker(config, profile);
  if (!t) {
    FACET_LOG_WARN("user '%s': %s; running the generic model", user.c_str(), t.error().message.c_str());
    return make_tracker(config);
  }
  FACET_LOG_INFO("user '%s': the user model (calibrated from %u frames), the generic one for anyone else", user.c_str(),
                 file->captured_frames);
  return std::unique_ptr<tracker::Tracker>(std::make_unique<LoggedUserTracker>(std::move(*t), user));
}

}  // namespace facet::firmware
