#pragma once
// Landmark-offset calibration (fit-feasibility §Method): alternately fit a set of annotated faces
// and update the per-landmark 3D offsets Δ in closed form (ridge, mirror-symmetrised); finally set
// the contour fractions to the median arc-length fraction of the fitted (nearest-point) contour.
// Deterministic for a given input order and any thread count.

#include <functional>
#include <vector>

#include "facet/tracker/fitter.h"

namespace facet::tracker {

struct CalibrationOptions {
  int rounds = 4;
  double lambda_expression = 300;  // strong, so expressions cannot absorb the bias
  double ridge = 0.2;              // on |Δ_k|² (mm²), in residual units (% of eye distance)²
  int threads = 1;
};

struct CalibrationStats {
  double median_nme_before = 0, median_nme_after = 0;  // nearest-point contour, calibration faces
  double median_offset_mm = 0, max_offset_mm = 0;
};

// Runs `fn(i)` for i in [0, n) on `threads` threads (each index exactly once).
void parallel_for(int n, int threads, const std::function<void(int)>& fn);

// Updates m's offsets and contour fractions in place.
Result<CalibrationStats> calibrate(FaceModel& m, const std::vector<FitObservation>& faces, const CalibrationOptions& opt,
                                   const std::function<void(const std::string&)>& progress);

}  // namespace facet::tracker
