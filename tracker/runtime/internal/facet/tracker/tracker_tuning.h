#pragma once
// The Tracker's research settings: what the bench varies to measure the tracker. The device runs
// the defaults; tracker.h offers no way to change them. Figures behind each default are in
// docs/experiments/.
//
// Ownership: create_tracker takes the cascades and the face model by value (moved in).

#include <functional>
#include <memory>
#include <string>
#include <optional>

#include "facet/hal/error.h"
#include "facet/tracker/cascade.h"
#include "facet/tracker/face_model.h"
#include "facet/tracker/refit.h"
#include "facet/tracker/tracker.h"

namespace facet::tracker {

// The refit as the device runs it: the jaw landmarks weigh 0.5, the eye landmarks 2, the rest 1.
RefitOptions shipped_refit_options();

struct TrackerTuning {
  // The refit of pose and expression (refit.h: the landmark weights, the expression prior and
  // its growth in head turns; each field's meaning, unit and range there).
  RefitOptions refit = shipped_refit_options();
};

// A Tracker over cascades the caller loaded (the bench quantises float models in memory).
// `track` empty: the detection cascade also tracks.
// The model paths of `options` are not read.
Result<std::unique_ptr<Tracker>> create_tracker(Cascade detect, std::optional<Cascade> track, FaceModel model,
                                                const TrackerOptions& options, const TrackerTuning& tuning);

// Loads one cascade file; `fixed_point` as TrackerOptions::fixed_point. The device's loader is
// Cascade::load; the bench passes one that quantises float files in memory.
using CascadeLoader = std::function<Result<Cascade>(const std::string& path, bool fixed_point)>;

// Where a model failed to load: the error message of create_tracker starts with the role's name.
enum class ModelRole { detect, track, face };

// Tracker::create with `tuning` instead of the defaults, the cascades read by `load`; `describe`
// names a failed model in the message (default: "detection cascade: ", "tracking cascade: ",
// "" for the face model, whose own errors name it).
Result<std::unique_ptr<Tracker>> create_tracker(const TrackerOptions& options, const TrackerTuning& tuning,
                                                const CascadeLoader& load = {},
                                                const std::function<std::string(ModelRole)>& describe = {});

}  // namespace facet::tracker
