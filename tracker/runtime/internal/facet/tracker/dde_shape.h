#pragma once
// The DDE shape vector and its projection (DESIGN §3; Cao, Hou, Zhou 2014):
//   P = (R, t, e, D), with the identity u and the camera focal length f held outside P.
//   S_k = Π_f(R·B_k(u, e) + t) + D_k,    k = 0..67
// B_k is the FaceModel landmark basis (mm, head frame), R·x + t maps head → camera frame (OpenCV
// camera: x right, y down, z forward), Π_f the pinhole with principal point at the image centre.
//
// Contour (jaw landmarks 0–7 and 9–16): each slides along its side's projected extended-jawline
// polyline. Its position is a ContourParams value s_k ∈ [0, 16] (a fractional candidate index; the
// 3D point is interpolated between the two neighbouring candidates, identity and expression
// included, and gets Δ_k added). Two ways to choose s:
//   - contour_from_pose(): from P alone — each landmark sits at a fixed fraction (the model's
//     contour_fractions()) of its side's PROJECTED arc length, so the points crowd on the side
//     turning away, like an annotated outline. This is the rule of project_landmarks(), of the
//     regressor and of the D stored in .fits files (P + D reproduces the annotation exactly).
//   - contour_nearest(): the polyline point nearest to observed landmarks (used inside the fitter).
// Landmark 8 (chin) stays on its vertex.
//
// Functions here are pure, allocate nothing per call except where they return vectors of size K,
// and are safe to call concurrently.

#include <Eigen/Core>
#include <array>

#include "facet/tracker/face_model.h"

namespace facet::tracker {

using ExpressionVector = Eigen::Matrix<double, kNumIctExpressions, 1>;
using Landmarks2d = Eigen::Matrix<double, 2, kNumLandmarks>;  // column k = (x, y) of landmark k, px

// Pinhole camera; principal point at the image centre in 0-based pixel-centre coordinates
// ((w − 1)/2, (h − 1)/2), the convention of faces-300w/README.md.
struct PinholeCamera {
  double focal_px = 1000;
  int width = 256, height = 256;
  double cx() const { return 0.5 * (width - 1); }
  double cy() const { return 0.5 * (height - 1); }
};

struct DdeShape {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();  // head → camera
  Eigen::Vector3d translation_mm = Eigen::Vector3d(0, 0, 500);
  ExpressionVector expression = ExpressionVector::Zero();  // ICT order, [0, 1]
  Landmarks2d displacement = Landmarks2d::Zero();          // D, px
};

// Rotation vector ↔ matrix (axis × angle in radians): the increment parametrisation of the
// fitter, the refit and the DDE regressor.
Eigen::Matrix3d exp_so3(const Eigen::Vector3d& w);
Eigen::Vector3d log_so3(const Eigen::Matrix3d& r);

// A head-frame rotation that faces the camera: 180° about x (camera y down, head y up), then
// yaw (+ = subject turns to their left), pitch (+ = chin up), roll, in degrees (DESIGN §2).
Eigen::Matrix3d rotation_from_euler_deg(double yaw, double pitch, double roll);
// The inverse of rotation_from_euler_deg (yaw, pitch, roll in degrees).
Eigen::Vector3d euler_deg_from_rotation(const Eigen::Matrix3d& r);

struct ContourParams {
  std::array<double, kNumJawLandmarks> s{};  // s[8] unused
};
// The README's jaw vertices: s = 1, 3, ..., 15 on each side (what an uncalibrated model slides from).
ContourParams default_contour();

// Number of columns of the continuous-parameter Jacobian: rotation increment ω (3), t (3), e (53).
// D enters S with the identity, so its 136 columns are not stored.
inline constexpr int kPoseExprParams = 6 + kNumIctExpressions;
using ProjectionJacobian = Eigen::Matrix<double, 2 * kNumLandmarks, kPoseExprParams>;

// The 3D landmarks in the head frame for a contour choice: 68 × 3 (mm).
Eigen::VectorXd landmarks_3d(const FaceModel& m, const Eigen::VectorXd& u, const ExpressionVector& e,
                             const ContourParams& c);

// S_k without D (the "3D part"), contour held at `c`. Optional Jacobians, rows 2k (x) and 2k+1 (y):
//   jac: columns [ω (rotation R ← exp([ω]×)·R, camera frame, radians), t (mm), e] — 136 × 59;
//   jac_u: columns identity u — 136 × K (resized).
// The contour parameters are held fixed (their change with P is not differentiated; the fitter
// re-chooses them between solver rounds).
Landmarks2d project_3d(const FaceModel& m, const Eigen::VectorXd& u, const PinholeCamera& cam, const DdeShape& p,
                       const ContourParams& c, ProjectionJacobian* jac = nullptr,
                       Eigen::MatrixXd* jac_u = nullptr);

// The pose rule (see above): contour parameters from P's 3D part.
ContourParams contour_from_pose(const FaceModel& m, const Eigen::VectorXd& u, const PinholeCamera& cam,
                                const DdeShape& p);
// Polyline points nearest to `observed` jaw landmarks, for the current P's projected polylines.
ContourParams contour_nearest(const FaceModel& m, const Eigen::VectorXd& u, const PinholeCamera& cam,
                              const DdeShape& p, const Landmarks2d& observed);

// The inverse of contour_from_pose: the fraction of its side's projected arc length at which each
// jaw landmark of `c` sits (entry 8 is 0). Used to calibrate the model's contour_fractions().
std::array<double, kNumJawLandmarks> contour_fractions_of(const FaceModel& m, const Eigen::VectorXd& u,
                                                          const PinholeCamera& cam, const DdeShape& p,
                                                          const ContourParams& c);

// The cheap call for the regressor: S = Π_f(R·B(u, e) + t) + D with the pose rule, and optionally
// the Jacobian of the 3D part wrt (ω, t, e) as above (d S / d D is the identity).
Landmarks2d project_landmarks(const FaceModel& m, const Eigen::VectorXd& u, const PinholeCamera& cam,
                              const DdeShape& p, ProjectionJacobian* jac = nullptr);

// project_landmarks() specialised to one identity u: the identity part of every landmark and
// contour candidate is summed once (set_identity), so a call costs the expression part only (the
// refit calls it ~10 times per frame). Same result as project_landmarks(m, u, cam, p, jac) to
// rounding. Owns its basis copy (≈ 130 KB); allocates in set_identity only, never in project().
// Thread safety: project() is const and may run concurrently; set_identity() may not.
class LandmarkProjector {
 public:
  // Rebuilds for `u` (a no-op when m and u are those it was built for).
  void set_identity(const FaceModel& m, const Eigen::VectorXd& u);
  bool ready() const { return model_ != nullptr; }
  Landmarks2d project(const PinholeCamera& cam, const DdeShape& p, ProjectionJacobian* jac = nullptr) const;

 private:
  static constexpr int kPoints = kNumLandmarks + 2 * kNumContourCandidates;  // landmarks, then candidates
  const FaceModel* model_ = nullptr;
  Eigen::VectorXd identity_;
  Eigen::Matrix<double, 3, kPoints> neutral_;  // B(u, 0) (+ Δ for landmarks), mm
  Eigen::MatrixXd expression_;                 // 3·kPoints × 53, the expression basis rows
};

// NME in percent: mean point-to-point distance / distance of a's outer eye corners (36, 45).
double nme_percent(const Landmarks2d& a_truth, const Landmarks2d& b);

}  // namespace facet::tracker
