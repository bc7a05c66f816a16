#pragma once
// FaceModel: the 3D face model the tracker fits and the avatar renders (DESIGN §3), loaded from
// the shipped face.fmodel (default_face_model_path(); written by `facet-model build`, format in
// tracker/runtime/internal/facet/tracker/fmodel_format.h).
//
// What it represents: ICT-FaceKit's light model (MIT, USC ICT) reduced to
//  - the landmark basis: 68 iBUG landmark vertices as a linear model
//      B_k(u, e) = mean_k + Δ_k + Σ_i u_i·U_ik + Σ_j e_j·E_jk
//    with K identity modes (σ-scaled PCA: u ~ N(0, I) is a plausible person) and the 53 ICT
//    expression deltas (e_j ∈ [0, 1]); Δ_k is a per-landmark 3D offset calibrated on annotated faces
//    (`facet-model calibrate`, zero in an uncalibrated model) that corrects where the annotators'
//    landmark lies relative to ICT's landmark vertex;
//  - the contour candidates: the two 17-vertex "extended jawline" polylines (right side ear → chin,
//    left side chin → ear, as in ICT's README) with the same kind of basis, along which the jaw
//    landmarks 0–7 and 9–16 slide (dde_shape.h);
//  - the render mesh for the avatar: face, head and neck, mouth socket, eye sockets, gums and tongue,
//    teeth and eyeballs (ICT's transparent overlays — lacrimal fluid, eye blend, eye occlusion,
//    eyelashes — are dropped; no other decimation), triangulated, with per-vertex part tags,
//    per-vertex normals computed at load, and the 53 expressions as SPARSE vertex deltas.
//
// Units and frame: millimetres in the head frame of DESIGN §2 — ICT's axes (x toward the subject's
// left, y up, z out of the face), origin at the midpoint of the neutral outer eye corners
// (landmarks 36 and 45). The converter scales ICT's centimetres by 10 and moves the origin.
//
// Ownership and threading: a FaceModel owns all its arrays; it is immutable after load, so const
// access from any number of threads is safe. Spans returned stay valid while the model lives.

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "facet/hal/error.h"
#include "facet/tracker/track_result.h"

namespace facet::tracker {

inline constexpr int kNumIctExpressions = 53;
inline constexpr int kNumContourCandidates = 17;  // per side
inline constexpr int kChinLandmark = 8;           // the one jaw landmark that does not slide
inline constexpr int kNumJawLandmarks = 17;       // landmarks 0..16

// ICT expression names in the model's order (vertex_indices.json "expressions"), e.g. [26] == "jawOpen".
extern const std::array<std::string_view, kNumIctExpressions> kIctExpressionNames;
int ict_index(std::string_view name);  // -1 when unknown

// How one ARKit output is derived from ICT weights (DESIGN §3): the mean of ict[a] and ict[b]
// (b == -1: just ict[a]; a == -1: not tracked, always 0).
struct ArkitSource {
  int a = -1, b = -1;
};
extern const std::array<ArkitSource, kNumBlendshapes> kArkitFromIct;

// ICT-53 weights → ARKit-52 weights (DESIGN §3 order), clamped to [0, 1].
std::array<float, kNumBlendshapes> ict_to_arkit(std::span<const double, kNumIctExpressions> ict);

// The 9 landmarks that do not move with expression (ICT idx_to_rigid_landmark_idx).
inline constexpr std::array<int, 9> kRigidLandmarks = {0, 36, 39, 42, 45, 16, 28, 31, 35};

// iBUG-68 left/right mirror partner of each landmark (k itself on the midline).
extern const std::array<int, kNumLandmarks> kMirrorLandmark;

// A linear 3D point model: N points, column vectors laid out x0 y0 z0 x1 y1 z1 ... (3N rows), mm.
struct PointBasis {
  Eigen::VectorXd mean;        // 3N
  Eigen::MatrixXd identity;    // 3N × K
  Eigen::MatrixXd expression;  // 3N × 53

