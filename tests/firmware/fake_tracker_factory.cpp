// Test fixture: facetd's tracker factory replaced by the loop tests' FakeTracker, so that the process
// tests can run a real facetd main (signals, sd_notify, summary) with a tracker whose timing they
// control. This file is linked only into tests/facetd-with-fake-tracker, never into build/bin/facetd.

#include "loop_fixtures.h"
#include "wiring.h"

namespace facet::firmware {

Result<std::unique_ptr<tracker::Tracker>> make_tracker(const TrackerConfig&) {
  static test::FakeTracker::Shared shared;  // the process's one tracker
  return std::unique_ptr<tracker::Tracker>(std::make_unique<test::FakeTracker>(&shared, std::chrono::milliseconds(2)));
}

}  // namespace facet::firmware
