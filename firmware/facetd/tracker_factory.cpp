// facetd's Tracker. Kept apart from wiring.cpp so that the process tests can link facetd's main
// with a test double.

#include "facet/tracker/tracker.h"
#include "wiring.h"

namespace facet::firmware {

Result<std::unique_ptr<tracker::Tracker>> make_tracker(const TrackerConfig& c) {
  auto t = tracker::Tracker::create(c);
  if (!t) return fail(t.error().code, "tracker: " + t.error().message);
  return std::move(*t);
}

}  // namespace facet::firmware
