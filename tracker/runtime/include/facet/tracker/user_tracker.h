#pragma once
// The per-user mode at run time (issue 34, docs/per-user.md): a Tracker that runs a calibrated
// user's model — the user's tracking cascade with their identity u held (no DEM) and the capture
// camera's f — while the tracked face is that user's, and the generic model (the shipped cascades,
// DEM estimating u and f) otherwise: another person, or before the face has been recognised.
//
// Recognition: after every acquisition (the start, a loss, a restart from the detector) the generic
// model's results are the output for `probation_frames` tracked frames, while its landmarks are
// refitted (the DDE refit, refit.h) with the user's u and with the mean face, both at the user's f;
// the face is taken as the user's when the user's mean 3D-part residual is at most
// `max_residual_ratio` × the mean face's (a person is closer to the mean face than to another
// person). The generic landmarks are used because the user cascade's lean toward the user's shape
// (its own fit residual hardly rises on another face: measured, docs/per-user.md). Not the user →
// the generic model (DEM free) until the next acquisition, or a new probation every
// `recheck_every` tracked frames. While on the user model a loss or a restart starts a probation.
// The user model also runs during a probation (so that it is tracking when chosen): two trackers'
// work then; after warm-up nothing allocates (both trackers are built at create).
// Ownership/threading: as Tracker (one thread at a time).

#include <cstdint>
#include <memory>
#include <vector>

#include "facet/hal/error.h"
#include "facet/tracker/tracker.h"

namespace facet::tracker {

struct UserProfile {
  std::vector<double> identity;           // u, the face model's K modes
  double focal_px = 0;                    // the capture camera's f at width × height (used when the
  int width = 0, height = 0;              // TrackerOptions' camera is unknown)
  std::vector<uint8_t> tracking_cascade;  // the user cascade, a fixed-point model file's bytes
  // The 2013 runtime (tracker_tuning.h TrackerTuning::shape_starts): when > 0, the user model's
  // tracked frames start from the `shape_starts` training shapes nearest the previous frame's, their
  // median. 0 (the default) or no shapes (a version-1 user file): the single start from the previous
  // frame's face. The default is session 17's table (docs/per-user.md): L = 3 lowers NME 5 % but
  // halves the pucker's gain and takes eyeBlink's below the generic model's.
  std::vector<std::vector<float>> start_shapes;  // 136 floats each: 68 points x, y, px
  int shape_starts = 0;
};

struct UserSwitchOptions {
  int probation_frames = 20;        // tracked frames of both models before deciding, >= 1
  double max_residual_ratio = 0.95; // the user's u's mean refit residual / the mean face's, > 0
  int recheck_every = 300;          // tracked frames on the generic model between probations; 0 = never
};

enum class ActiveModel : uint8_t { kProbation = 0, kUser = 1, kGeneric = 2 };
const char* to_string(ActiveModel m);

class UserTracker : public Tracker {
 public:
  // Which model the last result came from (kProbation: the generic's, while deciding).
  virtual ActiveModel active() const = 0;
  // Probations decided so far, and how many found the user.
  virtual uint64_t decisions() const = 0;
  virtual uint64_t user_decisions() const = 0;
  // The last decision's residual ratio (user's u / mean face); 0 before the first.
  virtual double last_ratio() const = 0;
};

// `options` as Tracker::create (the generic model's files); the user model uses the same detection
// cascade and face model. EINVAL naming the field when the profile does not fit the face model or
// its cascade does not parse.
Result<std::unique_ptr<UserTracker>> create_user_tracker(const TrackerOptions& options, const UserProfile& user,
                                                          const UserSwitchOptions& sw = {});

}  // namespace facet::tracker
