#pragma once
// Face profiling: new views of an annotated face from its model fit, the 3D-aware
// training augmentation of 300W-LP (Zhu et al., "Face Alignment Across Large Poses", 2016) done
// with facet's own face model and fits.
//
// What a view is: the fitted face (R, t, u, e, D of a FitRecord) with its head rotated about the
// head's own centre by an offset of the Euler angles (dde_shape.h: yaw, pitch, roll), re-rendered
// from the original pixels:
//  - the model's render mesh (face, eyeballs, mouth interior; the skull, ears and neck do not match
//    real hair, ears and collars and are left to the background) is deformed by the fit's expression and then bent onto the fitted landmarks by a smooth 3D interpolant
//    (polyharmonic r-kernel + affine, exact at the landmarks), whose targets are the landmark
//    points of the fit with identity u, offsets Δ and the 2D displacements D lifted into 3D (an
//    offset in the head frame's x–y plane that projects to D, so it turns with the face);
//  - the mesh is rasterised with a z-buffer in the new view; every covered pixel takes the original
//    pixel of its 3D point when that point was visible in the original view; a point that was
//    hidden takes the pixel of its mirror point (x → −x in the head frame) when THAT was visible,
//    else the hole is filled by a membrane (Laplace) fill of the source coordinates, i.e. the
//    boundary texture is stretched over it;
//  - the rest of the image is a regular triangle grid whose points move with the head near the
//    face (back-projected to the face's depth, or off the face to a membrane interpolation of the
//    depth at the face's rim) and not at all at the image border, blended smoothly in between, so
//    it bends instead of tearing; it is depth-tested within itself, and the face is drawn over it;
//  - the landmarks of the view come from the model, not the mesh: landmark points posed with the
//    new rotation, lifted D carried along, and the jaw landmarks re-slid along the jawline
//    polylines by the pose rule (contour_from_pose), as annotators outline a turned face.
// The view's own fit (R', t', u, e, D' with the new pose-rule contour) is returned too, so a view
// can be profiled again (the round-trip test).
//
// Threading: a Profiler is immutable after construction; render() is const and may run
// concurrently from many threads. No randomness inside (choose_views takes the generator).

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <optional>
#include <random>
#include <span>
#include <string>
#include <vector>

#include "facet/hal/error.h"
#include "facet/tracker/face_model.h"
#include "model/fits_file.h"

namespace facet::tracker::train {

// A rotation of the head about its centre: degrees added to the fit's yaw, pitch and roll.
struct ViewOffset {
  double yaw = 0, pitch = 0, roll = 0;
};

// A view that also changes the expression (the synthetic sequences of `facet-eval synthetic`): the
// mesh takes `expression` (ICT weights) in the view instead of the fit's, and each covered pixel
// takes the original pixel of the SAME mesh point (same triangle and barycentric weights) in the
// fit's expression — the texture travels with the skin. The mouth interior (socket, gums, tongue,
// teeth), which a closed mouth hides in the source, is shaded instead (flat colours, Lambert from
// a light at the camera) and marked in ProfiledView::filled. The view's landmarks and fit carry the
// new expression, so they are the exact truth of the rendered image.
//
// A view may also take another identity u (face-shape augmentation: a wider jaw, a longer face):
// the mesh is bent onto the landmarks of the new u with the fit's own Δ and D, the texture again
// travels with the skin, and the background sheet moves with the bend's change around the face
// (with the expression unchanged), so the old outline does not stay behind.
struct ViewChange {
  ViewOffset offset;
  std::optional<ExpressionVector> expression;  // nothing: the fit's expression (a plain view)
  std::optional<Eigen::VectorXd> identity;     // nothing: the fit's identity
};

// Why a fit is not profiled.
enum class FitCheck { kOk, kNotConverged, kImplausibleIdentity, kPoorFit, kBadCamera };
const char* to_string(FitCheck c);

struct ProfileOptions {
  // Implausible identity: |u|² above this many times the mode count (the prior gives E|u|² = K;
  // fit-feasibility.md flags |u|² > 2K as the wild-identity regime).
  double max_identity_energy_per_mode = 2.0;
  double max_nme_3d = 8.0;          // % : the model explains the annotation too poorly
  double visibility_tol_mm = 5.0;   // a point is visible when within this of the source z-buffer
  int background_grid_px = 8;       // spacing of the background sheet's grid
  double feather_px = 4;            // the face blends into the sheet over this band inside its outline
  double head_radius_scale = 1.0;   // the sheet moves fully with the head inside this × head radius
};

FitCheck check_fit(const FitRecord& fit, const ProfileOptions& opt = {});

struct ProfiledView {
  ViewOffset offset;
  cv::Mat image;          // BGR 8-bit, the source's size
  cv::Mat filled;         // 8-bit mask: 255 where the pixel is not a direct warp of a visible point
                          // (mirrored texture or membrane fill), 0 elsewhere
  Landmarks2d landmarks;  // px
  FitRecord fit;          // the view's fit (same name, u and e; new R, t, contour and D)
};

class Profiler {
 public:
  // `model` must outlive the Profiler.
  explicit Profiler(const FaceModel& model, const ProfileOptions& opt = {});

