#pragma once
// Fitter: solves identity u and DDE shapes P = (R, t, e, D) from 2D landmarks (DESIGN §3), the
// labelling step of DDE training (Cao et al. 2014 §4.2) and the DEM adaptation of the runtime.
//
// Energy (per image i, residuals in percent of the image's observed outer-eye distance d_i):
//   E = Σ_i Σ_k |100·(Π_f(R_i·B_k(u, e_i) + t_i) − s_ik) / d_i|²  +  λu·|u|²  +  λe·Σ_i Σ_j e_ij
// with e_ij ∈ [0, 1] (L1 prior, active-set bounds). f is NOT solved per image (it is not observable
// from 68 landmarks of one face; notes/fit-feasibility.md): it is the camera's, e.g. 1000 px for a
// 256² crop (≈ weak perspective). Solver: Levenberg–Marquardt with analytic Jacobians; the pose is
// initialised by a scaled-orthographic closed form on the 9 rigid landmarks (robust to any start);
// jaw landmarks slide along the jawline polylines (nearest point, re-chosen between rounds).
// After the solve, D = observed − Π(...) with the pose-rule contour (dde_shape.h), so
// project_landmarks(P) reproduces the observation exactly.
//
// Deterministic (no randomness, no threads inside); one call is independent of others, so separate
// calls may run concurrently on the same const FaceModel.

#include <atomic>
#include <Eigen/Core>
#include <span>
#include <vector>

#include "facet/tracker/dde_shape.h"
#include "facet/tracker/face_model.h"

namespace facet::tracker {

// A prior on one image's expression (the per-user calibration's prompted expression, user_model.h):
// adds Σ_j weight_j·(e_ij − target_j)² to E (E's units: % of the outer-eye distance, squared).
// A zero weight leaves that expression weight to the landmarks and the L1 prior alone.
struct ExpressionPrior {
  ExpressionVector target = ExpressionVector::Zero();
  ExpressionVector weight = ExpressionVector::Zero();
};

struct FitOptions {
  double lambda_identity = 5;      // λu
  double lambda_expression = 100;  // λe (L1)
  int num_identity = -1;           // modes used (≤ model's K); -1: all
  bool solve_identity = true;      // false: u is given and held fixed
  int contour_rounds = 4;          // outer rounds re-choosing the sliding contour
  int iterations_per_round = 15;   // LM iterations in each of the first rounds
  int final_iterations = 150;      // cap for the last round
  double tolerance = 1e-6;         // converged: relative energy decrease below this
  // Empty (the default: E as above), or one prior per observation of fit_subject. Not owned: the
  // caller keeps the priors alive during the call.
  std::span<const ExpressionPrior> expression_priors;
  // When set and true (from any thread), the fit stops before its next iteration and fails with
  // ECANCELED: a DEM solve on the tracker's worker ends when the tracker is destroyed.
  const std::atomic<bool>* cancel = nullptr;
};

struct FitObservation {
  Landmarks2d points;  // px
  PinholeCamera camera;
};

struct ImageFit {
  DdeShape shape;           // D filled (observed − 3D part, pose-rule contour)
  ContourParams contour;    // the pose-rule contour used for D
  double nme_3d = 0;        // % NME of the 3D part (D = 0), pose-rule contour
  double nme_sliding = 0;   // % NME of the 3D part with the fitter's nearest-point contour
};

struct FitResult {
  Eigen::VectorXd identity;  // u, K used
  std::vector<ImageFit> images;
  double energy = 0;
  int iterations = 0;
  bool converged = false;
};

// All images of one subject (one shared u); one image is the common case.
Result<FitResult> fit_subject(const FaceModel& m, std::span<const FitObservation> obs, const FitOptions& opt,
                              const Eigen::VectorXd* identity = nullptr);
Result<FitResult> fit_image(const FaceModel& m, const FitObservation& obs, const FitOptions& opt = {});

// Scaled-orthographic closed-form pose from the rigid landmarks (used to initialise the fitter).
DdeShape initial_pose(const FaceModel& m, const FitObservation& obs);

// DEM adaptation (runtime): keeps a small set of representative frames (a frame joins when its
// expression differs from every held one by more than `min_expression_distance`, L2 on e; when
// full, it replaces the most similar held frame) and re-estimates u and f from them.
struct DemOptions {
  int max_frames = 8;
  double min_expression_distance = 0.3;
  double lambda_identity = 5;  // per held frame
  bool adapt_focal = true;
  double min_focal_px = 200, max_focal_px = 20000;
  // f belongs to the camera, not the frame: it is searched in the first `focal_updates` updates
  // only (a golden-section search of `focal_steps` steps, one joint solve each), then held.
  int focal_updates = 1;
  int focal_steps = 8;
  // Solver effort per joint solve (the runtime budget: one solve of 8 frames ≈ 50 vars per frame).
  int contour_rounds = 1, iterations = 15;
};

class DemAdapter {
 public:
  DemAdapter(const FaceModel& model, const DemOptions& opt, const PinholeCamera& camera);
  // Copies keep room for max_frames held frames, like the original: offering frames to it, or
  // copy-assigning a later state of the same tracker into it, allocates nothing (the tracker hands
  // copies to its DEM worker thread every few frames).
  DemAdapter(const DemAdapter& o);
  DemAdapter& operator=(const DemAdapter&) = default;
  DemAdapter(DemAdapter&&) = default;
  DemAdapter& operator=(DemAdapter&&) = default;
  // Offers a tracked frame: its observed landmarks and current P. Returns true when it joined.
  bool offer(const Landmarks2d& points, const DdeShape& shape);
  // Re-estimates u (joint fit over the held frames, P warm-started) and, when adapt_focal, f (a
  // golden-section search on log f). Returns the new energy. Fails when no frame is held, and with
  // ECANCELED when `cancel` turns true during the solve (u and f are then left as they were).
  Result<double> update(const std::atomic<bool>* cancel = nullptr);
  // Takes u, f and the update count from `solved`, a copy of this adapter that ran update() (on
  // another thread) while this one kept receiving offers.
  void adopt(const DemAdapter& solved);
  const Eigen::VectorXd& identity() const { return identity_; }
  double focal_px() const { return camera_.focal_px; }
  int num_frames() const { return int(frames_.size()); }

 private:
  const FaceModel* model_;
  DemOptions opt_;
  PinholeCamera camera_;
  Eigen::VectorXd identity_;
  std::vector<FitObservation> frames_;
  int updates_ = 0;
  std::vector<ExpressionVector> expressions_;
  void reserve();
};

}  // namespace facet::tracker