  int size() const { return int(mean.size() / 3); }
  // mean + identity·u + expression·e for point k. u.size() may be ≤ K (missing modes are 0).
  Eigen::Vector3d point(int k, const Eigen::VectorXd& u, const Eigen::VectorXd& e) const;
  // All points, 3N.
  Eigen::VectorXd evaluate(const Eigen::VectorXd& u, const Eigen::VectorXd& e) const;
};

// Parts of the render mesh (per-vertex tag).
enum class MeshPart : uint8_t {
  kFace = 0,
  kHeadNeck = 1,
  kMouthSocket = 2,
  kEyeSocketLeft = 3,
  kEyeSocketRight = 4,
  kGumsTongue = 5,
  kTeeth = 6,
  kEyeballLeft = 7,
  kEyeballRight = 8,
};
inline constexpr int kNumMeshParts = 9;
std::string_view to_string(MeshPart p);

// The shipped face model: face.fmodel in shipped_models_dir() (tracker.h).
std::string default_face_model_path();

class FaceModel {
 public:
  // Reads and validates a .fmodel file. Errors name the path and the field that is wrong.
  static Result<FaceModel> load(const std::string& path);
  // Parses a whole .fmodel image held in memory (fuzz entry point: never reads past `bytes`,
  // rejects bad magic/version/checksum, truncation and counts beyond fixed limits). `what` names
  // the source in error messages.
  static Result<FaceModel> parse(std::span<const uint8_t> bytes, std::string_view what = "fmodel");

  int num_identity() const { return int(landmarks_.identity.cols()); }
  uint32_t version() const { return version_; }

  // --- landmark model -------------------------------------------------------------------------
  const PointBasis& landmark_basis() const { return landmarks_; }
  // Δ, 68 × 3 (x y z per landmark), mm; added to every landmark (also to the slid jaw points).
  const Eigen::VectorXd& landmark_offsets() const { return offsets_; }
  // ICT vertex index of each landmark (README order) — for documentation and tests.
  std::span<const uint32_t> landmark_vertices() const { return landmark_vertices_; }
  // 68 × 3 landmark positions B_k(u, e) + Δ_k at the README vertices (no contour sliding).
  Eigen::VectorXd landmarks(const Eigen::VectorXd& u, const Eigen::VectorXd& e) const;

  // --- contour candidates -----------------------------------------------------------------------
  // 34 points: right side [0, 17) ear → chin, left side [17, 34) chin → ear.
  const PointBasis& contour_basis() const { return contour_; }
  std::span<const uint32_t> contour_vertices() const { return contour_vertices_; }
  // Where jaw landmark k ∈ 0..16 (not 8) sits on its side's projected polyline by default: the
  // fraction of the projected arc length from the side's first candidate (dde_shape.h).
  const std::array<double, kNumJawLandmarks>& contour_fractions() const { return contour_fractions_; }

  // --- render mesh (plain arrays for the avatar renderer) ---------------------------------------
  int num_vertices() const { return int(positions_.size() / 3); }
  int num_triangles() const { return int(triangles_.size() / 3); }
  std::span<const float> positions() const { return positions_; }  // V × 3, neutral, mm
  std::span<const float> normals() const { return normals_; }      // V × 3, unit, neutral mesh
  std::span<const uint32_t> triangles() const { return triangles_; }  // T × 3, counter-clockwise seen from outside
  std::span<const uint8_t> parts() const { return parts_; }       // V, MeshPart values
  // Sparse delta of ICT expression j: vertex indices (ascending) and their x y z deltas (mm).
  std::span<const uint32_t> expression_vertices(int j) const;
  std::span<const float> expression_deltas(int j) const;  // 3 × expression_vertices(j).size()
  // positions + Σ e_j·delta_j into `out` (V × 3; resized). Allocates only when `out` is too small.
  void deform(std::span<const double, kNumIctExpressions> e, std::vector<float>& out) const;

 private:
  friend struct FmodelCodec;
  uint32_t version_ = 0;
  PointBasis landmarks_, contour_;
  Eigen::VectorXd offsets_;
  std::vector<uint32_t> landmark_vertices_, contour_vertices_;
  std::array<double, kNumJawLandmarks> contour_fractions_{};
  std::vector<float> positions_, normals_;
  std::vector<uint32_t> triangles_;
  std::vector<uint8_t> parts_;
  std::vector<uint32_t> expr_begin_;  // 54: CSR offsets into expr_vertices_
  std::vector<uint32_t> expr_vertices_;
  std::vector<float> expr_deltas_;
};

}  // namespace facet::tracker
