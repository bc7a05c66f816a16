#pragma once
// Minimal command-line reading shared by the tracker tools: `--key value` and `--flag`.

#include <cstdlib>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include "facet/tracker/tracker.h"

namespace facet::tracker::tools {

class Args {
 public:
  // `flags` are the options that take no value. `options`, when given, are all the options that
  // take one: any other `--name` is refused by name (a typo would otherwise be ignored silently).
  // Throws std::runtime_error on a malformed line (tools catch it in main).
  Args(int argc, char** argv, const std::vector<std::string>& flags, const std::vector<std::string>& options = {}) {
    for (int i = 1; i < argc; ++i) {
      std::string a = argv[i];
      if (a.rfind("--", 0) != 0) {
        positional.push_back(a);
        continue;
      }
      a = a.substr(2);
      bool is_flag = false;
      for (const auto& f : flags) is_flag |= (f == a);
      bool is_option = options.empty();
      for (const auto& o : options) is_option |= (o == a);
      if (!is_flag && !is_option) throw std::runtime_error("unknown option --" + a + " (see --help)");
      if (is_flag) {
        values_[a] = "1";
      } else {
        // A value that is itself an option means a mistyped or unknown flag ("--mirror --out x"
        // would otherwise take "--out" as the value and x as a stray argument).
        if (i + 1 >= argc || std::string(argv[i + 1]).rfind("--", 0) == 0)
          throw std::runtime_error("--" + a + " needs a value (or is not an option of this tool; see --help)");
        values_[a] = argv[++i];
      }
    }
  }
  bool has(const std::string& k) const { return values_.count(k) != 0; }
  std::string get(const std::string& k, const std::string& def = "") const {
    auto it = values_.find(k);
    return it == values_.end() ? def : it->second;
  }
  double number(const std::string& k, double def) const {
    auto it = values_.find(k);
    if (it == values_.end()) return def;
    char* end = nullptr;
    const double v = std::strtod(it->second.c_str(), &end);
    if (end == it->second.c_str() || *end) throw std::runtime_error("--" + k + ": not a number: " + it->second);
    return v;
  }
  std::vector<std::string> positional;

 private:
  std::map<std::string, std::string> values_;
};

// The Tracker of the evaluation subcommands (facet-eval video, synthetic): --model, --face-model,
// --fixed, --track-model, --no-mirror-tracking, --track-first-stage, --no-relative-to-rest,
// --brow-prior-floor, --brow-prior-yaw, --jaw-weight, --eye-weight, --turn-prior; DEM in
// line, so the figures are a function of the frames.
inline TrackerOptions evaluation_tracker_options(const Args& args) {
  TrackerOptions opt;
  opt.regressor_path = args.get("model");
  opt.face_model_path = args.get("face-model");
  opt.fixed_point = args.has("fixed");
  opt.dem_async = false;
  opt.mirror_tracking = !args.has("no-mirror-tracking");
  opt.track_first_stage = int(args.number("track-first-stage", opt.track_first_stage));
  opt.tracking_regressor_path = args.get("track-model");
  opt.relative_to_rest = !args.has("no-relative-to-rest");
  opt.brow_prior_floor = args.number("brow-prior-floor", opt.brow_prior_floor);
  opt.brow_prior_yaw_deg = args.number("brow-prior-yaw", opt.brow_prior_yaw_deg);
  opt.refit_jaw_weight = args.number("jaw-weight", opt.refit_jaw_weight);
  opt.refit_eye_weight = args.number("eye-weight", opt.refit_eye_weight);
  opt.refit_turn_prior = args.number("turn-prior", opt.refit_turn_prior);
  return opt;
}

}  // namespace facet::tracker::tools
