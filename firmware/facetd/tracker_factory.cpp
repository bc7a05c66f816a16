// facetd's Tracker. Kept apart from wiring.cpp so that the process tests can link facetd's main
// with a test double.

#include <filesystem>
#include <utility>

#include "facet/tracker/tracker.h"
#include "wiring.h"

namespace facet::firmware {

Result<std::unique_ptr<tracker::Tracker>> make_tracker(const TrackerConfig& c) {
  // A model path must name a file: a folder (or a device) is refused here, by its config field.
  const std::pair<const char*, const std::string*> paths[] = {{"tracker.model", &c.regressor_path},
                                                              {"tracker.tracking_model", &c.tracking_regressor_path},
                                                              {"tracker.face_model", &c.face_model_path}};
  for (const auto& [field, path] : paths) {
    if (path->empty() || *path == "none") continue;
    std::error_code ec;
    auto st = std::filesystem::status(*path, ec);
    if (!ec && std::filesystem::exists(st) && !std::filesystem::is_regular_file(st)) {
      return fail(EISDIR, std::string(field) + ": '" + *path + "' is not a regular file");
    }
  }
  auto t = tracker::Tracker::create(c);
  if (!t) return fail(t.error().code, "tracker: " + t.error().message);
  return std::move(*t);
}

}  // namespace facet::firmware
