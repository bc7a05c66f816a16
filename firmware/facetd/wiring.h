#pragma once
// Private to facetd and facetd-bench: how the programs get the real Tracker and the sinks, and how
// they print a run's summary.
//
// The Tracker implementation (tracker issue) and the sink registry (output issue) land separately;
// CMake defines FACET_HAVE_TRACKER / FACET_HAVE_SINKS when this tree's facet_tracker / facet_output
// define Tracker::create / create_sink, so facetd always builds and, until they are there, says at
// run time exactly what is missing instead of running something else.

#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "facet/firmware/config.h"
#include "facet/firmware/loop.h"

namespace facet::firmware {

bool have_tracker();
bool have_sink_registry();

// create_sink-based validation when the registry is built in; nullptr (structure only) otherwise.
SinkValidator sink_validator();

// Tracker::create with the configured options; ENOSYS when this build has no tracker implementation.
// (tracker_factory.cpp; facetd's process tests link a test double in its place.)
Result<std::unique_ptr<tracker::Tracker>> make_tracker(const TrackerConfig& config);

// The enabled sinks, created through the registry; ENOSYS when sinks are enabled but the build has
// no registry. Errors name the sink.
Result<std::vector<SinkSlot>> make_sinks(const std::vector<SinkConfig>& sinks);

// "PATH sha256=12hex" of the regressor model the config selects, or "PATH absent".
std::string model_identity(const TrackerConfig& config);

// Human-readable latency table and counters, then ONE key=value line last (for scripts).
void print_summary(FILE* out, const LoopStats& st, const std::string& end, double seconds);
std::string status_text(const LoopStats& st, double fps);

}  // namespace facet::firmware
