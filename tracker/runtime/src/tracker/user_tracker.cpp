// The per-user mode's run-time tracker (user_tracker.h): two Trackers and the recognition between them.
#include "facet/tracker/user_tracker.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "facet/tracker/cascade.h"
#include "facet/tracker/fixed_regressor.h"
#include "facet/tracker/refit.h"
#include "facet/tracker/tracker_tuning.h"

namespace facet::tracker {

const char* to_string(ActiveModel m) {
  switch (m) {
    case ActiveModel::kProbation: return "probation";
    case ActiveModel::kUser: return "user";
    case ActiveModel::kGeneric: return "generic";
  }
  return "?";
}

namespace {

class SwitchingTracker final : public UserTracker {
 public:
  SwitchingTracker(std::unique_ptr<Tracker> user, std::unique_ptr<Tracker> generic, const UserSwitchOptions& sw,
                   FaceModel model, Eigen::VectorXd identity, CameraIntrinsics camera)
      : user_(std::move(user)),
        generic_(std::move(generic)),
        sw_(sw),
        model_(std::move(model)),
        identity_(std::move(identity)),
        mean_face_(Eigen::VectorXd::Zero(identity_.size())),
        camera_(camera),
        fit_user_(model_, shipped_refit_options()),
        fit_mean_(model_, shipped_refit_options()) {}

  Result<TrackResult> track(const hal::Frame& frame) override {
    Result<TrackResult> out = fail(EINVAL, "not tracked");
    last_ = mode_;  // the model this frame's result comes from
    switch (mode_) {
      case ActiveModel::kUser:
        out = user_->track(frame);
        // A loss, or a restart from the detector (another face may be there now): recognise again.
        if (out && (out->state != TrackState::kTracking || out->restarted)) start_probation(/*reset_user=*/false);
        break;
      case ActiveModel::kGeneric:
        out = generic_->track(frame);
        if (!out) break;
        if (out->state != TrackState::kTracking || out->restarted) {
          lost_ = true;
        } else if (lost_ || (sw_.recheck_every > 0 && ++since_check_ >= sw_.recheck_every)) {
          start_probation(/*reset_user=*/true);  // a new face, or time to look again: the user model joins
        }
        break;
      case ActiveModel::kProbation: {
        auto u = user_->track(frame);
        out = generic_->track(frame);
        if (!u) return u;
        if (!out) break;
        if (out->state == TrackState::kTracking && !out->restarted) {
          // The generic model's landmarks (not biased toward the user's shape, as the user
          // cascade's are) refitted with the user's u and with the mean face, at the user's f.
          Landmarks2d p;
          for (int k = 0; k < kNumLandmarks; ++k) p(0, k) = out->landmarks[size_t(k)].x, p(1, k) = out->landmarks[size_t(k)].y;
          const PinholeCamera cam{camera_.focal_px(frame.luma.width, frame.luma.height), frame.luma.width, frame.luma.height};
          double nu = 0, nm = 0;
          fit_user_.fit(p, identity_, cam, &nu);
          fit_mean_.fit(p, mean_face_, cam, &nm);
          sum_user_ += nu, sum_generic_ += nm;
          if (++n_ >= sw_.probation_frames) decide();
        } else {
          n_ = 0, sum_user_ = sum_generic_ = 0;
          fit_user_.reset(), fit_mean_.reset();
        }
        break;
      }
    }
    if (out) out->seq = seq_++;
    return out;
  }

  void reset() override {
    user_->reset();
    generic_->reset();
    mode_ = ActiveModel::kProbation;
    n_ = 0, sum_user_ = sum_generic_ = 0;
  }

  ActiveModel active() const override { return last_; }
  uint64_t decisions() const override { return decisions_; }
  uint64_t user_decisions() const override { return user_decisions_; }
  double last_ratio() const override { return last_ratio_; }

