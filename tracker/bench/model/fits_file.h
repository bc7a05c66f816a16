#pragma once
// .fits files: the DDE ground truth that `facet-model fit` writes (one record per face) and the
// regressor's training reads.
//
// Format (version 1), all little-endian, no padding:
//   header   "FFIT" | u32 version = 1 | u32 K (identity modes per record) | u32 count
//   count × record:
//     u16 name length n | n bytes name (UTF-8, the landmarks.tsv name)
//     f32 focal_px | u16 width | u16 height                      camera of the fit
//     f32 rotation[9]          row-major R (head → camera)
//     f32 translation_mm[3]
//     f32 expression[53]       ICT order, [0, 1]
//     f32 displacement[136]    D: x0 y0 x1 y1 ... px
//     f32 identity[K]          u
//     f32 contour[17]          pose-rule contour s used for D (s[8] = 0)
//     f32 nme_3d | f32 nme_sliding   % NME of the 3D part (pose-rule / nearest-point contour)
//     u8 converged | u32 iterations
//   trailer  u32 CRC-32 (IEEE, zlib's) of every preceding byte
// project_landmarks(model, identity, camera, shape) reproduces the annotated points (to float
// rounding) because D is stored.

#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "facet/hal/crc32.h"
#include "facet/hal/error.h"
#include "facet/tracker/dde_shape.h"

namespace facet::tracker {

struct FitRecord {
  std::string name;
  PinholeCamera camera;
  DdeShape shape;
  Eigen::VectorXd identity;
  ContourParams contour;
  float nme_3d = 0, nme_sliding = 0;
  bool converged = false;
  uint32_t iterations = 0;
};

struct FitResult;  // fitter.h
// The record of image `image` of a fit (its P, contour and residuals, the fit's u and convergence).
FitRecord fit_record(const std::string& name, const PinholeCamera& camera, const FitResult& fit, size_t image = 0);

Result<void> write_fits(const std::string& path, const std::vector<FitRecord>& records);
Result<std::vector<FitRecord>> read_fits(const std::string& path);
// Fuzz-friendly: parses an in-memory image; `what` names it in errors.
Result<std::vector<FitRecord>> parse_fits(std::span<const uint8_t> bytes, std::string_view what = "fits");

// The CRC-32 that closes the .fits and .fmodel files (facet/hal/crc32.h).
using hal::crc32;

}  // namespace facet::tracker
