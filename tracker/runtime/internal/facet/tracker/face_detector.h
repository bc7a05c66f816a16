#pragma once
// FaceDetector: OpenCV's frontal-face cascade (Debian opencv-data) run on a downscaled copy of the
// luma plane; the tracker's "searching" step and the initialisation of single-image evaluation.
//
// Ownership: the detector owns its cascade and scratch images (pimpl; OpenCV stays out of this
// header so the regressor runtime can be built without it).
// Thread safety: one thread at a time per detector (the scratch images are reused).

#include <memory>
#include <string>
#include <vector>

#include "facet/hal/error.h"
#include "facet/hal/frame.h"

namespace facet::tracker {

struct FaceBox {
  float x = 0, y = 0, w = 0, h = 0;  // image pixels of the input frame
};

struct DetectorOptions {
  // Empty: haarcascade_frontalface_alt2.xml (else lbpcascade_frontalface_improved.xml) under
  // /usr/share/opencv4. Measured on the 256×256 dev crops at half size, min_neighbors 2: Haar alt2
  // finds 161/165 faces, LBP improved 130/165 (train: 94.4 % vs 68.8 %).
  std::string cascade_path;
  // detect(), the whole frame: shrunk (area) by at least `downscale` and to at most `max_width`.
  // The cascade's cost is mostly the windows on and around a face, so it grows with the face's
  // size in the shrunk image: 160 wide puts a 640×480 webcam user's face (≥ 1/8 of the frame
  // width, i.e. within ~1.1 m of a 60° camera) at ≥ 20 px, the cascade's window. Measured in
  // docs/experiments/2026-12-13-fixed_point.md (detection rate against time).
  double downscale = 2;
  int max_width = 160;
  int min_face_px = 20;      // smallest face, pixels of the shrunk image (alt2's window is 20)
  double scale_step = 1.1;   // cascade pyramid step
  int min_neighbors = 1;     // 1 rather than 2: at 20-30 px a face gathers fewer neighbours
  // detect_near(), a region around a last known box: the box grown by near_margin of its size on
  // each side, shrunk so the box is near_face_px wide, faces of near_min_scale..near_max_scale
  // times the box searched.
  double near_margin = 0.5;
  int near_face_px = 32;
  double near_min_scale = 0.6, near_max_scale = 1.6;
};

class FaceDetector {
 public:
  static Result<FaceDetector> create(const DetectorOptions& options = {});
  FaceDetector(FaceDetector&&) noexcept;
  FaceDetector& operator=(FaceDetector&&) noexcept;
  ~FaceDetector();

  // All faces found in the whole frame, largest first. Errors only for an empty image.
  Result<std::vector<FaceBox>> detect(const hal::LumaView& image);
  // Faces found near `last` (a face box in image pixels: a detector box or the bounding box of the
  // last tracked landmarks), largest first; the cheap re-detection after the tracker lost a face
  // that has barely moved. Empty when the region holds no face (fall back to detect()). Errors for
  // an empty image or a box of non-positive size.
  Result<std::vector<FaceBox>> detect_near(const hal::LumaView& image, const FaceBox& last);
  const std::string& cascade_path() const;

 private:
  struct Impl;
  explicit FaceDetector(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// Intersection over union of two boxes.
float box_iou(const FaceBox& a, const FaceBox& b);

}  // namespace facet::tracker
