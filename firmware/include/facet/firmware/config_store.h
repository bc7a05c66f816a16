#pragma once
// ConfigStore functions: loading and atomically saving the user config file (DESIGN §7).
//
// Save: validate → write FILE.tmp → fsync → copy the current good FILE to FILE.bak (tmp + fsync +
// rename) → rename FILE.tmp over FILE → fsync the folder. A crash between any two steps leaves FILE
// either the old or the new good content (rename is atomic), and FILE.bak the last good one; a file
// that does not validate is never written. When a save upgrades the schema, the old file is kept as
// FILE.v<old> so that a firmware rolled back to that version still finds a file it can read.
// Load: FILE, else FILE.bak; a FILE newer than this firmware's schema falls back to FILE.v<ours>.
// Thread safety: none; one thread (facetd's control path) owns the file.

#include <nlohmann/json.hpp>

#include <functional>
#include <string>

#include "facet/firmware/config.h"

namespace facet::firmware {

// Test hook for the crash-safety tests: crash_before(step) returning true makes the save stop right
// there with EINTR, leaving every file as a crash would (for kWriteTemp: half the bytes written).
struct SaveFaults {
  enum class Step { kWriteTemp, kSyncTemp, kBackup, kRename, kSyncDir };
  std::function<bool(Step)> crash_before;
};
std::string_view to_string(SaveFaults::Step step);

struct SavedConfig {
  bool backup_written = false;  // the previous FILE was good and is now FILE.bak
};

// Validates `doc` (schema_version is set to ours) and saves it atomically as `path`.
// EINVAL listing every issue when it does not validate (nothing is touched); errno errors name the
// file, and a failed save leaves no FILE.tmp behind.
Result<SavedConfig> save_config(const std::string& path, nlohmann::json doc, const SinkValidator& sinks,
                                const SaveFaults* faults = nullptr);

struct LoadedConfig {
  Config config;
  nlohmann::json document;  // as validated (after migration), the base for config requests
  std::string path;         // the file it came from (FILE, FILE.bak or FILE.v<N>)
  Issues skipped;           // why earlier candidates were not used (for a warning), with file names
};

// Loads the first good candidate (see above). ENOENT when no candidate exists; EINVAL listing the
// primary file's issues when none validates.
Result<LoadedConfig> load_config(const std::string& path, const SinkValidator& sinks);

// Brings a document of an older schema version up to kConfigSchemaVersion (no-op for the current
// one). Versions older than 1 or newer than ours are EINVAL/ENOTSUP naming schema_version.
Result<nlohmann::json> migrate_config(nlohmann::json doc);

// Writes `bytes` as `path` atomically: PATH.tmp, fsync, rename over PATH, fsync the folder. On
// error PATH is untouched and no PATH.tmp is left. (The user files, user_file.h, are saved this way.)
Result<void> write_file_atomically(const std::string& path, const std::string& bytes);

}  // namespace facet::firmware
