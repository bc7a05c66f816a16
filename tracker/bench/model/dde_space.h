#pragma once
// DdeSpace: the DDE parametrisation of the cascaded regressor (Cao, Hou, Zhou 2014; survey §4.2–4.4):
// the cascade regresses the shape vector P = (R, t, e, D) itself instead of the 68 landmarks (ESR,
// LandmarkSpace). The landmarks of a state are S = Π_f(R·B(u, e) + t) + D (project_landmarks,
// dde_shape.h), so the face model is part of the space.
//
// State layout (floats; what the regressor and the trainer carry per face):
//   [0, 3)      rotation vector ω, R = exp([ω]×) (head → camera)
//   [3, 6)      t, mm (camera frame)
//   [6, 59)     e, the 53 ICT weights, [0, 1]
//   [59, 195)   D, px, x0 y0 x1 y1 ...
//   [195]       focal length f (px)         } held outside P as DDE does: never regressed,
//   [196, 198)  image width, height (px)    } apply() leaves them alone; they are per face
//   [198, +K)   identity u (K = the face model's identity modes)
//
// The regressed vector (dim() = 195), in the normalised frame `frame` of the current landmarks:
//   [0, 3)    rotation increment ω_h in the HEAD frame: R_new = R·exp([ω_h]×) (radians); the same
//             appearance change gives the same ω_h whatever the current pose and image roll
//   [3, 5)    image-plane translation: frame⁻¹ applied to f·Δt_xy / t_z (px → mean-shape units)
//   [5]       depth: log(t_z,new / t_z) (a relative scale change, independent of f)
//   [5+1, 59) Δe
//   [59, 195) ΔD, frame⁻¹ applied (mean-shape units, exactly as LandmarkSpace)
// apply() inverts residual() exactly (the xy step uses the current t_z, then t_z is scaled), and
// clamps e to [0, 1].
//
// Ownership: holds a pointer to the FaceModel, which must outlive it.
// Thread safety: immutable; every method is const and may run concurrently. landmarks() and apply()
// allocate small Eigen temporaries (the DDE cascade is a float reference, not the firmware path).

#include <array>
#include <span>
#include <string>
#include <vector>

#include "facet/tracker/dde_shape.h"
#include "facet/tracker/face_model.h"
#include "facet/tracker/shape_space.h"

namespace facet::tracker {

class DdeSpace final : public ShapeSpace {
 public:
  static constexpr int kRotation = 0, kTranslation = 3, kExpression = 6;
  static constexpr int kDisplacement = kExpression + kNumIctExpressions;  // 59
  static constexpr int kDim = kDisplacement + 2 * kNumLandmarks;          // 195
  static constexpr int kFocal = kDim, kWidth = kDim + 1, kHeight = kDim + 2, kIdentity = kDim + 3;

  explicit DdeSpace(const FaceModel& model) : model_(&model), identity_modes_(model.num_identity()) {}
  const FaceModel& face_model() const { return *model_; }

  int state_size() const override { return kIdentity + identity_modes_; }
  int dim() const override { return kDim; }
  void landmarks(std::span<const float> state, std::span<float> out) const override;
  void residual(std::span<const float> truth, std::span<const float> current, const Similarity& frame,
                std::span<float> out) const override;
  void apply(std::span<float> state, std::span<const float> delta, const Similarity& frame) const override;

  // State <-> (P, camera, u). u may have fewer entries than K (the rest are 0).
  std::vector<float> pack(const DdeShape& p, const PinholeCamera& cam, const Eigen::VectorXd& u) const;
  void unpack(std::span<const float> state, DdeShape& p, PinholeCamera& cam, Eigen::VectorXd& u) const;
  // Sets D so that landmarks(state) == target (2·68 px): D = target − the 3D part.
  void fit_displacement(std::span<float> state, std::span<const float> target) const;
  // The runtime start: the pose of `placed` landmarks (e.g. the mean shape placed in a detector
  // box) by the fitter's closed-form initial_pose, e = 0, D = 0, for camera `cam` and identity u.
  std::vector<float> initial_state(std::span<const float> placed, const PinholeCamera& cam,
                                   const Eigen::VectorXd& u) const;

 private:
  const FaceModel* model_;
  int identity_modes_;
};

// Output scales that make the 195 components comparable: for component j, 1 / (the L2 norm over the
// 68 landmarks of its effect on them, in mean-shape units per unit of the component), RMS over
// `states` (measured by a finite step of apply() on each). The regressor divides residuals by these,
// so a scaled residual component ≈ the landmark motion it causes; D components get exactly 1 (as in
// LandmarkSpace).
std::vector<float> dde_output_scale(const DdeSpace& space, const std::vector<std::vector<float>>& states,
                                    std::span<const float> mean_shape);


// ICT expression index of each expression's left/right mirror partner ("_L" <-> "_R",
// "Left" <-> "Right"; itself for symmetric ones). An involution.
const std::array<int, kNumIctExpressions>& ict_mirror_index();

// The fit of the horizontally mirrored image: R' = M·R·M (M = diag(−1, 1, 1), camera and head
// frames), t' = (−t_x, t_y, t_z), e remapped by ict_mirror_index, same camera and u; D is then
// recomputed by fit_displacement against the mirrored landmarks (u is not mirror symmetric).
std::vector<float> mirror_state(const DdeSpace& space, std::span<const float> state,
                                std::span<const float> mirrored_landmarks);

}  // namespace facet::tracker