  // Renders `image` (BGR, the fit's camera size) as seen after rotating the head by `offset`.
  // Fails on a bad fit (check_fit) or an image of another size than the fit's camera.
  Result<ProfiledView> render(const cv::Mat& image, const FitRecord& fit, const ViewOffset& offset) const;
  // Several views of one face (the mesh is bent onto the fit once).
  Result<std::vector<ProfiledView>> render_views(const cv::Mat& image, const FitRecord& fit,
                                                 std::span<const ViewOffset> offsets) const;

  // Views with pose and expression changes (ViewChange); a change without an expression renders
  // exactly what render_views renders for its offset.
  Result<std::vector<ProfiledView>> render_changes(const cv::Mat& image, const FitRecord& fit,
                                                   std::span<const ViewChange> changes) const;

  // The landmarks of the view only (no pixels): what render() puts in ProfiledView::landmarks.
  Landmarks2d view_landmarks(const FitRecord& fit, const ViewOffset& offset, FitRecord* view_fit = nullptr) const;

  // Renders the model itself (no source image) with a procedural texture, at `fit`'s pose with
  // D = 0: the synthetic faces of the tests. Background is mid grey.
  cv::Mat render_synthetic(const FitRecord& fit) const;

  const FaceModel& model() const { return *model_; }
  // Head centre in the head frame (mm): the centre of the face-and-head mesh's bounding box.
  const Eigen::Vector3d& head_centre() const { return centre_; }

 private:
  const FaceModel* model_;
  ProfileOptions opt_;
  std::vector<uint32_t> triangles_;      // the warped parts: all but head-and-neck
  std::vector<uint32_t> all_triangles_;  // the whole render mesh (synthetic faces)
  Eigen::Vector3d centre_;
};

// The view set (see facet_profile.cpp --help for the why): yaw offsets ±15°, ±30°, pitch ±15°,
// each with a roll of U(−10°, 10°) and, for the yaw views, a pitch jitter of U(−5°, 5°); a view
// whose resulting |yaw| exceeds max_abs_yaw or |pitch| exceeds max_abs_pitch is left out.
// The nominal offsets of the default set, in the order of the contact sheet's columns.
std::vector<ViewOffset> nominal_views();
struct ViewSetOptions {
  double max_abs_yaw = 45, max_abs_pitch = 25;
  double roll_jitter = 10, pitch_jitter = 5;
  std::vector<ViewOffset> nominal = nominal_views();  // the views (facet-profile --views)
};
// Per face: for each nominal view, its jittered offset, or nothing when it is left out.
std::vector<std::optional<ViewOffset>> choose_views(const FitRecord& fit, const ViewSetOptions& opt,
                                                    std::mt19937_64& rng);

// An expression view's ICT weights (facet-profile --expression-views): with probability 1/2 another
// face's fitted expression instead of the face's own (DDE's expression perturbation), then, with
// probability 0.6, eyes closed to a level U(0.4, 1): both eyes (0.6 of those) or one (either side).
// Why the eyes: the training faces' fits read eyeBlink above 0.3 on few faces, and a
// webcam user blinks every few seconds; the tracking cascade closed the tracked eyes by 61 % of a
// rendered blink and by 24 % of a wink (docs/experiments/2026-12-13-profiling.md).
ExpressionVector expression_view(const ExpressionVector& own, const ExpressionVector& donor, std::mt19937_64& rng);

}  // namespace facet::tracker::train
