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
  double downscale = 2;      // the frame is shrunk (area) by at least this factor ...
  int max_width = 320;       // ... and to at most this width
  int min_face_px = 24;      // smallest face, pixels of the downscaled image
  double scale_step = 1.1;   // cascade pyramid step
  int min_neighbors = 2;
};

class FaceDetector {
 public:
  static Result<FaceDetector> create(const DetectorOptions& options = {});
  FaceDetector(FaceDetector&&) noexcept;
  FaceDetector& operator=(FaceDetector&&) noexcept;
  ~FaceDetector();

  // All faces found, largest first. Errors only for an empty image.
  Result<std::vector<FaceBox>> detect(const hal::LumaView& image);
  const std::string& cascade_path() const;

 private:
  struct Impl;
  explicit FaceDetector(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// Intersection over union of two boxes.
float box_iou(const FaceBox& a, const FaceBox& b);

}  // namespace facet::tracker
