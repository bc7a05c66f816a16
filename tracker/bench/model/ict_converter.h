#pragma once
// ICT-FaceKit (light model, FaceXModel/) → FaceModel, the converter behind `facet-model build`.
// Deterministic: the same input folder gives the same bytes (no clocks, no hash-order iteration).

#include <string>
#include <vector>

#include "facet/tracker/face_model.h"

namespace facet::tracker {

struct IctBuildOptions {
  int num_identity = 50;         // identity modes kept (fit-feasibility: K = 50 is the knee)
  double delta_threshold_mm = 1e-3;  // expression deltas with all |component| below are dropped
};

struct IctBuildStats {
  int vertices = 0, triangles = 0, dropped_polygons = 0;
  size_t expression_nonzeros = 0;
};

// Reads `ict_dir` (the folder holding FaceXModel/) and builds the model (Δ = 0, default contour
// fractions). Errors name the file that failed.
Result<FaceModel> build_from_ict(const std::string& ict_dir, const IctBuildOptions& opt, IctBuildStats* stats);

// ICT's extended jawline polylines (data/ict-facekit/README.md): right ear → chin, left chin → ear.
extern const std::array<uint32_t, kNumContourCandidates> kRightExtendedJawline;
extern const std::array<uint32_t, kNumContourCandidates> kLeftExtendedJawline;

}  // namespace facet::tracker