 private:
  void start_probation(bool reset_user) {
    if (reset_user) user_->reset();
    else generic_->reset();  // from the user model after a loss: both look afresh
    mode_ = ActiveModel::kProbation;
    n_ = 0, sum_user_ = sum_generic_ = 0;
    fit_user_.reset(), fit_mean_.reset();
  }
  void decide() {
    ++decisions_;
    last_ratio_ = sum_user_ / std::max(sum_generic_, 1e-9);
    if (sum_user_ <= sw_.max_residual_ratio * sum_generic_) {
      ++user_decisions_;
      mode_ = ActiveModel::kUser;
      generic_->reset();
    } else {
      mode_ = ActiveModel::kGeneric;
      user_->reset();
    }
    lost_ = false, since_check_ = 0;
  }

  std::unique_ptr<Tracker> user_, generic_;
  UserSwitchOptions sw_;
  FaceModel model_;
  Eigen::VectorXd identity_, mean_face_;
  CameraIntrinsics camera_;
  Refitter fit_user_, fit_mean_;  // the recognition's two refits (probation frames only)
  double last_ratio_ = 0;
  ActiveModel mode_ = ActiveModel::kProbation, last_ = ActiveModel::kProbation;
  int n_ = 0, since_check_ = 0;
  double sum_user_ = 0, sum_generic_ = 0;
  bool lost_ = false;
  uint64_t seq_ = 0, decisions_ = 0, user_decisions_ = 0;

};

}  // namespace

Result<std::unique_ptr<UserTracker>> create_user_tracker(const TrackerOptions& options, const UserProfile& user,
                                                          const UserSwitchOptions& sw) {
  if (sw.probation_frames < 1) return fail(EINVAL, "user tracker: probation_frames must be >= 1");
  if (!(sw.max_residual_ratio > 0)) return fail(EINVAL, "user tracker: max_residual_ratio must be > 0");
  if (!options.fixed_point) return fail(EINVAL, "user tracker: the user cascade is fixed-point: tracker.fixed_point must be true");
  auto generic = Tracker::create(options);
  if (!generic) return unexpected<Error>(generic.error());
  const TrackerModelPaths paths = tracker_model_paths(options);
  auto detect = Cascade::load(paths.detect, true);
  if (!detect) return fail(detect.error().code, "detection cascade: " + detect.error().message);
  auto fm = FaceModel::load(paths.face_model);
  if (!fm) return unexpected<Error>(fm.error());
  FaceModel recognition_model = *fm;
  if (int(user.identity.size()) != fm->num_identity())
    return fail(EINVAL, "user identity: " + std::to_string(user.identity.size()) + " modes, the face model has " +
                            std::to_string(fm->num_identity()));
  auto cascade = parse_fixed_regressor(user.tracking_cascade, "user cascade");
  if (!cascade) return unexpected<Error>(cascade.error());
  TrackerOptions uo = options;
  if (!uo.camera.known()) {
    if (!(user.focal_px > 0) || user.width <= 0)
      return fail(EINVAL, "user camera: no focal length and the tracker's camera is unknown");
    uo.camera = CameraIntrinsics{2 * std::atan(0.5 * user.width / user.focal_px) * 180 / std::numbers::pi, 0};
  }
  TrackerTuning tuning;
  tuning.identity = Eigen::Map<const Eigen::VectorXd>(user.identity.data(), Eigen::Index(user.identity.size()));
  tuning.shape_starts = user.shape_starts;
  tuning.start_shapes = user.start_shapes;
  auto ut = create_tracker(std::move(*detect), Cascade(FixedRegressor(std::move(*cascade))), std::move(*fm), uo, tuning);
  if (!ut) return unexpected<Error>(ut.error());
  return std::unique_ptr<UserTracker>(std::make_unique<SwitchingTracker>(
      std::move(*ut), std::move(*generic), sw, std::move(recognition_model), tuning.identity, uo.camera));
}

}  // namespace facet::tracker
