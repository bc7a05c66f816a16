#pragma once
// Post-processing of DDE (Cao et al. 2014, survey §4): the 3D part of P = (R, t, e) refitted to the
// regressed 2D landmarks s with the expression prior and a second-order temporal term, then
// D = s − Π(R·B(u, e) + t):
//   E(x) = |W·r(x)|² + λe·Σ_j e_j + λt·|J₀·(x − x̂)|² + λd·ρ(100·(log s − log s₋₁)),  e ∈ [0, 1]
// r in percent of the outer-eye distance of s (the fitter's units), W the landmark weights
// (jaw_weight, eye_weight), x̂ = 2·x₋₁ − x₋₂ the constant-velocity prediction, J₀ the projection
// Jacobian at the frame's starting point: the
// temporal term penalises predicted landmark motion, so it is unit-free across rotation,
// translation and expression.
// Variables as in the fitter (fitter.cpp): ω (rotation increment), (a_x, a_y, log s) with
// t = (a_x/s, a_y/s, f/s), and e. The image offset and scale are well conditioned at any focal
// length and survive a change of f by DEM unchanged (the head stays where it is in the image);
// a raw t_z step is not (it diverged after DEM moved f, measured on the franck clip).
// Levenberg–Marquardt with an active set on e's bounds and mouthClose ≤ jawOpen (projected); a few iterations warm-started per frame,
// more from the closed-form pose after a detection.
// Thread safety: a Refitter belongs to one tracker thread.

#include <array>

#include "facet/tracker/dde_shape.h"
#include "facet/tracker/face_model.h"

namespace facet::tracker {

// Expressions the 68 landmarks cannot tell apart from others, held at 0: gaze (eyeLook*: no
// pupil landmark, and in ICT they move the eyelid points 2–3 mm like eyeSquint/eyeWide do) and
// jawForward (chin depth, confounded with the identity's chin). Left free they sat at 0.8–1.0
// through the franck clip, explaining identity mismatch instead of motion.
std::array<bool, kNumIctExpressions> default_held_expressions();

// The landmarks expressions barely move (iBUG 68): the nose 27–35 and the eyes' corners 36, 39, 42,
// 45; the depth's points (rigid_depth, the bench's size measure). face_model.h's kRigidLandmarks,
// the closed-form pose's, also has the contour's ends, which an open jaw moves.
inline constexpr std::array<int, 13> kDepthLandmarks = {27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 39, 42, 45};

struct RefitOptions {
  std::array<bool, kNumIctExpressions> held = default_held_expressions();
  // L1 prior on e, fitter units (>= 0): the fitter's value for the training labels; lower values
  // read the neutral face as expressions (docs/experiments/2026-12-14-tracker_eval.md).
  double lambda_expression = 100;
  // Weight of the jaw landmarks' (0–16) squared residuals against the other points' 1. The
  // regressed jaw is the least reliable group (dev NME 6 % against 2–4 %) and, in head turns, it
  // follows the inner points instead of the silhouette.
  double jaw_weight = 1;
  // The same for the eye landmarks (36–47), the most reliable group (dev NME 1.75 %): a heavier
  // weight lets the eyelids' motion through the L1 prior (blinks) and anchors the pose.
  double eye_weight = 1;
  // The prior on every expression grows with the head's turn: λ·(1 + turn_prior_gain·ramp), ramp
  // going 0 → 1 as |yaw| goes from turn_prior_from_deg to turn_prior_full_deg. A turned face's
  // landmarks are the least reliable (dev NME 4.2 % at 15–30° against 3.2 % frontal), and at the
  // same prior the refit read them as a frown (browDown 0.50 beyond +15° on the synthetic set).
  // 0 = the same prior at every pose.
  double turn_prior_gain = 0;
  double turn_prior_from_deg = 10, turn_prior_full_deg = 25;
  double lambda_temporal = 0.3;   // 0 = no temporal term
  // The depth prior λd (>= 0, fitter units per % of scale change, squared; ρ Huber's, below): the
  // image scale s = f/t_z held to the last frame's (what stays in the image when DEM changes f). The scale is the fit's least determined variable — a smile or a blink
  // moves the landmarks' spread by 1–2 %, which the fit read as the head moving 10–20 mm in depth at
  // a metre (docs/still-head.md). The data term weighs a 1 % scale change about 17 (68 points at
  // ~0.5 eye distances); λd = 100 (shipped) holds an expression's change. 0 = no prior.
  double lambda_depth = 0;
  // Beyond this change of scale (%, > 0) the depth prior grows linearly, not quadratically (Huber):
  // a lean, larger and lasting, is held back by a bounded force; an expression's 1–2 % is not.
  double depth_band_pct = 1e9;
  // After the joint fit, the image pose (a_x, a_y, log s) re-solved on the rigid points alone (nose
  // 27–35, the eyes' corners 36/39/42/45), rotation and expression held, with the same depth prior:
  // the depth then follows the face's rigid size, not the spread a smile or an open jaw adds that
  // the expression fit leaves unexplained (docs/still-head.md). false = the joint fit's depth.
  bool rigid_depth = false;
  int iterations = 4;             // per frame when warm-started
  int initial_iterations = 20;    // from the closed-form pose
};

// The refit as the device runs it: the jaw landmarks weigh 0.5, the eye landmarks 2, the rest 1;
// the depth prior 100 within a 0.25 % band; the depth from the rigid points.
RefitOptions shipped_refit_options();

class Refitter {
 public:
  Refitter(const FaceModel& model, const RefitOptions& options);
  // Forgets the history (new face): the next fit starts from the closed-form pose.
  void reset() { frames_ = 0; }
  // Refits to `observed`; returns the shape with D filled and the % NME of the 3D part.
  DdeShape fit(const Landmarks2d& observed, const Eigen::VectorXd& identity, const PinholeCamera& camera,
               double* nme_3d);

  // The solver's view of the 3D part: rotation, image pose (a_x, a_y, log s) and expression.
  struct State {
    Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
    Eigen::Vector3d image_pose = Eigen::Vector3d::Zero();
    ExpressionVector expression = ExpressionVector::Zero();
  };

 private:
  // The frame's starting point: the closed-form pose (first frame; `iters` the initial count), the
  // last state (second frame), else the constant-velocity prediction, also returned in `pred`.
  State start_state(const Landmarks2d& observed, const PinholeCamera& camera, State* pred, int* iters) const;
  // The L1 expression prior's weights, grown in head turns (RefitOptions::turn_prior_*).
  ExpressionVector expression_prior(const State& at_start) const;
  // RefitOptions::rigid_depth: x's image pose re-solved on the rigid points of `observed`, from
  // `projected` (x's projection, moved with it); `ld` and `log_s_prev` the frame's depth prior (ld = 0: none).
  void rigid_image_pose(State& x, Landmarks2d& projected, const Landmarks2d& observed,
                        const PinholeCamera& camera, double ld, double log_s_prev) const;

  const FaceModel* model_;
  RefitOptions opt_;
  std::array<double, kNumLandmarks> root_weight_;  // square roots of the landmark weights (jaw, eyes)
  bool weighted_ = false;                          // any of them is not 1
  int frames_ = 0;
  State prev_, prev2_;
  LandmarkProjector proj_;  // for the identity of the last fit
};

}  // namespace facet::tracker
