#pragma once
// Post-processing of DDE (Cao et al. 2014, survey §4): the 3D part of P = (R, t, e) refitted to the
// regressed 2D landmarks s with the expression prior and a second-order temporal term, then
// D = s − Π(R·B(u, e) + t):
//   E(x) = |r(x)|² + λe·Σ_j e_j + λt·|J·(x − x̂)|²,  x = (ω, t, e), e ∈ [0, 1]
// r in percent of the outer-eye distance of s (the fitter's units), x̂ = 2·x₋₁ − x₋₂ the
// constant-velocity prediction, J the projection Jacobian: the temporal term penalises predicted
// landmark motion, so it is unit-free across rotation, translation and expression.
// Gauss–Newton with an active set on e's bounds; a few iterations warm-started per frame.
// Thread safety: a Refitter belongs to one tracker thread.

#include "facet/tracker/dde_shape.h"
#include "facet/tracker/face_model.h"

namespace facet::tracker {

struct RefitOptions {
  double lambda_expression = 30;  // L1 prior on e (fitter units)
  double lambda_temporal = 0.3;   // 0 = no temporal term
  int iterations = 4;             // per frame when warm-started
  int initial_iterations = 15;    // from the closed-form pose
};

class Refitter {
 public:
  Refitter(const FaceModel& model, const RefitOptions& options) : model_(&model), opt_(options) {}
  // Forgets the history (new face): the next fit starts from the closed-form pose.
  void reset() { frames_ = 0; }
  // Refits to `observed`; returns the shape with D filled and the % NME of the 3D part.
  DdeShape fit(const Landmarks2d& observed, const Eigen::VectorXd& identity, const Camera& camera,
               double* nme_3d);

 private:
  const FaceModel* model_;
  RefitOptions opt_;
  int frames_ = 0;
  DdeShape prev_, prev2_;
};

}  // namespace facet::tracker
