#pragma once
// quantize(): the float regressor model (regressor.h) -> the fixed-point firmware model
// (fixed_regressor.h), as `facet-train quantize` runs it.
//
// Bin outputs: per stage, the K·2^F bin vectors (dim each, times output_scale) are projected on
// their R leading right singular vectors (uncentred PCA of the stage's bins; Eigen's symmetric
// eigensolver on the dim×dim Gram matrix). Coefficient r of every bin is int16 with the step
// max|coef_r| / 32767, and the step is folded into basis column r; the stage's basis is int16
// with one power-of-two scale (basis_shift) per stage. Thresholds: floor (exact on integer
// differences). Weights: Q4.12 rounded, the largest one adjusted so the three sum to exactly 4096.
//
// Thread safety: a pure function.

#include "facet/hal/error.h"
#include "facet/tracker/cascade.h"
#include "facet/tracker/fixed_regressor.h"
#include "facet/tracker/regressor.h"

namespace facet::tracker {

struct QuantizeOptions {
  int rank = 32;  // basis vectors per stage (1..dim)
};

struct QuantizeReport {
  double energy_kept = 0;     // min over stages of the bins' energy share in the R-dim subspace
  double max_bin_error = 0;   // max |reconstructed − float| over all bin components (model units)
  double rms_bin_error = 0;   // rms of the same
  int max_weight_error = 0;   // max |Q4.12 weight − round(float·4096)| after the sum fix-up (LSB)
};

Result<FixedModel> quantize(const RegressorModel& model, const QuantizeOptions& options,
                            QuantizeReport* report = nullptr);

// The fixed-point model in `path`: a fixed-point file as it is, a float model file quantised with
// `options` (so every tool and the Tracker accept either).
Result<FixedModel> load_fixed_model(const std::string& path, const QuantizeOptions& options = {});

// Cascade::load, except that a float model with `fixed_point` is quantised in memory (`options`).
Result<Cascade> load_cascade(const std::string& path, bool fixed_point, const QuantizeOptions& options = {});

}  // namespace facet::tracker
