// facetd's Tracker: the real one (tracker/include/facet/tracker/tracker.h) when this build has it.
// Kept apart from wiring.cpp so that the process tests can link facetd's main with a test double.

#include "facet/tracker/tracker.h"
#include "wiring.h"

namespace facet::firmware {

bool have_tracker() { return FACET_HAVE_TRACKER != 0; }

Result<std::unique_ptr<tracker::Tracker>> make_tracker(const TrackerConfig& c) {
#if FACET_HAVE_TRACKER
  tracker::TrackerOptions o;
  o.regressor_path = c.model;
  o.tracking_regressor_path = c.tracking_model;
  o.face_model_path = c.face_model;
  o.fixed_point = c.fixed_point;
  o.detect_every = c.detect_every;
  o.mirror_tracking = c.mirror;
  o.relative_to_rest = c.relative_to_rest;
  auto t = tracker::Tracker::create(o);
  if (!t) return fail(t.error().code, "tracker: " + t.error().message);
  return std::move(*t);
#else
  (void)c;
  return fail(ENOSYS,
              "this build has no tracker implementation: facet_tracker does not define "
              "facet::tracker::Tracker::create yet (the regressor issue); rebuild when it has landed");
#endif
}

}  // namespace facet::firmware
