#pragma once
// Private to facetd and facetd-bench: how the programs get the Tracker and the sinks, and how they
// print a run's summary.

#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "facet/firmware/board.h"
#include "facet/firmware/config.h"
#include "facet/firmware/loop.h"

namespace facet::firmware {

// Validation of each sink's options by the sink registry (create_sink).
SinkValidator sink_validator();

// Tracker::create with the configured options (tracker_factory.cpp; facetd's process tests link a
// test double in its place).
Result<std::unique_ptr<tracker::Tracker>> make_tracker(const TrackerConfig& config);

// The enabled sinks, created through the registry. Errors name the sink.
Result<std::vector<SinkSlot>> make_sinks(const std::vector<SinkConfig>& sinks);

// find_board_dir then load_board: the profile of board NAME, errors naming where it was looked for.
Result<BoardProfile> find_and_load_board(const std::string& name, const std::string& board_dir);

// The model files the Tracker loads for `config` (tracker.h tracker_model_paths): role ("detect",
// "tracking", "face"), path, and "sha256=<first 12 hex digits>" or "absent".
struct ModelIdentity {
  std::string role, path, hash;
};
std::vector<ModelIdentity> model_identities(const TrackerConfig& config);

// A sink's errors: a failed publish is counted by the loop and, by contract, by the sink itself
// (the same error once); a sink may count more (e.g. a failed close), never fewer.
uint64_t sink_errors(const SinkStats& s);
// Human-readable latency table and counters, then ONE key=value line last (for scripts).
void print_summary(FILE* out, const LoopStats& st, const std::string& end, double seconds);
std::string status_text(const LoopStats& st, double fps);

}  // namespace facet::firmware
