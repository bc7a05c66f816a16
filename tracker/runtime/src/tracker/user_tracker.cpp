// The per-user mode's run-time tracker (user_tracker.h): two Trackers and the recognition between them.
#include "facet/tracker/user_tracker.h"

#include <cmath>
#include <numbers>

#include "facet/tracker/cascade.h"
#include "facet/tracker/fixed_regressor.h"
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
  SwitchingTracker(std::unique_ptr<Tracker> user, std::unique_ptr<Tracker> generic, const UserSwitchOptions& sw)
      : user_(std::move(user)), generic_(std::move(generic)), sw_(sw) {}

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
        if (u->state == TrackState::kTracking && out->state == TrackState::kTracking) {
          sum_user_ += u->fit_residual, sum_generic_ += out->fit_residual;
          if (++n_ >= sw_.probation_frames) decide();
        } else {
          n_ = 0, sum_user_ = sum_generic_ = 0;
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

 private:
  void start_probation(bool reset_user) {
    if (reset_user) user_->reset();
    else generic_->reset();  // from the user model after a loss: both look afresh
    mode_ = ActiveModel::kProbation;
    n_ = 0, sum_user_ = sum_generic_ = 0;
  }
  void decide() {
    ++decisions_;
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
  auto ut = create_tracker(std::move(*detect), Cascade(FixedRegressor(std::move(*cascade))), std::move(*fm), uo, tuning);
  if (!ut) return unexpected<Error>(ut.error());
  return std::unique_ptr<UserTracker>(
      std::make_unique<SwitchingTracker>(std::move(*ut), std::move(*generic), sw));
}

}  // namespace facet::tracker
