#pragma once
// One landmark cascade, float (Regressor) or fixed-point (FixedRegressor), behind one call: what
// the Tracker and the evaluation tools hold for each of their cascades (the detection cascade and
// the tracking cascade, tracker.h TrackerOptions).

#include <optional>
#include <span>
#include <string>

#include "facet/hal/error.h"
#include "facet/tracker/fixed_regressor.h"
#include "facet/tracker/regressor.h"

namespace facet::tracker {

class Cascade {
 public:
  Cascade() = default;
  explicit Cascade(FixedRegressor fixed) : fixed_(std::move(fixed)) {}
  explicit Cascade(Regressor reference) : reg_(std::move(reference)) {}
  // A fixed-point file (facet-train quantize writes them) runs as it is. A float landmark (ESR)
  // file runs as the float reference, unless `fixed_point` asks for the firmware's cascade: then
  // it is refused (the runtime does not quantise). A DDE-space model (ShapeKind::kDde) is refused.
  static Result<Cascade> load(const std::string& path, bool fixed_point);

  bool fixed_point() const { return fixed_.has_value(); }
  int stages() const { return fixed_ ? fixed_->model().stages : reg_.model().stages; }
  const BoxToShape& box_to_shape() const { return fixed_ ? fixed_->model().box_to_shape : reg_.model().box_to_shape; }
  const BoxToShape& landmark_box_to_box() const {
    return fixed_ ? fixed_->model().landmark_box_to_box : reg_.model().landmark_box_to_box;
  }
  const std::vector<float>& mean_shape() const { return fixed_ ? fixed_->model().mean_shape : reg_.model().mean_shape; }

  void prepare(RegressorWorkspace& ws, int max_inits) const {
    if (fixed_) ws.prepare(fixed_->model(), max_inits);
    else ws.prepare(reg_.model(), max_inits);
  }
  // Regressor::run_median / FixedRegressor::run_median (stages [first, T)).
  void run_median(const hal::LumaView& image, std::span<const float> start, int inits, std::span<float> out,
                  RegressorWorkspace& ws, int first = 0) const {
    if (fixed_) fixed_->run_median(image, start, inits, out, ws, first);
    else reg_.run_median(image, space_, start, inits, out, ws, first);
  }

 private:
  Regressor reg_;
  std::optional<FixedRegressor> fixed_;
  LandmarkSpace space_;
};

}  // namespace facet::tracker
